"""Generate every verification report: ``python -m verification [--quick] [--study NAME ...] [--fresh]``.

Studies (each writes ``reports/<name>/``): patch, cantilever, modes, ablation, cost, benchmark.
Cases are cached under ``reports/.cache`` so an interrupted run resumes; ``--fresh`` clears it.
"""
from __future__ import annotations

import argparse
import importlib
import shutil
import sys

from .common import CACHE, Progress, write_index

# Order matters: "cost" reads the cantilever cases; it reuses the cache when run after it.
STUDIES = ["patch", "cantilever", "modes", "ablation", "cost", "benchmark"]


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m verification", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--quick", action="store_true", help="small levels only (minutes instead of an hour)")
    p.add_argument("--study", action="append", choices=STUDIES, help="run only this study (repeatable)")
    p.add_argument("--fresh", action="store_true", help="discard cached cases first")
    a = p.parse_args(argv)
    progress = Progress()
    if a.fresh and CACHE.exists():
        shutil.rmtree(CACHE)
    failed = []
    for name in a.study or STUDIES:
        progress(f"=== study {name} ({'quick' if a.quick else 'full'}) ===")
        try:
            mod = importlib.import_module(f"verification.{name}")
            mod.run(quick=a.quick, progress=progress)
        except Exception as exc:  # keep going: one broken study must not hide the others
            import traceback

            traceback.print_exc()
            failed.append(f"{name}: {exc}")
    write_index()
    progress("wrote reports/index.md")
    if failed:
        print("studies that failed:\n  " + "\n  ".join(failed), file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
