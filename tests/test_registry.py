"""The format registry: every extension a kind lists has its reader or writer, every
"module:function" it names imports, and the registry itself loads no reader."""
from __future__ import annotations

import subprocess
import sys

import pytest

from lazyrig.formats import registry


@pytest.mark.parametrize("kind, table", [("mesh", registry.READERS), ("motion", registry.READERS),
                                         ("rig", registry.WRITERS)])
def test_every_extension_of_a_kind_has_its_function(kind, table):
    assert tuple(table[kind]) == registry.EXTENSIONS[kind]
    for ext, spec in table[kind].items():
        assert callable(registry.load(spec)), (ext, spec)


def test_lookup_by_extension_is_case_insensitive():
    from lazyrig.formats.bvh import parse_bvh_data
    from lazyrig.formats.fbx_write import save_fbx

    assert registry.reader("motion", "walk.BVH") is parse_bvh_data
    assert registry.writer("rig", "out.Fbx") is save_fbx
    assert set(registry.MOTION_FORMATS) == set(registry.EXTENSIONS["motion"])
    with pytest.raises(KeyError):
        registry.reader("motion", "walk.amc")


def test_registry_is_a_leaf():
    code = ("import sys; import lazyrig.formats.registry as r; r.listing('mesh'); "
            "print(sorted(m for m in sys.modules if m.startswith('lazyrig') or m == 'numpy'))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "['lazyrig', 'lazyrig.formats', 'lazyrig.formats.registry']"
