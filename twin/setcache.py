"""What is built once per set (mesh) and kept for the next calls on the same set.

Embree scenes and the occluder tables of :mod:`twin.shadows` depend on the set only (a mesh's
arrays are read-only), so a live console that re-plans or re-predicts after a settings change
re-uses them instead of building them again. Entries are keyed by the mesh object (identity,
checked through a weak reference) and by what was built; at most :data:`SETS_KEPT` sets are
kept, the least recently used dropped first.
"""

from __future__ import annotations

import threading
import weakref
from collections.abc import Callable
from typing import TypeVar

from twin.geometry import Mesh

T = TypeVar("T")

#: sets whose tables are kept
SETS_KEPT = 4
_SETS: dict[int, tuple[weakref.ref, dict]] = {}
_LOCK = threading.Lock()


def for_set(mesh: Mesh, key: tuple, build: Callable[[], T]) -> T:
    """``build()`` for ``mesh`` and ``key``, made once per set and kept (see the module).

    ``build`` runs outside the lock, so it may itself call :func:`for_set` or hand work to the
    shared executor; two threads that miss at once both build, and the first one kept wins.
    """
    with _LOCK:
        tables = _tables(mesh)
        if key in tables:
            return tables[key]
    made = build()
    with _LOCK:
        return _tables(mesh).setdefault(key, made)


def _tables(mesh: Mesh) -> dict:
    """The kept tables of ``mesh``, marked most recently used (call with the lock held)."""
    entry = _SETS.pop(id(mesh), None)
    if entry is None or entry[0]() is not mesh:
        entry = (weakref.ref(mesh), {})
    _SETS[id(mesh)] = entry  # most recent last
    while len(_SETS) > SETS_KEPT:
        del _SETS[next(iter(_SETS))]
    return entry[1]


def forget() -> None:
    """Drop every kept table (tests; a set whose arrays were changed in place)."""
    with _LOCK:
        _SETS.clear()
