"""Names made unique in file order, as readers that bind animation by name need them."""
from __future__ import annotations

from collections.abc import Iterable


def made_unique(names: Iterable[str], reserved: Iterable[str] = ()) -> list[str]:
    """`names` in order, a repeat (or a clash with `reserved`) suffixed _2, _3, ..."""
    taken, out = set(reserved), []
    for name in names:
        candidate, k = name, 2
        while candidate in taken:
            candidate, k = f"{name}_{k}", k + 1
        taken.add(candidate)
        out.append(candidate)
    return out
