"""scipy.sparse.csgraph's graph routines, from their compiled modules loaded by themselves.

`from scipy.sparse.csgraph import dijkstra` runs the package's __init__, whose `laplacian`
imports scipy.sparse.linalg and with it scipy.linalg (~0.035 s of CPU and ~12 MB of a cold rig:
makehuman_base on the 2-core machine), which no rig uses. The shortest paths and the connected
components live in the compiled `_shortest_path` and `_traversal`, whose only imports are numpy,
scipy.sparse and the package's `_validation` (with `_tools`): those four are loaded alone, each
under its own name, so a later `import scipy.sparse.csgraph` finds them (one set of functions), as
`lazyrig.mesh.nearest.kd_tree` loads cKDTree's module. `from lazyrig.sparse_graph import dijkstra`
gives scipy's own function object (every result scipy's, bit for bit); the package's, where the
process has it already or the modules cannot be loaded alone (another scipy layout).
Importing this module loads nothing: a routine is found when it is first asked for."""
from __future__ import annotations

import functools
import importlib
import importlib.machinery
import importlib.util
import os
import sys
import threading

PACKAGE = "scipy.sparse.csgraph"  # not tuning: where scipy keeps the routines
# The routines offered, by the compiled module of the package that holds each.
ROUTINES = {"dijkstra": "_shortest_path", "connected_components": "_traversal",
            "breadth_first_order": "_traversal"}
# The package's modules the routines' modules need, in load order (each after what it imports).
ALONE_ORDER = ("_tools", "_validation", "_traversal", "_shortest_path")
_LOADING = threading.Lock()  # one thread loads them (a batch's threads may ask at once)


def __getattr__(name: str):
    """`from lazyrig.sparse_graph import dijkstra` (and the other ROUTINES): scipy's function."""
    if name in ROUTINES:
        return routine(name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


@functools.cache
def routine(name: str):
    """scipy.sparse.csgraph's `name` (one of ROUTINES): the package's when this process has it
    (or the modules cannot be loaded alone), else from its module loaded by itself."""
    with _LOADING:
        if PACKAGE not in sys.modules and modules_alone():
            return getattr(sys.modules[f"{PACKAGE}.{ROUTINES[name]}"], name)
    return getattr(importlib.import_module(PACKAGE), name)


@functools.cache
def modules_alone() -> bool:
    """Whether ALONE_ORDER's modules are loaded (by now) without the package's __init__; on
    any failure the ones this call registered are removed again (the package import then)."""
    import scipy.sparse  # what the modules import first

    folder = os.path.join(os.path.dirname(scipy.sparse.__file__), "csgraph")
    added = []
    try:
        for name in ALONE_ORDER:
            full = f"{PACKAGE}.{name}"
            if full in sys.modules:
                continue
            spec = importlib.util.spec_from_file_location(full, _module_file(folder, name))
            module = importlib.util.module_from_spec(spec)
            sys.modules[full] = module
            added.append(full)
            spec.loader.exec_module(module)
    except Exception:  # noqa: BLE001  (another scipy layout: the package import, as before)
        for full in added:
            sys.modules.pop(full, None)
        return False
    return True


def _module_file(folder: str, name: str) -> str:
    """The file of the package's module `name` in `folder`: its .py, else its compiled extension."""
    source = os.path.join(folder, f"{name}.py")
    if os.path.isfile(source):
        return source
    suffixes = tuple(importlib.machinery.EXTENSION_SUFFIXES)
    found = [n for n in sorted(os.listdir(folder)) if n.startswith(f"{name}.") and n.endswith(suffixes)]
    if not found:
        raise ImportError(f"{PACKAGE}.{name} not found in {folder}")
    return os.path.join(folder, found[0])
