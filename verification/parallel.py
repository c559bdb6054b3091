"""Run the cases of the studies in parallel through Dask (``--workers N`` / ``--scheduler ADDRESS``).

A study that can be spread out exposes ``case_calls(quick) -> [(function, args, kwargs), ...]``:
module-level functions that compute (and cache, through :func:`verification.common.cached`)
one case each. :func:`prefetch` sends every call to a Dask cluster; on the worker the cache
entries a call computes are captured instead of written (:data:`verification.common.CAPTURE`)
and come back to this process, which writes them into ``reports/.cache``. The study itself then
runs as usual and finds every case cached, so its tables, plots and pages are those of a serial
run, number for number (the same functions on the same inputs; the cases are deterministic and
do not depend on the thread count).

* ``--workers N``: a ``dask.distributed.LocalCluster`` of N single-threaded worker processes
  (numba single-threaded too) on this machine;
* ``--scheduler ADDRESS``: an existing cluster (``tcp://host:8786``); its workers need this
  checkout (same commit) importable, with its dependencies installed. Cases that only this
  machine's cache holds are recomputed there unless the workers share ``reports/.cache``.
"""
from __future__ import annotations

import time

from . import common


def capture_call(fn, args, kwargs, threads: int = 1) -> dict:
    """Run ``fn(*args, **kwargs)`` with numba on ``threads`` threads; return the cache entries it
    computed (relative path -> result) instead of writing them."""
    import numba

    numba.set_num_threads(min(threads, numba.config.NUMBA_NUM_THREADS))
    common.CAPTURE = {}
    try:
        fn(*args, **kwargs)
        return common.CAPTURE
    finally:
        common.CAPTURE = None


def client(workers: int | None = None, scheduler: str | None = None):
    """A Dask client of a new local cluster (``workers`` processes) or of ``scheduler``."""
    try:
        from dask.distributed import Client, LocalCluster
    except ImportError as exc:  # pragma: no cover - the verify extra installs it
        raise SystemExit("--workers / --scheduler need dask.distributed: pip install -e '.[verify]'") from exc
    if scheduler:
        return Client(scheduler)
    if workers is None or workers < 1:
        raise ValueError(f"--workers must be a positive integer, got {workers!r}")
    return Client(LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=None))


def prefetch(calls, dask_client, progress=print, label: str = "cases") -> int:
    """Compute ``calls`` on the cluster and write their cache entries here; return how many
    entries were written. Raises the first case's exception after all others have finished."""
    from dask.distributed import as_completed

    t0 = time.perf_counter()
    futures = [dask_client.submit(capture_call, fn, args, kwargs, pure=False) for fn, args, kwargs in calls]
    written, failed = 0, []
    for k, fut in enumerate(as_completed(futures), 1):
        try:
            entries = fut.result()
        except Exception as exc:  # noqa: BLE001 - reported, then re-raised below
            failed.append(exc)
            progress(f"{label} [{k}/{len(futures)}] failed: {type(exc).__name__}: {exc}")
            continue
        for rel, res in entries.items():
            common.store(rel, res)
        written += len(entries)
        progress(f"{label} [{k}/{len(futures)}] done ({len(entries)} new cache entries, "
                 f"{time.perf_counter() - t0:.0f} s)")
    if failed:
        raise failed[0]
    return written
