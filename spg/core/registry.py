"""Registries: scene names -> the classes that own them (materials, conditions, effects, shapes).

A material, a kinematic condition, an effect or a geometry shape is one module that defines a
class and registers it under the name a scene uses::

    from spg.materials import MATERIALS, Material

    @MATERIALS.register("neo_hookean")
    class NeoHookean(Material):
        ...

Registering needs no edit of :mod:`spg`; the scene parser asks the registry for the owner of a
name and the owner declares its own scene keys (:mod:`spg.core.schema`). Registering a name
twice is refused unless ``replace=True`` (a test or a user who wants to swap an implementation
says so).
"""
from __future__ import annotations

from .errors import InputError, InputTypeError


class Registry:
    """Name -> class for one kind of scene item (``kind`` names it in messages, e.g. "material")."""

    def __init__(self, kind: str, key: str):
        #: what is registered ("material", "boundary condition", ...)
        self.kind = kind
        #: the scene key whose value is a registered name ("material.model", "boundary[].type", ...)
        self.key = key
        self._items: dict[str, type] = {}

    def register(self, name: str, *, replace: bool = False):
        """Class decorator: register the class under ``name`` and set its ``name`` attribute."""
        if not isinstance(name, str) or not name.isidentifier():
            raise InputTypeError(f"a {self.kind} name must be an identifier string, got {name!r}")

        def deco(cls):
            old = self._items.get(name)
            if old is not None and old is not cls and not replace:
                raise InputError(f"{self.kind} {name!r} is already registered ({old.__module__}.{old.__qualname__}); "
                                 f"pass replace=True to replace it")
            cls.name = name
            self._items[name] = cls
            return cls

        return deco

    def unregister(self, name: str) -> None:
        """Remove ``name`` (tests that register a temporary class)."""
        self._items.pop(name, None)

    def get(self, name: str, key: str | None = None):
        """The class registered under ``name``; InputError naming ``key`` and the names allowed."""
        key = self.key if key is None else key
        if not isinstance(name, str):
            raise InputTypeError(f"{key} = {name!r} is not allowed: expected a string out of {list(self.names())}")
        if name not in self._items:
            raise InputError(f"{key} = {name!r} is not allowed: expected one of {list(self.names())}")
        return self._items[name]

    def names(self) -> tuple[str, ...]:
        """Registered names in registration order (built-ins first)."""
        return tuple(self._items)

    def items(self):
        return tuple(self._items.items())

    def __contains__(self, name) -> bool:
        return name in self._items

    def __iter__(self):
        return iter(self._items)

    def __len__(self) -> int:
        return len(self._items)

    def __repr__(self) -> str:
        return f"Registry({self.kind!r}: {list(self._items)})"


__all__ = ["Registry"]
