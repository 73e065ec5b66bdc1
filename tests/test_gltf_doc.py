"""lazyrig.formats.gltf_doc writes the JSON pygltflib 1.16 writes: every object kind's fields in
pygltflib's order with its defaults, emptied as its delete_empty_keys does, and a whole GLB the
same bytes as pygltflib's save_to_bytes of the same document."""
from __future__ import annotations

import json

import pygltflib
import pytest

from lazyrig.formats import gltf_doc as gd
from lazyrig.formats.gltf_write import build_gltf, gltf_bytes
from lazyrig.pipeline.rig import rig_mesh
from lazyrig.sample import write_sample


@pytest.mark.parametrize("kind", sorted(gd.FIELDS))
def test_every_kind_has_pygltflibs_fields_and_defaults(kind):
    ours = gd.obj(kind)
    theirs = getattr(pygltflib, kind)()
    assert list(ours) == list(theirs.__dataclass_fields__)
    plain = {name: value for name in ours if not type(value := getattr(theirs, name)).__module__.startswith("pygltflib")}
    assert {name: ours[name] for name in plain} == plain  # (an object there, e.g. GLTF2.asset: always given here)


def test_defaults_are_fresh_and_unknown_fields_are_refused():
    a, b = gd.obj("Skin"), gd.obj("Skin")
    a["joints"].append(1)
    a["extras"]["x"] = 1
    assert b["joints"] == [] and b["extras"] == {}
    m = gd.obj("Material")
    m["emissiveFactor"][0] = 1.0
    assert gd.obj("Material")["emissiveFactor"] == [0.0, 0.0, 0.0]
    with pytest.raises(TypeError, match=r"Node has no field \['colour', 'size'\]"):
        gd.obj("Node", name="n", size=1, colour=2)


def test_delete_empty_keys_is_pygltflibs():
    doc = {"a": 0, "b": 0.0, "c": None, "d": [], "e": "", "f": False, "g": {"h": None, "i": [{"j": []}, 3]},
           "extensions": {"k": {}}, "l": (), "m": "x", "n": [{"o": {}}], "p": True}
    assert gd.delete_empty_keys(json.loads(json.dumps(doc))) == pygltflib.delete_empty_keys(json.loads(json.dumps(doc)))


def test_a_glb_is_the_bytes_pygltflib_writes(tmp_path):
    paths = write_sample(tmp_path / "s", pose="A")
    rigged = rig_mesh(str(paths["mesh"]), str(paths["motion"]), cache_dir=str(tmp_path / "cache")).rigged
    assert gltf_bytes(rigged, binary=True) == b"".join(build_gltf(rigged).save_to_bytes())
