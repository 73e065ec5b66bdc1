"""lazyrig: fit a motion file's own skeleton inside a skeleton-less human mesh (LMSA).

The import package is built from the repository's `filters/` folder; `lazyrig.cli` comes
from `cli/`. Steps live one module each; formats under `lazyrig.formats`.
"""
from __future__ import annotations

__version__ = "0.1.0"


def apply_filter(ms, name: str, **params):
    """Apply the LMSA filter `name` (pymeshlab-style name or display name) to a MeshSet."""
    from lazyrig.meshlab.registry import apply_filter as _apply

    return _apply(ms, name, **params)
