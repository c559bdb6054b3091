"""Shared fixtures of the test suite.

Layout: ``tests/unit`` (the library ``spg`` against numpy formulas and brute-force oracles),
``tests/references`` (the independent references in ``references/`` against closed forms and
published values), ``tests/verification`` (the facts the studies in ``verification/`` report).
``references`` and ``verification`` are imported from the checkout: pyproject's
``[tool.pytest.ini_options] pythonpath = ["."]`` puts the repository root on the path.
"""
from __future__ import annotations

import os

# numba's OpenMP threads sleep between the many small kernel launches of the tests instead of
# spinning (set before the first parallel kernel loads the OpenMP runtime): measured, the spin
# waits of idle workers took a core from the test process and doubled warm test times on a busy
# 2-core machine. Results do not depend on it (the kernels are race-free and reduction-free).
os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")
# the dense eigenproblems of the modal tests are small: one BLAS thread beside numba's (set before
# numpy loads OpenBLAS; measured on the busy machine, test_modes + test_irregular + test_modal
# 93 -> 32 s together with the passive wait)
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numba  # noqa: E402
import pytest  # noqa: E402


@pytest.fixture(scope="session")
def single_thread():
    """Run numba kernels (and BLAS, where ``threadpoolctl`` is installed) on one thread.

    Request it with ``pytestmark = pytest.mark.usefixtures("single_thread")`` in a module whose
    models are tiny (numba's parallel launch overhead then dominates, ~0.1 s per kernel launch on
    a loaded 2-core machine against ~1e-4 s on one thread) or whose assertions compare against a
    single-thread run. Results do not depend on the thread count: the determinism tests compare
    one thread with all threads explicitly and set one thread again afterwards.

    Session scope: once a module has requested it, the rest of the session runs single-threaded;
    the previous counts are restored when the session ends.
    """
    old = numba.get_num_threads()
    numba.set_num_threads(1)
    try:
        from threadpoolctl import threadpool_limits
    except ImportError:  # not a dependency: BLAS keeps its own thread count
        blas = None
    else:
        blas = threadpool_limits(limits=1)
    try:
        yield 1
    finally:
        if blas is not None:
            blas.restore_original_limits()
        numba.set_num_threads(old)


def pytest_collection_modifyitems(config, items):
    """Report-size cases (marker ``slow``) run only when the marker expression names them
    (``-m slow``, ``-m "verification or slow"``): ``python -m pytest -m verification`` runs every
    verification fact but the report-size ones, which the report job and ``-m slow`` run."""
    expr = config.getoption("markexpr") or ""
    if "slow" in expr:
        return
    keep, drop = [], []
    for item in items:
        (drop if item.get_closest_marker("slow") is not None else keep).append(item)
    if drop:
        config.hook.pytest_deselected(items=drop)
        items[:] = keep
