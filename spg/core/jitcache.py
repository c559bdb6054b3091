"""Keep numba's on-disk kernel cache consistent with the kernel sources.

numba's ``cache=True`` keys a cached kernel by its own source file (its modification time and
size). A kernel that inlines a function from another module (``inline="always"``), or reads a
global constant of another module, keeps its cached machine code when only that other module
changes: after an edit, a ``git pull`` or a checkout of another commit it runs the old code.
This happened in the project (a changed window function in ``approximation/kernels/window.py``
inlined into ``approximation/kernels/shape.py``).

:func:`ensure_consistent` therefore stamps every ``kernels/__pycache__`` folder of spg with one
digest of *all* kernel sources (and the numba and Python versions); when the stamp differs from
the current digest, the cached kernels of spg (``*.nbi``, ``*.nbc``) are deleted and numba
compiles afresh on first use. It runs when :mod:`spg` is imported, before any kernel is called.
With ``NUMBA_CACHE_DIR`` set, numba keeps its cache elsewhere and nothing is done here (a fresh
directory per run, as ``.ci/run`` does, is then the remedy). Folders that cannot be written (a
read-only installation) are left alone.
"""
from __future__ import annotations

import hashlib
import os
import sys
from pathlib import Path

#: the stamp file written into each kernels/__pycache__ folder
STAMP = "spg-kernels.stamp"
ROOT = Path(__file__).resolve().parent.parent


def kernel_dirs(root: Path = ROOT) -> list[Path]:
    """The ``kernels`` folders of the package (sorted)."""
    return sorted(p for p in root.rglob("kernels") if p.is_dir() and "__pycache__" not in p.parts)


def digest(dirs) -> str:
    """sha1 of the kernel sources of ``dirs`` (path relative to their parent and content) and of
    the numba and Python versions."""
    import numba

    h = hashlib.sha1(f"numba {numba.__version__} python {sys.version_info[:3]}".encode())
    for d in dirs:
        for f in sorted(Path(d).glob("*.py")):
            h.update(f"{d.parent.name}/{d.name}/{f.name}".encode())
            h.update(f.read_bytes())
    return h.hexdigest()


def ensure_consistent(root: Path = ROOT) -> int:
    """Delete spg's cached kernels when any kernel source changed since they were cached.
    Returns the number of cache files deleted (0 when consistent, or when ``NUMBA_CACHE_DIR``
    is set, or when a folder is not writable)."""
    if os.environ.get("NUMBA_CACHE_DIR"):
        return 0
    dirs = kernel_dirs(root)
    want = digest(dirs)
    removed = 0
    for d in dirs:
        cache = d / "__pycache__"
        stamp = cache / STAMP
        try:
            if stamp.is_file() and stamp.read_text().strip() == want:
                continue
            cache.mkdir(exist_ok=True)  # a fresh tree: the caches numba writes next are of these sources
            for f in list(cache.glob("*.nbi")) + list(cache.glob("*.nbc")):
                try:
                    f.unlink()
                    removed += 1
                except FileNotFoundError:  # another process removed it first
                    pass
            tmp = cache / f"{STAMP}.{os.getpid()}"
            tmp.write_text(want + "\n")
            os.replace(tmp, stamp)
        except OSError:  # read-only installation: numba cannot write there either
            continue
    return removed


__all__ = ["STAMP", "digest", "ensure_consistent", "kernel_dirs"]
