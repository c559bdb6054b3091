"""verification.parallel: cases computed by Dask workers give the serial results, number for number."""
from __future__ import annotations

import math

import pytest

pytest.importorskip("dask.distributed")

from verification import common, parallel, patch  # noqa: E402

pytestmark = [pytest.mark.verification, pytest.mark.usefixtures("single_thread")]


def _numbers(res: dict) -> dict:
    # wall times are measurements, not results; everything else must agree exactly
    return {k: v for k, v in res.items() if not k.startswith("t_")}


@pytest.mark.long
def test_worker_results_equal_serial_results(tmp_path, monkeypatch):
    monkeypatch.setattr(common, "CACHE", tmp_path / "cache")
    calls = [c for c in patch.case_calls(quick=True)
             if c[1][0]["particle_set"] in ("jitter0.45", "annulus") and c[1][0]["dim"] == 2][:12]
    assert len(calls) == 12
    serial = [fn(*args, **kw) for fn, args, kw in calls]  # computes and caches under tmp_path
    entries = sorted((tmp_path / "cache").rglob("*.json"))
    assert len(entries) == len(calls)
    for e in entries:
        e.unlink()
    client = parallel.client(workers=2)
    try:
        # the workers run in other processes: point their cache at the same empty folder, then
        # check that the entries come back to this process and are written here
        client.run(lambda: setattr(__import__("verification.common", fromlist=["x"]), "CACHE", tmp_path / "cache"))
        written = parallel.prefetch(calls, client, progress=lambda *_: None)
    finally:
        client.close()
    assert written == len(calls)
    again = [fn(*args, **kw) for fn, args, kw in calls]  # now read from the cache the workers filled
    for a, b in zip(serial, again):
        assert _numbers(a).keys() == _numbers(b).keys()
        for k in _numbers(a):
            va, vb = a[k], b[k]
            same = va == vb or (isinstance(va, float) and math.isnan(va) and math.isnan(vb))
            assert same, f"{k}: serial {va!r} vs workers {vb!r}"
