"""lazyrig: fit a motion file's own skeleton inside a skeleton-less human mesh (LMSA).

The import package is built from the repository's `filters/` folder; `lazyrig.cli` comes
from `cli/`. The method's stages are packages (mesh, fit, skin, animate), formats under
`lazyrig.formats`, the MeshLab side (`lazyrig.meshlab.apply.apply_filter`) under `lazyrig.meshlab`.
"""
from __future__ import annotations

__version__ = "0.1.0"
