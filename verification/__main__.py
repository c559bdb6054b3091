"""Generate the verification reports: ``python -m verification [--quick] [--study NAME ...] [--fresh]``.

Studies: patch, geometry, cantilever, irregular, modes, ablation, cost, stability, benchmark, taylor,
upsetting, kalthoff, tension, cutting (taylor, upsetting, kalthoff, tension and cutting only when named). A full run (all studies at the
full levels; about 80 minutes on 2 cores, measured 2026-12-16) writes ``reports/<study>/`` and ``reports/index.md``,
the committed reports. ``--quick`` runs small levels in a few minutes and writes the same files
under ``reports/quick/`` (git-ignored), never over the committed reports. The first line of
every page states the command, mode, levels and git commit that produced it.
Cases are cached under ``reports/.cache`` (shared by both modes) so an interrupted run resumes;
``--fresh`` clears the cache. ``--workers N`` computes the cases of the studies that can be spread
out (patch, geometry, irregular, stability) in N local Dask worker processes first, ``--scheduler ADDRESS``
on an existing Dask cluster (see verification/parallel.py); the pages are then written exactly
as by a serial run. The other studies run serially: cantilever, cost and benchmark measure wall
times, which concurrent cases would distort; modes and ablation share state between cases.
"""
from __future__ import annotations

import argparse
import importlib
import shutil
import sys

from .common import CACHE, Progress, command_line, report_root, set_command, write_index

# Order matters: "cost" reads the cantilever cases; it reuses the cache when run after it.
STUDIES = ["patch", "geometry", "cantilever", "irregular", "modes", "ablation", "cost", "stability", "flows",
           "benchmark", "taylor", "upsetting", "kalthoff", "tension", "cutting"]
#: studies run without --study. The Taylor bar runs only when named: its full levels take hours
#: (cached per case, so it can be built up over several runs); --quick --study taylor takes minutes.
#: The upsetting, edge-on impact (Kalthoff-Winkler) and tension studies (issue 19) run only when named
#: too, so that the measured time of the default run stays what the README states (they take about 12,
#: 9 and 35 minutes of one core). The orthogonal-cutting study (issue 19) likewise.
DEFAULT_STUDIES = [s for s in STUDIES if s not in ("taylor", "upsetting", "kalthoff", "tension", "cutting")]


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m verification", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--quick", action="store_true",
                   help="small levels only (minutes instead of about 80); writes reports/quick/")
    p.add_argument("--study", action="append", choices=STUDIES,
                   help="run only this study (repeatable); 'taylor', 'upsetting' and 'kalthoff' run only when named")
    p.add_argument("--fresh", action="store_true", help="discard cached cases first")
    p.add_argument("--workers", type=int, metavar="N",
                   help="compute the cases of patch, geometry, irregular and stability in N local Dask processes")
    p.add_argument("--scheduler", metavar="ADDRESS", help="send those cases to an existing Dask cluster")
    args = sys.argv[1:] if argv is None else list(argv)
    a = p.parse_args(args)
    set_command(command_line(args))
    progress = Progress()
    if a.fresh and CACHE.exists():
        shutil.rmtree(CACHE)
    if a.workers is not None and a.workers < 1:
        p.error(f"--workers must be a positive integer, got {a.workers}")
    dask_client = None
    if a.workers or a.scheduler:
        from .parallel import client

        dask_client = client(a.workers, a.scheduler)
        progress(f"dask: {dask_client}")
    failed = []
    for name in a.study or DEFAULT_STUDIES:
        progress(f"=== study {name} ({'quick' if a.quick else 'full'}) ===")
        try:
            mod = importlib.import_module(f"verification.{name}")
            if dask_client is not None and hasattr(mod, "case_calls"):
                from .parallel import prefetch

                prefetch(mod.case_calls(a.quick), dask_client, progress, label=name)
            mod.run(quick=a.quick, progress=progress)
        except Exception as exc:  # keep going: one broken study must not hide the others
            import traceback

            traceback.print_exc()
            failed.append(f"{name}: {exc}")
    if dask_client is not None:
        dask_client.close()
    index = write_index(quick=a.quick)
    progress(f"wrote {index.relative_to(report_root(False).parent)}")
    if failed:
        print("studies that failed:\n  " + "\n  ".join(failed), file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
