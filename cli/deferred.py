"""numpy's optional submodules registered unexecuted (the standard library's LazyLoader) in a
`lazyrig rig` process of its own, so that scipy's import does not execute them for nothing.

Any scipy import (`scipy.sparse`, the k-d tree's compiled module, which imports it) loads
`scipy._lib.array_api_compat.numpy`, which copies every public name of numpy, `dir(numpy)`'s
lazily imported submodules included: numpy then imports f2py (its Fortran reader compiles some
hundred regular expressions), testing (unittest with it), polynomial and ctypeslib, none of which
a rig uses: ~0.05-0.09 s of CPU and ~6 MB of a cold rig (makehuman_base, the 2-core machine).
Registered lazily, each is a module object whose code runs on its first attribute access, so
any later real use gets the real module: only the copy of the name is made early. A rig that
imports no scipy (a cached one, a new motion on a cached mesh) defers nothing (`defer_before`).

The modules of LAZY_AT_IMPORT are made lazy at their own first import (`lazy_when_imported`):
numpy's two docstring modules (the docs of its C functions, as under `python -OO`, which numpy
supports), the platform module numpy's utilities import for `show_runtime`, and the pydoc and
subprocess modules scipy's docstring parser and test runner import: none of them is used by a
rig, whose every output is the same bytes."""
from __future__ import annotations

import importlib.util
import sys

# numpy's submodules that scipy's copy of the numpy namespace imports and a rig never uses
# (`python -X importtime` of a cold rig: f2py ~30-50 ms, testing ~20-45, polynomial ~6, ctypeslib
# ~1). numpy.random stays: scipy imports it for its own use; numpy.ma too: np.unique loads it.
DEFERRED = ("numpy.f2py", "numpy.testing", "numpy.polynomial", "numpy.ctypeslib")
# Modules whose importers only bind them (no attribute used while importing), made lazy when
# first imported (`python -X importtime`, callgrind instructions of `import numpy, scipy.sparse`
# after the DEFERRED ones: 820 -> 737 M; numpy alone 311 -> 258 M, its docstrings' text
# signatures no longer parsed by numpy.ma's `inspect.signature` either). numpy.random, inspect
# and textwrap are used while numpy or scipy import (tried: each ran at once, no gain).
LAZY_AT_IMPORT = ("numpy._core._add_newdocs", "numpy._core._add_newdocs_scalars", "platform", "pydoc", "subprocess")


def defer_modules(names: tuple[str, ...] = DEFERRED) -> tuple[str, ...]:
    """Register each module of `names` not yet imported as a lazy module (its code run on the
    first attribute access), set on its parent package as an import would; the names deferred."""
    deferred = []
    for name in names:
        if name in sys.modules:
            continue
        try:
            spec = importlib.util.find_spec(name)
        except (ImportError, ValueError):
            continue
        if spec is None or not hasattr(spec.loader, "exec_module"):
            continue
        spec.loader = importlib.util.LazyLoader(spec.loader)
        module = importlib.util.module_from_spec(spec)
        sys.modules[name] = module
        spec.loader.exec_module(module)
        parent, _, child = name.rpartition(".")
        setattr(sys.modules[parent], child, module)  # numpy's __getattr__ would import it, as `import a.b` sets it
        deferred.append(name)
    return tuple(deferred)


class _BeforeFirst:
    """A meta path finder that finds nothing: on the first import of `top` it removes itself and
    defers `names` (so a process that never imports `top` pays nothing but this check)."""

    def __init__(self, top: str, names: tuple[str, ...]) -> None:
        self.top, self.names = top, names

    def find_spec(self, name, path=None, target=None):
        """None always (the other finders find `name`); defers the names first when it is `top`."""
        if name == self.top:
            if self in sys.meta_path:
                sys.meta_path.remove(self)
            defer_modules(self.names)
        return None


def defer_before(top: str = "scipy", names: tuple[str, ...] = DEFERRED) -> None:
    """`defer_modules(names)` run when `top` is first imported (now, when it is imported already)."""
    if top in sys.modules:
        defer_modules(names)
    else:
        sys.meta_path.insert(0, _BeforeFirst(top, names))


class _LazyWhenImported:
    """A meta path finder giving each module of `names`, at its first import, the spec the other
    finders give with its loader wrapped in a LazyLoader (the code run on the first attribute
    access, a later `import` statement included); it leaves sys.meta_path once each was asked for."""

    def __init__(self, names: tuple[str, ...]) -> None:
        self.names = set(names)

    def find_spec(self, name, path=None, target=None):
        """`name`'s spec made lazy when it is one of the names (once), else None."""
        if name not in self.names:
            return None
        self.names.discard(name)
        if not self.names and self in sys.meta_path:
            sys.meta_path.remove(self)
        spec = None
        for finder in [f for f in sys.meta_path if f is not self and hasattr(f, "find_spec")]:
            spec = finder.find_spec(name, path, target)
            if spec is not None:
                break
        if spec is not None and spec.loader is not None and hasattr(spec.loader, "exec_module"):
            spec.loader = importlib.util.LazyLoader(spec.loader)
        return spec


def lazy_when_imported(names: tuple[str, ...] = LAZY_AT_IMPORT) -> tuple[str, ...]:
    """Each module of `names` not imported yet made lazy at its first import (`_LazyWhenImported`,
    first on sys.meta_path); the names it will make lazy."""
    left = tuple(n for n in names if n not in sys.modules)
    if left:
        sys.meta_path.insert(0, _LazyWhenImported(left))
    return left
