"""Scene dicts with changes, for the scene tests."""
from __future__ import annotations


def with_changes(base: dict, **changes) -> dict:
    """A deep copy of the scene dict ``base`` with ``table__key = value`` changes (None deletes
    the key) and ``table = value`` replacements (None deletes the table)."""
    import copy

    d = copy.deepcopy(base)
    for k, v in changes.items():
        if "__" in k:
            t, key = k.split("__", 1)
            d.setdefault(t, {})
            if v is None:
                d[t].pop(key, None)
            else:
                d[t][key] = v
        elif v is None:
            d.pop(k, None)
        else:
            d[k] = v
    return d
