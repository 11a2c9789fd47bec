"""Values derived from an object once, kept as long as the object lives.

The planner's models and environments hold arrays, so they neither hash nor
compare cheaply; their derived data (kernel tables, search trees) is keyed by
the object's identity and dropped when the object is collected.
"""

from __future__ import annotations

import weakref
from collections.abc import Callable
from typing import Any

_CACHE: dict[tuple[int, Any], tuple[weakref.ref, Any]] = {}


def derived(obj: object, key: Any, build: Callable[[], Any]) -> Any:
    """``build()`` the first time ``(obj, key)`` is asked for, the same value afterwards."""
    slot = (id(obj), key)
    hit = _CACHE.get(slot)
    if hit is not None and hit[0]() is obj:
        return hit[1]
    value = build()
    _CACHE[slot] = (weakref.ref(obj), value)
    weakref.finalize(obj, _CACHE.pop, slot, None)
    return value
