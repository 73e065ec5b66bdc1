"""Results derived from one in-memory object (a prepared mesh) kept while it lives.

A warm process (the MeshLab plugin, the Python API, a batch worker, `bench/bench_rig.py`)
re-matches motions on the same prepared mesh: what depends only on the mesh (vertex labels,
the smoothing operator, the inside test, the re-read source mesh, the landmarks' motion-free
evidence) or only on the fitted skeleton (skin weights) is made once. Keyed by the owner's
identity (weakly, so nothing outlives it), then by a key of the caller's; the owner must not be
mutated (a prepared mesh is a frozen dataclass of arrays nobody writes to).
"""
from __future__ import annotations

import weakref
from typing import Callable, Hashable, TypeVar

T = TypeVar("T")

_BY_OWNER: "weakref.WeakKeyDictionary[object, dict]" = weakref.WeakKeyDictionary()


def remembered(owner: object, key: Hashable, make: Callable[[], T], limit: int | None = None) -> T:
    """`make()` the first time for (owner, key), the same object afterwards while owner lives.
    `limit`: at most that many keys of this key's kind are kept for the owner (the oldest go),
    so a long-lived process re-matching many motions on one mesh does not grow without bound."""
    try:
        slot = _BY_OWNER.get(owner)
    except TypeError:  # an owner without weak references (a plain namespace in a test): nothing is kept
        return make()
    if slot is None:
        slot = {}
        _BY_OWNER[owner] = slot
    if key not in slot:
        value = make()
        if limit is not None:
            same = [k for k in slot if _kind(k) == _kind(key)]
            for old in same[: max(0, len(same) - limit + 1)]:
                del slot[old]
        slot[key] = value
    return slot[key]


def _kind(key: Hashable) -> Hashable:
    """A key's kind: a tuple key's first item, else the key itself."""
    return key[0] if isinstance(key, tuple) else key


def forget(owner: object | None = None, kind: str | None = None, keep: tuple = ()) -> None:
    """Drop what is remembered for `owner` (every owner when None), or only its keys of `kind`
    (a string key, or a tuple key's first item): a cold start for benches and tests. `keep`:
    kinds of the owner's keys left in place (a later step still asks them)."""
    if owner is None:
        _BY_OWNER.clear()
    elif kind is None and keep:
        slot = _BY_OWNER.get(owner, {})
        for key in [k for k in slot if _kind(k) not in keep]:
            del slot[key]
    elif kind is None:
        _BY_OWNER.pop(owner, None)
    else:
        slot = _BY_OWNER.get(owner, {})
        for key in [k for k in slot if _kind(k) == kind]:
            del slot[key]


def kept(owner: object, key: Hashable, default=None):
    """What is remembered for (owner, key), or `default`; nothing is made or stored."""
    try:
        slot = _BY_OWNER.get(owner)
    except TypeError:
        return default
    return default if slot is None else slot.get(key, default)
