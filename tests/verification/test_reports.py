"""How the studies write their reports (``verification.common``): where a quick run writes, the
provenance line every page starts with, and readable log-axis ticks. No study is run."""
from __future__ import annotations

import numpy as np
import pytest

from verification import common


@pytest.fixture
def reports(tmp_path, monkeypatch):
    """Report folders in a temporary directory; the study registry emptied around the test."""
    monkeypatch.setattr(common, "REPORTS", tmp_path / "reports")
    monkeypatch.setattr(common, "QUICK_REPORTS", tmp_path / "reports" / "quick")
    monkeypatch.setattr(common, "_RUNS", {})
    monkeypatch.setattr(common, "_COMMAND", None)
    return tmp_path / "reports"


def test_quick_and_full_runs_write_to_different_folders(reports):
    assert common.begin_study("demo", True, "n = 4") == reports / "quick" / "demo"
    assert common.begin_study("other", False, "n = 64") == reports / "other"
    assert (reports / "quick" / "demo").is_dir() and (reports / "other").is_dir()


def test_unregistered_study_cannot_write(reports):
    with pytest.raises(RuntimeError, match="begin_study"):
        common.study_dir("never-begun")


@pytest.mark.parametrize("quick", [True, False])
def test_page_starts_with_command_mode_levels_and_commit(reports, quick):
    common.set_command("python -m verification --quick --study demo" if quick else "python -m verification")
    common.begin_study("demo", quick, "h = 3, 1.5, 0.75")
    page = common.write_markdown("demo", "Demo", ["body"])
    first = page.read_text().splitlines()[0]
    cmd = "python -m verification --quick --study demo" if quick else "python -m verification"
    assert first.startswith(f"_Produced by `{cmd}`; mode: {'quick' if quick else 'full'}")
    assert "levels: h = 3, 1.5, 0.75;" in first
    assert f"commit: {common.git_commit()};" in first
    assert page == (reports / "quick" / "demo" / "demo.md" if quick else reports / "demo" / "demo.md")


def test_index_of_a_quick_run_lists_the_page_origin(reports):
    common.set_command("python -m verification --quick --study demo")
    common.begin_study("demo", True, "n = 4")
    common.write_markdown("demo", "Demo", ["body"])
    index = common.write_index(quick=True)
    text = index.read_text()
    assert index == reports / "quick" / "index.md"
    assert text.splitlines()[0].startswith("_Index written by `python -m verification --quick --study demo`; "
                                           "mode: quick")
    assert "levels: n = 4" in text
    assert not (reports / "index.md").exists()


def test_command_line_is_shell_quoted():
    assert common.command_line(["--study", "a b"]) == "python -m verification --study 'a b'"
    assert common.command_line([], module="verification.benchmark") == "python -m verification.benchmark"


def _labels(axis):
    return [t.get_text() for t in axis.get_ticklabels()], [t.get_text() for t in axis.get_ticklabels(minor=True)]


def test_log_axis_at_values_labels_the_levels_only():
    fig, axes = common.new_figure(1)
    ax = axes[0]
    h = [0.1875, 0.375, 0.75, 1.5, 3.0, 6.0]
    ax.loglog(h, np.array(h) ** 2)
    ax.set_xlim(0.1, 10.0)
    common.log_axis(ax, "x", h, at_values=True)
    fig.canvas.draw()
    major, minor = _labels(ax.xaxis)
    assert [m for m in major if m] == ["0.1875", "0.375", "0.75", "1.5", "3", "6"]
    assert not any(minor)


def test_log_axis_narrow_range_uses_1_2_5_ticks():
    fig, axes = common.new_figure(1)
    ax = axes[0]
    y = [0.021, 0.03, 0.05, 0.08]
    ax.semilogy([1, 2, 3, 4], y)
    common.log_axis(ax, "y", y)
    fig.canvas.draw()
    major, minor = _labels(ax.yaxis)
    visible = [m for m in major if m]
    assert len(visible) >= 3 and set(visible) <= {"0.01", "0.02", "0.05", "0.1"} | {f"0.0{k}" for k in range(1, 10)}
    assert not any(minor)


def test_source_fingerprint_covers_the_sub_packages():
    # the case cache is keyed on the sources of spg and references: with spg in layer packages
    # (spg/explicit/kernels/...), a fingerprint of the top-level files alone would let a cached
    # case outlive a change of the numerics
    names = [name for name, _ in common.package_files("spg")]
    assert "explicit/kernels/explicit.py" in names and "materials/kernels/hencky.py" in names
    assert "__init__.py" in names


def test_richardson_recovers_order_and_limit_at_unequal_ratios():
    h = np.array([0.8, 0.53, 0.4, 0.27, 0.2])
    f = 7.3 - 0.9 * h ** 1.4
    f0, p = common.richardson(h[2:], f[2:])
    assert abs(f0 - 7.3) < 1e-12 and abs(p - 1.4) < 1e-9
    # differences of opposite sign: no extrapolation
    assert np.isnan(common.richardson([0.4, 0.27, 0.2], [7.2, 7.3, 7.25])[0])
