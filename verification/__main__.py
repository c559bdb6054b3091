"""Generate the verification reports: ``python -m verification [--quick] [--study NAME ...] [--fresh]``.

Studies: patch, cantilever, irregular, modes, ablation, cost, benchmark, taylor. A full run (all studies at the
full levels; about 80 minutes on 2 cores, measured 2026-12-16) writes ``reports/<study>/`` and ``reports/index.md``,
the committed reports. ``--quick`` runs small levels in a few minutes and writes the same files
under ``reports/quick/`` (git-ignored), never over the committed reports. The first line of
every page states the command, mode, levels and git commit that produced it.
Cases are cached under ``reports/.cache`` (shared by both modes) so an interrupted run resumes;
``--fresh`` clears the cache.
"""
from __future__ import annotations

import argparse
import importlib
import shutil
import sys

from .common import CACHE, Progress, command_line, report_root, set_command, write_index

# Order matters: "cost" reads the cantilever cases; it reuses the cache when run after it.
STUDIES = ["patch", "cantilever", "irregular", "modes", "ablation", "cost", "benchmark", "taylor"]
#: studies run without --study. The Taylor bar runs only when named: its full levels take hours
#: (cached per case, so it can be built up over several runs); --quick --study taylor takes minutes.
DEFAULT_STUDIES = [s for s in STUDIES if s != "taylor"]


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m verification", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--quick", action="store_true",
                   help="small levels only (minutes instead of about 80); writes reports/quick/")
    p.add_argument("--study", action="append", choices=STUDIES,
                   help="run only this study (repeatable); 'taylor' runs only when named")
    p.add_argument("--fresh", action="store_true", help="discard cached cases first")
    args = sys.argv[1:] if argv is None else list(argv)
    a = p.parse_args(args)
    set_command(command_line(args))
    progress = Progress()
    if a.fresh and CACHE.exists():
        shutil.rmtree(CACHE)
    failed = []
    for name in a.study or DEFAULT_STUDIES:
        progress(f"=== study {name} ({'quick' if a.quick else 'full'}) ===")
        try:
            mod = importlib.import_module(f"verification.{name}")
            mod.run(quick=a.quick, progress=progress)
        except Exception as exc:  # keep going: one broken study must not hide the others
            import traceback

            traceback.print_exc()
            failed.append(f"{name}: {exc}")
    index = write_index(quick=a.quick)
    progress(f"wrote {index.relative_to(report_root(False).parent)}")
    if failed:
        print("studies that failed:\n  " + "\n  ".join(failed), file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
