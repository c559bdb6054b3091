"""Console entry ``spg``: ``spg run scene.toml [--resume] [--out DIR] [--quiet]`` and
``spg check scene.toml`` (validate only: builds nothing, runs nothing)."""
from __future__ import annotations

import argparse
import sys

from ..core.errors import SPGError


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="spg", description="Explicit SPG dynamics scenes")
    sub = ap.add_subparsers(dest="command", required=True)
    r = sub.add_parser("run", help="run a scene")
    r.add_argument("scene")
    r.add_argument("--resume", action="store_true", help="continue from the checkpoint in the output directory")
    r.add_argument("--out", default=None, help="output directory (overrides [output] dir)")
    r.add_argument("--quiet", action="store_true", help="no progress lines")
    c = sub.add_parser("check", help="validate a scene file")
    c.add_argument("scene")
    args = ap.parse_args(argv)
    from .scene import Scene

    try:
        scene = Scene.from_toml(args.scene)
        if args.command == "check":
            print(f"{args.scene}: ok (scene {scene.name!r}, dim {scene.dim}, effects {sorted(scene.effects)})")
            return 0
        res = scene.run(progress=False if args.quiet else None, resume=args.resume, out=args.out)
    except SPGError as exc:
        print(f"spg {args.command}: error: {exc}", file=sys.stderr)
        return 2
    h = res.history
    print(f"{scene.name}: {res.steps} steps, {res.resets} resets, {res.wall_time:.1f} s wall, "
          f"final energy error {100 * h.energy_error.iloc[-1]:.3f} %")
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
