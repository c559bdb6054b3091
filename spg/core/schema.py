"""Scene keys declared by their owners, and the checks that read them.

Every class that owns a part of a scene (a material, a boundary condition, an effect, a
geometry shape) declares its keys once, as a tuple of :class:`Key`; the scene parser reads a
table against that tuple with :func:`read`. Every refusal names the key as the user wrote it
(``material.E``, ``boundary[1].normal``), shows the value and says what is allowed::

    SCENE_KEYS = (
        Key("E", "real", required=True, lo=0.0, lo_open=True, doc="Young's modulus (Pa)"),
        Key("nu", "real", required=True, lo=-1.0, lo_open=True, hi=0.5, hi_open=True),
        Key("plane", "str", choices=("x", "y", "z"), default="x"),
    )

Types: ``"real"`` (finite float), ``"int"``, ``"bool"``, ``"str"`` (with optional ``choices``),
``"vector"`` (``length`` numbers; ``length="dim"`` is the scene's dimension), ``"strings"`` (a
non-empty list of strings out of ``choices``), ``"table"`` (a dict, checked by its owner) and
``"any"``.
"""
from __future__ import annotations

import numbers
from dataclasses import dataclass
from typing import Any

import numpy as np

from .errors import InputError, InputTypeError

TYPES = ("real", "int", "bool", "str", "vector", "strings", "table", "any")


def fail(key: str, value, allowed: str, cls=InputError):
    """Raise ``cls`` saying ``key = value is not allowed: allowed`` (a very long value shortened)."""
    shown = repr(value)
    if len(shown) > 80:
        shown = f"{shown[:30]}...{shown[-10:]} ({len(shown)} characters)"
    raise cls(f"{key} = {shown} is not allowed: {allowed}")


def real(key: str, value, lo=None, lo_open: bool = False, hi=None, hi_open: bool = False) -> float:
    """A finite real number inside the optional bounds (bool refused)."""
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        fail(key, value, "expected a real number", InputTypeError)
    try:
        v = float(value)
    except OverflowError:
        fail(key, value, "expected a number representable as a double (|x| < 1.8e308)")
    if not np.isfinite(v):
        fail(key, value, "expected a finite number")
    if lo is not None and (v < lo or (lo_open and v == lo)):
        fail(key, value, f"expected a number {'>' if lo_open else '>='} {lo}")
    if hi is not None and (v > hi or (hi_open and v == hi)):
        fail(key, value, f"expected a number {'<' if hi_open else '<='} {hi}")
    return v


def integer(key: str, value, lo=None) -> int:
    """An integer ``>= lo`` (bool refused)."""
    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        fail(key, value, "expected an integer", InputTypeError)
    if lo is not None and value < lo:
        fail(key, value, f"expected an integer >= {lo}")
    return int(value)


def string(key: str, value, allowed=None) -> str:
    """A string, out of ``allowed`` if given."""
    if not isinstance(value, str):
        fail(key, value, f"expected a string{'' if allowed is None else ' out of ' + str(list(allowed))}",
             InputTypeError)
    if allowed is not None and value not in allowed:
        fail(key, value, f"expected one of {list(allowed)}")
    return value


def vector(key: str, value, n: int) -> np.ndarray:
    """A list of ``n`` finite numbers as a float array."""
    if not isinstance(value, (list, tuple)) or len(value) != n:
        fail(key, value, f"expected a list of {n} numbers", InputTypeError)
    return np.array([real(f"{key}[{i}]", v) for i, v in enumerate(value)])


def table(d: dict, name: str) -> dict:
    """The table ``d[name]`` (an empty dict when absent)."""
    t = d.get(name, {})
    if not isinstance(t, dict):
        fail(f"[{name}]", t, "expected a table", InputTypeError)
    return t


def check_keys(tab: dict, name: str, allowed, required=()) -> None:
    """Refuse unknown keys and missing required keys of a table called ``name``."""
    unknown = sorted(set(tab) - set(allowed))
    if unknown:
        raise InputError(f"[{name}]: unknown key(s) {unknown}; allowed: {sorted(allowed)}")
    missing = [k for k in required if k not in tab]
    if missing:
        raise InputError(f"[{name}]: missing key(s) {missing} (required: {list(required)})")


@dataclass(frozen=True)
class Key:
    """One scene key: its name, type, whether it is required, its default and its range.

    ``lo`` / ``hi`` bound reals (``lo_open`` / ``hi_open``: strict) and ints (``lo``);
    ``choices`` restricts strings; ``length`` is the length of a vector (an int or ``"dim"``);
    ``doc`` says what the key means, with its unit.
    """

    name: str
    type: str = "real"
    required: bool = False
    default: Any = None
    lo: float | None = None
    lo_open: bool = False
    hi: float | None = None
    hi_open: bool = False
    choices: tuple | None = None
    length: int | str | None = None
    doc: str = ""

    def __post_init__(self):
        if self.type not in TYPES:
            raise ValueError(f"Key {self.name!r}: type must be one of {TYPES}, got {self.type!r}")

    def read(self, value, where: str, dim: int | None = None):
        """Check one value; ``where`` is the key's full name in messages."""
        t = self.type
        if t == "real":
            return real(where, value, self.lo, self.lo_open, self.hi, self.hi_open)
        if t == "int":
            return integer(where, value, self.lo)
        if t == "bool":
            if not isinstance(value, bool):
                fail(where, value, "expected true or false", InputTypeError)
            return value
        if t == "str":
            return string(where, value, self.choices)
        if t == "vector":
            n = dim if self.length == "dim" else self.length
            return vector(where, value, int(n))
        if t == "strings":
            allowed = list(self.choices) if self.choices is not None else None
            if not isinstance(value, list) or not value:
                fail(where, value, f"expected a list out of {allowed}", InputTypeError)
            return [string(where, v, self.choices) for v in value]
        if t == "table":
            if not isinstance(value, dict):
                fail(where, value, "expected a table", InputTypeError)
            return dict(value)
        return value


def key_names(keys) -> set:
    return {k.name for k in keys}


def read(tab: dict, keys, name: str, dim: int | None = None, extra=(), prefix: str | None = None) -> dict:
    """Read the table ``tab`` (called ``[name]`` in messages) against the declared ``keys``.

    Unknown keys (other than ``extra``, names a caller reads itself) and missing required keys
    are refused; every present key is checked; absent optional keys take their defaults (keys
    whose default is None are left out). ``prefix`` (default ``name``) starts the per-key names,
    ``prefix.key``. Returns a new dict of checked values.
    """
    prefix = name if prefix is None else prefix
    check_keys(tab, name, key_names(keys) | set(extra), [k.name for k in keys if k.required])
    out = {}
    for k in keys:
        if k.name in tab:
            out[k.name] = k.read(tab[k.name], f"{prefix}.{k.name}", dim)
        elif k.default is not None:
            out[k.name] = k.default
    return out


__all__ = ["Key", "TYPES", "check_keys", "fail", "integer", "key_names", "read", "real", "string", "table",
           "vector"]
