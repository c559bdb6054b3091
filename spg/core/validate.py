"""Small argument validators shared by spg's public entry points.

Each function takes the argument's name (as the user wrote it, e.g. ``"E"`` or
``"dirichlet[0].components"``) and the value, and either returns the value in canonical form
or raises an :class:`spg.InputError` (a ``ValueError``) / :class:`spg.InputTypeError` (a
``TypeError``) whose message names the argument, shows the bad value and says what is
allowed. Booleans are never accepted where a number is expected (``True`` is not 1 here).
"""
from __future__ import annotations

import numbers

import numpy as np

from .errors import InputError, InputTypeError


def show(value, limit: int = 80) -> str:
    """``repr(value)`` cut to ``limit`` characters, for messages."""
    text = repr(value)
    return text if len(text) <= limit else text[: limit - 3] + "..."


def _is_bool(value) -> bool:
    return isinstance(value, (bool, np.bool_))


def real_float(name: str, value) -> float:
    """``value`` as a finite Python float (ints and numpy scalars accepted; bool, complex,
    strings and None refused)."""
    if _is_bool(value) or not isinstance(value, (numbers.Real, np.floating, np.integer)):
        if isinstance(value, np.ndarray) and value.ndim == 0 and not _is_bool(value.item()):
            return real_float(name, value.item())
        raise InputTypeError(f"{name} must be a real number, got {show(value)} ({type(value).__name__})")
    v = float(value)
    if not np.isfinite(v):
        raise InputError(f"{name} must be finite, got {v!r}")
    return v


def positive_float(name: str, value, *, min_value: float = 0.0, max_value: float = np.inf,
                   inclusive_min: bool = False) -> float:
    """A finite real number ``> min_value`` (``>=`` when ``inclusive_min``) and ``<= max_value``.

    The defaults give a strictly positive number. Use ``min_value``/``max_value`` for a
    physically meaningful range (e.g. a Young's modulus representable without overflow).
    """
    v = real_float(name, value)
    low_ok = v >= min_value if inclusive_min else v > min_value
    if not low_ok or v > max_value:
        lo = "[" if inclusive_min else "("
        hi = f"{max_value:g}]" if np.isfinite(max_value) else "inf)"
        raise InputError(f"{name} must be in {lo}{min_value:g}, {hi}, got {v!r}")
    return v


def int_value(name: str, value, *, min_value: int | None = None, max_value: int | None = None) -> int:
    """An integer (Python or numpy integer; a float only if it is integral, e.g. ``3.0``).

    Refuses bool, strings, non-integral floats and None.
    """
    if _is_bool(value):
        raise InputTypeError(f"{name} must be an integer, got the boolean {value!r}")
    if isinstance(value, (numbers.Integral, np.integer)):
        v = int(value)
    elif isinstance(value, (numbers.Real, np.floating)):
        f = float(value)
        if not np.isfinite(f) or f != round(f):
            raise InputError(f"{name} must be an integer, got {value!r}")
        v = int(f)
    else:
        raise InputTypeError(f"{name} must be an integer, got {show(value)} ({type(value).__name__})")
    if min_value is not None and v < min_value:
        raise InputError(f"{name} must be >= {min_value}, got {v}")
    if max_value is not None and v > max_value:
        raise InputError(f"{name} must be <= {max_value}, got {v}")
    return v


def bool_value(name: str, value) -> bool:
    """``True`` or ``False`` (numpy booleans accepted); strings such as ``"no"``, numbers and
    None are refused."""
    if not _is_bool(value):
        raise InputTypeError(f"{name} must be True or False, got {show(value)} ({type(value).__name__})")
    return bool(value)


def seed_value(name: str, value):
    """A random seed: a non-negative integer, None, or a ``numpy.random.SeedSequence`` /
    ``Generator`` / ``BitGenerator`` (what ``numpy.random.default_rng`` accepts)."""
    if value is None or isinstance(value, (np.random.SeedSequence, np.random.Generator, np.random.BitGenerator)):
        return value
    return int_value(name, value, min_value=0)


def choice(name: str, value, allowed) -> str:
    """One of the strings in ``allowed``."""
    if not isinstance(value, str):
        raise InputTypeError(f"{name} must be one of {tuple(allowed)}, got {show(value)} ({type(value).__name__})")
    if value not in allowed:
        raise InputError(f"{name} must be one of {tuple(allowed)}, got {value!r}")
    return value


def _numeric_array(name: str, value) -> np.ndarray:
    if value is None or isinstance(value, (str, bytes)):
        raise InputTypeError(f"{name} must be an array of real numbers, got {show(value)} ({type(value).__name__})")
    try:
        a = np.asarray(value)
    except (TypeError, ValueError) as exc:  # ragged nested sequences
        raise InputError(f"{name} must be a rectangular array of real numbers, got {show(value)}: {exc}") from None
    if a.dtype == bool:
        raise InputTypeError(f"{name} must hold real numbers, got a boolean array")
    if a.dtype.kind == "c":
        raise InputTypeError(f"{name} must hold real numbers, got complex values")
    if a.dtype.kind in "USV" or (a.dtype.kind == "O" and any(isinstance(v, (str, bytes)) for v in a.reshape(-1))):
        raise InputTypeError(f"{name} must hold real numbers, got strings ({show(value)})")
    if a.dtype.kind not in "iuf":
        try:
            a = a.astype(float)
        except (TypeError, ValueError):
            raise InputTypeError(f"{name} must hold real numbers, got dtype {a.dtype} ({show(value)})") from None
    return a.astype(float, copy=False)


def finite_array(name: str, value, shape=None) -> np.ndarray:
    """``value`` as a float64 array with finite entries.

    ``shape`` is a tuple whose entries are ints (required length) or None (any length);
    e.g. ``(None, 2)`` for an (N, 2) array. Booleans, complex numbers and strings are refused.
    """
    a = _numeric_array(name, value)
    if shape is not None:
        ok = a.ndim == len(shape) and all(s is None or s == n for s, n in zip(shape, a.shape))
        if not ok:
            want = "(" + ", ".join("n" if s is None else str(s) for s in shape) + ("," if len(shape) == 1 else "") + ")"
            raise InputError(f"{name} must have shape {want}, got shape {a.shape}")
    bad = np.flatnonzero(~np.isfinite(a.reshape(-1)))
    if bad.size:
        idx = np.unravel_index(int(bad[0]), a.shape) if a.ndim else ()
        raise InputError(f"{name} must be finite; entry {tuple(int(i) for i in idx)} is {a.reshape(-1)[bad[0]]!r}")
    return a


def int_array(name: str, value, ndim: int = 1) -> np.ndarray:
    """An int64 array of ``ndim`` dimensions; floats are accepted only when integral."""
    if value is None or isinstance(value, (str, bytes)):
        raise InputTypeError(f"{name} must be an array of integers, got {show(value)} ({type(value).__name__})")
    try:
        a = np.asarray(value)
    except (TypeError, ValueError) as exc:
        raise InputError(f"{name} must be a rectangular array of integers: {exc}") from None
    if a.ndim != ndim:
        raise InputError(f"{name} must be a {ndim}D array of integers, got shape {a.shape}")
    if a.dtype == bool:
        raise InputTypeError(f"{name} must hold integers, got booleans {show(value)}")
    if np.issubdtype(a.dtype, np.integer):
        return a.astype(np.int64)
    if a.dtype.kind != "f":
        raise InputTypeError(f"{name} must hold integers, got dtype {a.dtype} ({show(value)})")
    if not np.all(np.isfinite(a)) or np.any(a != np.round(a)):
        raise InputError(f"{name} must hold integers, got {show(value)}")
    return a.astype(np.int64)


def points_array(name: str, value, dim: int) -> np.ndarray:
    """Evaluation points as a (P, dim) float64 array; a single point (dim,) becomes (1, dim).

    For ``Solution.displacement`` and friends: a 3D array (e.g. a meshgrid stack) is refused
    with a hint to reshape it.
    """
    a = _numeric_array(name, value)
    if a.ndim == 1 and a.shape[0] == dim:
        a = a[None, :]
    if a.ndim != 2 or a.shape[1] != dim:
        hint = f"; reshape it with points.reshape(-1, {dim})" if a.ndim > 2 and a.shape[-1] == dim else ""
        raise InputError(f"{name} must have shape (P, {dim}) (or ({dim},) for one point), got shape {a.shape}{hint}")
    return finite_array(name, a)


def instance_of(name: str, value, cls, hint: str = ""):
    """``value`` if it is an instance of ``cls`` (a class or tuple of classes), else InputTypeError."""
    if not isinstance(value, cls):
        names = " or ".join(c.__name__ for c in (cls if isinstance(cls, tuple) else (cls,)))
        raise InputTypeError(f"{name} must be a {names}, got {show(value)} ({type(value).__name__})"
                             + (f"; {hint}" if hint else ""))
    return value


__all__ = ["instance_of", "real_float", "positive_float", "int_value", "bool_value", "seed_value", "choice",
           "finite_array",
           "int_array", "points_array"]
