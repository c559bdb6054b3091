"""Console entry ``spg``: ``spg run scene.toml [--resume] [--out DIR] [--quiet]`` and
``spg check scene.toml [--out DIR]`` (validate and estimate the cost: builds nothing, runs nothing).

Both read the scene through the same validation pass (:meth:`spg.Scene.validate` and
:meth:`spg.Scene.check`), so they give the same verdict; both print the cost estimate
(:func:`spg.scene.checks.estimate`). ``spg run`` shows progress (a bar on a terminal, a line every
``control.progress_every`` s, default 10, in a pipe, a log or CI; ``--quiet`` turns it off)
and ends with a summary of what it did and what it wrote. Exit codes: 0 done, 2 refused or stopped
with an spg error, 130 interrupted.
"""
from __future__ import annotations

import argparse
import os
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
    c = sub.add_parser("check", help="validate a scene file and estimate its cost")
    c.add_argument("scene")
    c.add_argument("--out", default=None, help="the output directory spg run would be given")
    args = ap.parse_args(argv)
    from .checks import describe
    from .scene import Scene

    try:
        scene = Scene.from_toml(args.scene)
        est = scene.check(args.out)
        if args.command == "check":
            print(f"{args.scene}: ok (scene {scene.name!r}, dim {scene.dim}, effects {sorted(scene.effects)}); "
                  f"{describe(est)}")
            return 0
        out = args.out if args.out is not None else scene.out_dir
        print(f"{scene.name}: {describe(est)}; output: {out if out else 'none (no output.dir, no --out)'}",
              file=sys.stderr, flush=True)
        job = scene.build(args.out, estimate=est)
        try:
            res = job.run(progress=not args.quiet, resume=args.resume)
        except KeyboardInterrupt:
            print(_interrupted(scene, job, args), file=sys.stderr)
            return 130
    except SPGError as exc:
        print(f"spg {args.command}: error: {exc}", file=sys.stderr)
        return 2
    print(_summary(scene, job, res, out))
    return 0


def _written(job, out) -> str:
    if not out:
        return "nothing written (no output.dir and no --out)"
    parts = []
    if job.writer is not None:
        parts.append(f"{len(job.writer.frames)} frames + {job.name}.pvd + history.csv"
                     + (" + energy.png" if os.path.exists(os.path.join(out, "energy.png")) else ""))
    if job.checkpoint_every:
        parts.append("checkpoint.pkl")
    return f"wrote {', '.join(parts)} to {out}" if parts else f"nothing written to {out}"


def _summary(scene, job, res, out) -> str:
    h = res.history
    err = 100 * float(h.energy_error.iloc[-1]) if len(h) else float("nan")
    return (f"{scene.name}: t = {job.integ.time:.6g} s of {job.end_time:.6g} s, {res.steps} steps, {res.resets} "
            f"resets, {res.wall_time:.1f} s wall, energy balance error {err:.3f} %; {_written(job, out)}")


def _interrupted(scene, job, args) -> str:
    t = getattr(getattr(job, "integ", None), "time", 0.0)
    msg = f"{scene.name}: interrupted at t = {t:.6g} s"
    out = args.out if args.out is not None else scene.out_dir
    if job.checkpoint_every and out and os.path.exists(os.path.join(out, "checkpoint.pkl")):
        again = f"spg run {args.scene} --resume" + (f" --out {args.out}" if args.out else "")
        return f"{msg}; the last checkpoint is in {out}: continue with `{again}`"
    return (f"{msg}; no checkpoint to resume from (set output.checkpoint_every and an output directory to make "
            "a long run resumable)")


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
