"""Shared machinery of the verification studies: case cache, progress, rates, plots, reports.

Every study module exposes ``run(quick: bool = False, progress=print) -> pandas.DataFrame``.
It first calls :func:`begin_study` with its mode and levels, then writes its files under
``reports/<study>/`` (full levels: the committed reports) or ``reports/quick/<study>/`` (quick
levels; git-ignored), with the same structure: ``<study>.md``, CSVs, PNGs. The first line of
every generated page is :func:`provenance`: the exact command, the mode, the levels and the git
commit that produced it. Individual cases are cached as JSON under ``reports/.cache/<study>/``
(not committed, shared by both modes), keyed by the case parameters, the source hash and
:data:`CACHE_VERSION`, so an interrupted run resumes where it stopped; ``python -m verification
--fresh`` clears the cache.
"""
from __future__ import annotations

import hashlib
import json
import os
import platform
import shlex
import subprocess
import sys
import time
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path
from typing import Callable

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
#: full-level reports (committed)
REPORTS = ROOT / "reports"
#: quick-level reports: same structure, git-ignored, never mixed with the committed ones
QUICK_REPORTS = REPORTS / "quick"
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


# -- where a run writes and how it says what it was -----------------------------------------

def report_root(quick: bool) -> Path:
    """``reports/`` for the full levels, ``reports/quick/`` for the quick ones."""
    return QUICK_REPORTS if quick else REPORTS


@dataclass(frozen=True)
class StudyRun:
    """Mode and levels of the study being written (registered by :func:`begin_study`)."""

    study: str
    quick: bool
    levels: str
    started: float


_COMMAND: str | None = None
_RUNS: dict[str, StudyRun] = {}


def set_command(command: str) -> None:
    """Record the command line of this process for the provenance lines (``python -m ...``)."""
    global _COMMAND
    _COMMAND = command


def command_line(argv=None, module: str = "verification") -> str:
    """``python -m <module> <argv...>``, shell-quoted (``argv`` defaults to ``sys.argv[1:]``)."""
    args = sys.argv[1:] if argv is None else list(argv)
    return " ".join(["python", "-m", module, *([shlex.join(args)] if args else [])])


def begin_study(study: str, quick: bool, levels: str) -> Path:
    """Register the mode and levels of ``study`` for this process; return its output folder.

    Every study's ``run`` calls this before it writes anything: :func:`study_dir` refuses a study
    that is not registered, so no file can be written without its provenance being known.
    """
    _RUNS[study] = StudyRun(study, bool(quick), levels, time.perf_counter())
    git_commit()  # the commit the run starts from, even if HEAD moves before the first page is written
    return study_dir(study)


def study_run(study: str) -> StudyRun:
    try:
        return _RUNS[study]
    except KeyError:
        raise RuntimeError(f"study {study!r} writes before begin_study(): its mode and levels are unknown") from None


def study_dir(study: str) -> Path:
    """``reports/<study>/`` or ``reports/quick/<study>/`` (created) of the registered run."""
    d = report_root(study_run(study).quick) / study
    d.mkdir(parents=True, exist_ok=True)
    return d


@lru_cache(maxsize=None)
def git_commit() -> str:
    """Short HEAD commit of the checkout, with a note if the sources differ from it.

    Taken once per process, when the first study begins (:func:`begin_study`)."""
    try:
        head = _git("rev-parse", "--short", "HEAD", text=True).strip()
        dirty = [line for line in _git("status", "--porcelain", "--", "spg", "references", "verification",
                                       text=True).splitlines() if line.strip()]
    except (OSError, subprocess.SubprocessError):
        return "unknown (git unavailable)"
    if not dirty:
        return head
    folders = sorted({line[3:].split("/")[0] + "/" for line in dirty})
    return f"{head} with uncommitted changes in {', '.join(folders)}"


def provenance(study: str) -> str:
    """The first line of a study page: command, mode, levels, commit, date and wall time."""
    r = study_run(study)
    command = _COMMAND or f"verification.{study}.run(quick={r.quick}) from {shlex.join(sys.argv)}"
    mode = "quick (small levels; not the committed report)" if r.quick else "full"
    stamp = time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime())
    minutes = (time.perf_counter() - r.started) / 60.0
    return (f"_Produced by `{command}`; mode: {mode}; levels: {r.levels}; commit: {git_commit()}; "
            f"{stamp}; this study took {minutes:.1f} min._")


# -- source fingerprints and the case cache ---------------------------------------------------

def _digest(files) -> str:
    """sha1 (12 hex digits) over ``(file name, contents)`` pairs, in the given order."""
    h = hashlib.sha1()
    for name, data in files:
        h.update(name.encode())
        h.update(data)
    return h.hexdigest()[:12]


@lru_cache(maxsize=None)
def package_files(package: str) -> list[tuple[str, bytes]]:
    """``(path, bytes)`` of every ``*.py`` file of the imported ``package``, its sub-packages
    included (paths relative to the package folder, sorted). Read once per process."""
    import importlib

    folder = Path(importlib.import_module(package).__file__).parent
    files = sorted(f for f in folder.rglob("*.py") if "__pycache__" not in f.parts)
    return [(f.relative_to(folder).as_posix(), f.read_bytes()) for f in files]


@lru_cache(maxsize=None)
def package_hash(package: str) -> str:
    """Fingerprint of the Python sources of ``package`` (``spg`` or ``references``) as loaded by
    this process. Taken once per process, right after the import, so that it describes the code
    this process runs even if the files change on disk later; cached cases carry it in their key."""
    return _digest(package_files(package))


@lru_cache(maxsize=None)
def source_hash() -> str:
    """Fingerprint of ``spg`` and ``references`` together: part of every cache key, so a cached case
    is never reused after the numerics change."""
    return _digest(package_files("spg") + package_files("references"))


def _git(*args, text: bool = False):
    return subprocess.run(["git", "-C", str(ROOT), *args], capture_output=True, text=text, timeout=20,
                          check=True).stdout


def commit_package_hash(commit: str, package: str) -> str | None:
    """:func:`package_hash` of ``package`` as stored in ``commit`` (None if git fails)."""
    try:
        names = sorted(n for n in _git("ls-tree", "--name-only", commit, f"{package}/").decode().split()
                       if n.endswith(".py") and "/" not in n[len(package) + 1:])
        return _digest((Path(n).name, _git("show", f"{commit}:{n}")) for n in names)
    except (OSError, subprocess.SubprocessError):
        return None


@lru_cache(maxsize=None)
def code_state(package: str = "spg", depth: int = 20) -> str:
    """Which commit the ``package`` sources of this process correspond to.

    Compares :func:`package_hash` with the sources of the last ``depth`` commits (the files may
    carry uncommitted changes, or come from an older commit than HEAD).
    """
    mine = package_hash(package)
    try:
        log = _git("log", f"-{depth}", "--format=%h", text=True).split()
    except (OSError, subprocess.SubprocessError):
        return f"{package} sources {mine} (git unavailable)"
    for c in log:
        if commit_package_hash(c, package) == mine:
            return f"{package} sources {mine} = commit {c}" + ("" if c == log[0] else f" (HEAD is {log[0]})")
    return f"{package} sources {mine}: uncommitted changes on top of HEAD {log[0] if log else '?'}"


def _key(params: dict, sources: tuple = ("spg", "references")) -> str:
    src = source_hash() if tuple(sources) == ("spg", "references") else \
        _digest([pair for pkg in sources for pair in package_files(pkg)])
    blob = json.dumps({"v": CACHE_VERSION, "src": src, **params}, sort_keys=True, default=str)
    return hashlib.sha1(blob.encode()).hexdigest()[:16]


def cache_path(study: str, params: dict, sources: tuple = ("spg", "references")) -> Path:
    """Where :func:`cached` keeps the case ``params`` of ``study`` (``.json``; a long case may keep
    its checkpoint beside it, in the folder of the same name without the suffix)."""
    return CACHE / study / f"{_key(params, sources)}.json"


def json_round_trip(record: dict) -> dict:
    """``record`` as it reads back from JSON (numpy scalars and arrays become numbers and lists)."""
    return json.loads(json.dumps(record, default=_json_default))


def cached(study: str, params: dict, compute: Callable[[], dict], use_cache: bool = True,
           write: bool = True, sources: tuple = ("spg", "references")) -> dict:
    """``{**params, **compute()}`` for one case, from ``reports/.cache/<study>/`` if already computed.

    ``use_cache``: return a stored result if there is one. ``write``: store a computed result
    (replacing a stored one). With both False nothing touches the cache; every path returns
    the same JSON types. ``compute`` must return a JSON-serialisable dict (numbers, strings,
    lists, numpy scalars and arrays). ``sources``: the packages whose sources the key carries (a
    case that runs only spg code need not be recomputed when ``references`` changes).
    """
    path = cache_path(study, params, sources)
    if use_cache and path.exists():
        return json.loads(path.read_text())
    result = json_round_trip({**params, **compute()})
    if write:
        if CAPTURE is not None:  # a worker of verification.parallel: the client writes the entry
            CAPTURE[f"{study}/{path.name}"] = result
        else:
            store(f"{study}/{path.name}", result)
    return result


#: set by :func:`verification.parallel.capture_call` in a worker: cache entries computed there
#: are collected in this dict (relative path -> result) instead of being written
CAPTURE: dict | None = None


def store(relative: str, result: dict) -> None:
    """Write one cache entry ``reports/.cache/<relative>`` atomically."""
    path = CACHE / relative
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(f".{os.getpid()}.tmp")
    tmp.write_text(json.dumps(result))
    os.replace(tmp, path)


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


def richardson(h, f) -> tuple[float, float]:
    """Richardson extrapolation ``f(h) = f_0 + C h^p`` through three results ``f`` at spacings
    ``h`` (any order of the levels, any ratios): ``(f_0, p)``, with ``p`` the observed order found
    from ``(f_1 - f_2) / (f_2 - f_3) = (h_1^p - h_2^p) / (h_2^p - h_3^p)`` (levels sorted coarse to
    fine) by bisection on ``0.05 <= p <= 10``. Differences of opposite sign (not in the asymptotic
    range) or no root in that interval: ``(nan, nan)``."""
    h = np.asarray(h, float)
    f = np.asarray(f, float)
    o = np.argsort(-h)
    h, f = h[o], f[o]
    d1, d2 = f[0] - f[1], f[1] - f[2]
    if not (np.isfinite(d1) and np.isfinite(d2)) or d1 * d2 <= 0.0:
        return float("nan"), float("nan")
    target = d1 / d2

    def g(p):
        return (h[0] ** p - h[1] ** p) / (h[1] ** p - h[2] ** p) - target

    lo, hi = 0.05, 10.0
    if g(lo) * g(hi) > 0.0:
        return float("nan"), float("nan")
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if g(lo) * g(mid) <= 0.0:
            hi = mid
        else:
            lo = mid
    p = 0.5 * (lo + hi)
    C = d2 / (h[1] ** p - h[2] ** p)
    return float(f[2] - C * h[2] ** p), float(p)


# -- plots ---------------------------------------------------------------------------------------

def slope_triangle(ax, x0: float, y0: float, slope: float, width: float = 0.5, label: bool = True) -> None:
    """Draw a slope triangle on log-log axes with its lower-left corner at (x0, y0).

    ``width`` is the horizontal size in decades.
    """
    x1 = x0 * 10 ** width
    y1 = y0 * 10 ** (width * slope)
    ax.plot([x0, x1, x1, x0], [y0, y0, y1, y0], color="0.35", lw=0.9)
    if label:
        ax.text(x1 * 1.05, np.sqrt(y0 * y1), f"{slope:.2g}", fontsize=8, color="0.25", va="center")


def _tick_label(v: float) -> str:
    return f"{v:.4g}"


def log_axis(ax, axis: str, values, at_values: bool = False, max_ticks: int = 8) -> None:
    """Put ``axis`` ("x" or "y") of ``ax`` on a log scale with a few readable tick labels.

    matplotlib labels the minor ticks of a log axis that spans less than about a decade
    (``2x10^-1 3x10^-1 ...``), which run into one another; here only major ticks carry labels:

    * ``at_values``: the major ticks are the distinct plotted ``values`` themselves (e.g. the
      refinement levels h), thinned to at most ``max_ticks``, labelled like ``0.375``;
    * otherwise, for data spanning two decades or more, the powers of ten (``10^-3``); for a
      narrower span, the numbers 1, 2, 5 x 10^k inside the axis limits (1..9 x 10^k if that
      gives fewer than three), labelled like ``0.02``.

    Call it after plotting and after setting the limits.
    """
    from matplotlib import ticker

    v = np.asarray(values, float).ravel()
    v = np.unique(v[np.isfinite(v) & (v > 0)])
    ax.set_xscale("log") if axis == "x" else ax.set_yscale("log")
    target = ax.xaxis if axis == "x" else ax.yaxis
    target.set_minor_formatter(ticker.NullFormatter())
    if v.size == 0:
        return
    if at_values:
        step = int(np.ceil(v.size / max_ticks))
        ticks = v[::-1][::step][::-1]  # keep the largest value, thin from there
    else:
        if v[-1] / v[0] >= 100.0:
            target.set_major_locator(ticker.LogLocator(base=10.0, numticks=max_ticks + 4))
            target.set_major_formatter(ticker.LogFormatterSciNotation(labelOnlyBase=True))
            return
        lim = ax.get_xlim() if axis == "x" else ax.get_ylim()
        lo, hi = min(v[0], *lim), max(v[-1], *lim)
        lo = v[0] / 1.5 if lo <= 0 else lo
        k0, k1 = int(np.floor(np.log10(lo))), int(np.ceil(np.log10(hi)))
        ticks = np.array([])
        for mantissas in ((1.0, 2.0, 5.0), tuple(range(1, 10))):
            cand = np.array([m * 10.0 ** k for k in range(k0, k1 + 1) for m in mantissas])
            ticks = cand[(cand >= lo * (1 - 1e-9)) & (cand <= hi * (1 + 1e-9))]
            if ticks.size >= 3:
                break
        if ticks.size > max_ticks:
            ticks = ticks[::int(np.ceil(ticks.size / max_ticks))]
    target.set_major_locator(ticker.FixedLocator(ticks))
    target.set_major_formatter(ticker.FixedFormatter([_tick_label(t) for t in ticks]))


def new_figure(ncols: int = 1, width: float = 5.0, height: float = 4.0):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, ncols, figsize=(width * ncols, height), squeeze=False)
    return fig, axes[0]


def save_figure(fig, study: str, name: str, tight_layout: bool = True, **savefig_kwargs) -> str:
    """Save ``fig`` as ``name`` in :func:`study_dir` and close it; return ``name``.

    A figure of a quick run carries a "quick levels" mark in its lower right corner, so that it
    cannot be mistaken for a committed full-level plot.
    """
    import matplotlib.pyplot as plt

    if tight_layout:
        fig.tight_layout()
    if study_run(study).quick:
        fig.text(0.998, 0.002, "quick levels (python -m verification --quick)", ha="right", va="bottom",
                 fontsize=7, color="C3")
    path = study_dir(study) / name
    fig.savefig(path, **{"dpi": 110, **savefig_kwargs})
    plt.close(fig)
    return name


# -- markdown ------------------------------------------------------------------------------------

def markdown_table(df, floatfmt: str = ".4g", index: bool = True) -> str:
    return df.to_markdown(floatfmt=floatfmt, index=index)


def write_csv(df, study: str, name: str, index: bool = True) -> str:
    df.to_csv(study_dir(study) / name, index=index)
    return name


def write_markdown(study: str, title: str, body: list[str]) -> Path:
    """Write ``<study>.md`` in :func:`study_dir`: the :func:`provenance` line, the title, the body."""
    text = f"{provenance(study)}\n\n# {title}\n\n" + "\n\n".join(body) + "\n"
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


def _page_origin(page: Path) -> str:
    """The provenance line of a generated page (pages written before it existed carry a
    ``_Generated ..._`` line under the title instead)."""
    for line in page.read_text().splitlines()[:5]:
        if line.startswith(("_Produced by", "_Generated")):
            return line.strip().strip("_")
    return "origin not stated"


def write_index(quick: bool = False) -> Path:
    """``index.md`` of :func:`report_root`: this run's provenance and environment, and for every
    study its page (with the page's own provenance), tables and plots."""
    root = report_root(quick)
    root.mkdir(parents=True, exist_ok=True)
    env = environment()
    command = _COMMAND or shlex.join(sys.argv)
    mode = "quick (small levels; not the committed reports)" if quick else "full"
    lines = [f"_Index written by `{command}`; mode: {mode}; commit: {git_commit()}; {env['date']}. "
             "Each study page states on its first line the command, mode and levels that produced it._", "",
             "# spg verification and benchmark reports" + (" (quick levels)" if quick else ""), "",
             "Each study's page states what is compared, against which reference, and the measured numbers. "
             + ("These are quick-level results, written to `reports/quick/` (not committed); the committed "
                "full-level reports are in [../index.md](../index.md)." if quick else
                "Quick-level runs (`--quick`) write to `reports/quick/` instead (not committed)."),
             "", "## Environment of the run that wrote this index", "",
             "| item | value |", "|---|---|"]
    lines += [f"| {k} | {v} |" for k, v in env.items()]
    lines += ["", "## Studies", ""]
    for d in sorted(p for p in root.iterdir() if p.is_dir() and not p.name.startswith(".")
                    and not (p == QUICK_REPORTS and not quick)):
        files = sorted(f for f in d.iterdir() if f.is_file())
        if not files:
            continue
        lines.append(f"### {d.name}")
        lines.append("")
        for f in files:
            if f.suffix == ".md":
                lines.append(f"- report: [{d.name}/{f.name}]({d.name}/{f.name}) ({_page_origin(f)})")
        for f in files:
            if f.suffix == ".csv":
                lines.append(f"- table: [{d.name}/{f.name}]({d.name}/{f.name})")
        for f in files:
            if f.suffix == ".png":
                lines.append(f"- plot: [{d.name}/{f.name}]({d.name}/{f.name})")
        lines.append("")
    path = root / "index.md"
    path.write_text("\n".join(lines) + "\n")
    return path


def run_job(job) -> tuple:
    """Run an explicit job to its end: ``(status, history, steps, resets)``. A run that stops with
    a :class:`spg.RunError` (J <= 0, an energy balance above the limit, a material that cannot
    return) is a result, not an error: status ``"failed: <message>"`` and the history up to the
    stop."""
    import pandas as pd
    import spg
    from spg.explicit.job import HISTORY_COLUMNS

    try:
        res = job.run(progress=False)
        return "completed", res.history, res.steps, res.resets
    except spg.RunError as exc:
        return (f"failed: {str(exc)[:300]}", pd.DataFrame(job.rows, columns=list(HISTORY_COLUMNS)),
                job.integ.step, job.resets)

