"""Write lazyrig/records_shapes.py: the __init__ templates of every dataclass shape in the package
(lazyrig.records.dataclass compiles any other shape when its class is made).

usage: python bench/records_shapes.py   (after adding or changing a dataclass's fields)
"""
from __future__ import annotations

import dataclasses
import importlib
import pkgutil
import sys
from pathlib import Path

import lazyrig
from lazyrig import records


def package_shapes() -> set:
    """The __init__ shapes of every dataclass the package's modules define (each module imported)
    that lazyrig.records.dataclass made."""
    shapes = set()
    for module in pkgutil.walk_packages(lazyrig.__path__, "lazyrig."):
        for value in vars(importlib.import_module(module.name)).values():
            if isinstance(value, type) and value.__module__ == module.name and dataclasses.is_dataclass(value) \
                    and getattr(value.__init__, "__code__", None) is not None \
                    and value.__init__.__code__.co_filename == "<dataclass>":
                shapes.add(records.shape_of(value))
    return shapes


def main() -> int:
    path = Path(records.__file__).with_name("records_shapes.py")
    shapes = package_shapes()
    path.write_text(records.shapes_module(shapes))
    print(f"{path}: {len(shapes)} shapes")
    return 0


if __name__ == "__main__":
    sys.exit(main())
