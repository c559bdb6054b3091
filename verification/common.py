"""Shared machinery of the verification studies: case cache, progress, rates, plots, reports.

Every study module exposes ``run(quick: bool = False, progress=print) -> pandas.DataFrame``
and writes its files under ``reports/<study>/`` (``<study>.md``, CSVs, PNGs). Individual
cases are cached as JSON under ``reports/.cache/<study>/`` (not committed), keyed by the
case parameters and :data:`CACHE_VERSION`, so an interrupted run resumes where it stopped;
``python -m verification --fresh`` clears the cache.
"""
from __future__ import annotations

import hashlib
import json
import os
import platform
import sys
import time
from pathlib import Path
from typing import Callable

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
REPORTS = ROOT / "reports"
CACHE = REPORTS / ".cache"
# Bump when the numerics change so that cached cases are recomputed.
CACHE_VERSION = 1


class Progress:
    """Timestamped progress lines on stdout (flushed), e.g. ``[  12.3 s] cantilever: spg h=1.5``."""

    def __init__(self, stream=None):
        self.t0 = time.perf_counter()
        self.stream = stream or sys.stdout

    def __call__(self, msg: str) -> None:
        print(f"[{time.perf_counter() - self.t0:8.1f} s] {msg}", file=self.stream, flush=True)


def study_dir(study: str) -> Path:
    d = REPORTS / study
    d.mkdir(parents=True, exist_ok=True)
    return d


_SOURCE_HASH: str | None = None


def source_hash() -> str:
    """Hash of the Python sources of ``spg`` and ``references``: part of every cache key, so a
    cached case is never reused after the numerics change."""
    global _SOURCE_HASH
    if _SOURCE_HASH is None:
        h = hashlib.sha1()
        for pkg in ("spg", "references"):
            for f in sorted((ROOT / pkg).glob("*.py")):
                h.update(f.name.encode())
                h.update(f.read_bytes())
        _SOURCE_HASH = h.hexdigest()[:12]
    return _SOURCE_HASH


def _key(params: dict) -> str:
    blob = json.dumps({"v": CACHE_VERSION, "src": source_hash(), **params}, sort_keys=True, default=str)
    return hashlib.sha1(blob.encode()).hexdigest()[:16]


def cached(study: str, params: dict, compute: Callable[[], dict], use_cache: bool = True) -> dict:
    """Return ``compute()`` for a case, from ``reports/.cache/<study>/`` if already computed.

    ``compute`` must return a JSON-serialisable dict (numbers, strings, lists).
    """
    path = CACHE / study / f"{_key(params)}.json"
    if use_cache and path.exists():
        return json.loads(path.read_text())
    result = compute()
    result = {**params, **result}
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(".tmp")
    tmp.write_text(json.dumps(result, default=_json_default))
    os.replace(tmp, path)
    return json.loads(path.read_text())


def _json_default(o):
    if isinstance(o, np.generic):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    raise TypeError(f"not JSON serialisable: {type(o).__name__}")


def timed(fn: Callable, *args, **kwargs):
    """(result, wall seconds) of ``fn(*args, **kwargs)``."""
    t0 = time.perf_counter()
    out = fn(*args, **kwargs)
    return out, time.perf_counter() - t0


# -- rates ---------------------------------------------------------------------------------------

def fitted_rate(h, err) -> float:
    """Least-squares slope of log(err) against log(h)."""
    h = np.asarray(h, float)
    e = np.asarray(err, float)
    ok = (h > 0) & (e > 0) & np.isfinite(e)
    if ok.sum() < 2:
        return float("nan")
    return float(np.polyfit(np.log(h[ok]), np.log(e[ok]), 1)[0])


def pairwise_rates(h, err) -> np.ndarray:
    """Observed orders between consecutive levels (NaN for the first level), input order kept."""
    h = np.asarray(h, float)
    e = np.asarray(err, float)
    r = np.full(len(h), np.nan)
    r[1:] = np.log(e[1:] / e[:-1]) / np.log(h[1:] / h[:-1])
    return r


# -- plots ---------------------------------------------------------------------------------------

def slope_triangle(ax, x0: float, y0: float, slope: float, width: float = 0.5, label: bool = True) -> None:
    """Draw a slope triangle on log-log axes with its lower-left corner at (x0, y0).

    ``width`` is the horizontal size in decades.
    """
    x1 = x0 * 10 ** width
    y1 = y0 * 10 ** (width * slope)
    ax.plot([x0, x1, x1, x0], [y0, y0, y1, y0], color="0.35", lw=0.9)
    if label:
        ax.text(x1 * 1.05, np.sqrt(y0 * y1), f"{slope:g}", fontsize=8, color="0.25", va="center")


def new_figure(ncols: int = 1, width: float = 5.0, height: float = 4.0):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, ncols, figsize=(width * ncols, height), squeeze=False)
    return fig, axes[0]


def save_figure(fig, study: str, name: str) -> str:
    import matplotlib.pyplot as plt

    fig.tight_layout()
    path = study_dir(study) / name
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return name


# -- markdown ------------------------------------------------------------------------------------

def markdown_table(df, floatfmt: str = ".4g", index: bool = True) -> str:
    return df.to_markdown(floatfmt=floatfmt, index=index)


def write_csv(df, study: str, name: str, index: bool = True) -> str:
    df.to_csv(study_dir(study) / name, index=index)
    return name


def write_markdown(study: str, title: str, body: list[str]) -> Path:
    """Write ``reports/<study>/<study>.md`` with a title, a generation stamp and the body blocks."""
    stamp = time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime())
    text = f"# {title}\n\n_Generated {stamp} by `python -m verification --study {study}`._\n\n" + "\n\n".join(body) + "\n"
    path = study_dir(study) / f"{study}.md"
    path.write_text(text)
    return path


# -- environment and index -------------------------------------------------------------------

def environment() -> dict:
    """Date, package versions, CPU and thread counts of this run."""
    import importlib.metadata as md

    info = {"date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()), "python": platform.python_version(),
            "platform": platform.platform()}
    for pkg in ["spg", "numpy", "scipy", "scikit-fem", "numba", "pyamg", "pandas", "matplotlib", "meshio"]:
        try:
            info[pkg] = md.version(pkg)
        except md.PackageNotFoundError:
            info[pkg] = "not installed"
    cpu = platform.processor() or "unknown"
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    info["cpu"] = cpu
    info["cores"] = os.cpu_count()
    try:
        import numba

        info["numba_threads"] = numba.get_num_threads()
    except Exception:  # pragma: no cover - numba is a dependency
        info["numba_threads"] = "n/a"
    try:
        from threadpoolctl import threadpool_info

        info["blas_threads"] = ", ".join(f"{p['internal_api']}={p['num_threads']}" for p in threadpool_info())
    except Exception:
        info["blas_threads"] = "n/a"
    return info


def write_index() -> Path:
    """``reports/index.md``: the environment and a link to every report, table and plot."""
    env = environment()
    lines = ["# spg verification and benchmark reports", "",
             "Generated by `python -m verification`. Each study's page states what is compared, against "
             "which reference, and the measured numbers.", "", "## Environment", "",
             "| item | value |", "|---|---|"]
    lines += [f"| {k} | {v} |" for k, v in env.items()]
    lines += ["", "## Studies", ""]
    for d in sorted(p for p in REPORTS.iterdir() if p.is_dir() and not p.name.startswith(".")):
        files = sorted(f for f in d.iterdir() if f.is_file())
        if not files:
            continue
        md_files = [f for f in files if f.suffix == ".md"]
        lines.append(f"### {d.name}")
        lines.append("")
        for f in md_files:
            lines.append(f"- report: [{d.name}/{f.name}]({d.name}/{f.name})")
        for f in files:
            if f.suffix == ".csv":
                lines.append(f"- table: [{d.name}/{f.name}]({d.name}/{f.name})")
        for f in files:
            if f.suffix == ".png":
                lines.append(f"- plot: [{d.name}/{f.name}]({d.name}/{f.name})")
        lines.append("")
    path = REPORTS / "index.md"
    path.write_text("\n".join(lines) + "\n")
    return path
