"""Inputs the bench/fuzz_*.py harnesses found crashing a reader (an exception other than
InputError); each must now be a clean InputError naming the file."""
from __future__ import annotations

import numpy as np
import pytest

from lazyrig.errors import InputError
from lazyrig.formats.fbx_nodes import Node, encode_document, i32, i64, object_name, p_node, prop_vec, string
from lazyrig.formats.motion_io import read_motion
from lazyrig.mesh.io import read_working_mesh


@pytest.mark.parametrize("name, text, needle", [
    ("count_too_big.off", "OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n4 0 1 2\n", "fewer vertex indices"),  # IndexError
    ("negative_count.off", "OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n-1 0 1 2\n", "fewer vertex indices"),  # ValueError
    ("huge.off", "OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 " + "7" * 40 + "\n", "not a list of integers"),
    ("huge_index.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1/ 2 " + "7" * 60 + "0 \xff\n", "too large"),  # OverflowError
])
def test_mesh_checks_fuzz_crashes_are_input_errors(tmp_path, name, text, needle):
    path = tmp_path / name
    path.write_bytes(text.encode("latin-1"))
    with pytest.raises(InputError, match=needle) as info:
        read_working_mesh(path)
    assert info.value.path == str(path)


def test_fbx_curve_node_connection_to_a_missing_object_is_ignored(tmp_path):
    """A layer connected to an id that is no object crashed with KeyError."""
    header = Node(b"FBXHeaderExtension")
    header.add(b"FBXVersion", i32(7400))
    objects, conns = Node(b"Objects"), Node(b"Connections")
    for k, name in enumerate(("Hips", "Spine")):
        model = objects.add(b"Model", i64(20 + k), object_name(name, "Model"), string("LimbNode"))
        prop_vec(p_node(model), "Lcl Translation", "Lcl Translation", (0, 1, 0))
        conns.add(b"C", string("OO"), i64(20 + k), i64(19 + k if k else 0))
    objects.add(b"AnimationStack", i64(40), object_name("Take", "AnimStack"), string(""))
    objects.add(b"AnimationLayer", i64(41), object_name("Base", "AnimLayer"), string(""))
    conns.add(b"C", string("OO"), i64(41), i64(40))
    conns.add(b"C", string("OO"), i64(99), i64(41))  # 99: no such object
    conns.add(b"C", string("OP"), i64(99), i64(21), string("Lcl Rotation"))
    path = tmp_path / "dangling.fbx"
    path.write_bytes(encode_document([header, objects, conns]))
    motion = read_motion(path).motion
    assert motion.skeleton.names == ("Hips", "Spine")
    np.testing.assert_allclose(motion.world_positions()[0], [[0, 1, 0], [0, 2, 0]])


def test_gltf_key_times_spanning_hours_are_refused_not_baked():
    """Irregular keys at 0, 1 s and 3 hours resampled at 30 fps took minutes (a fuzzer timeout)."""
    from test_motion_gltf import chain, quat_y
    from lazyrig.formats.gltf_motion import parse_gltf_motion

    g = chain()
    g.channel(1, "rotation", [0.0, 1.0, 10800.0], [quat_y(0), quat_y(45), quat_y(90)])
    with pytest.raises(InputError, match="spans 324001 frames"):
        parse_gltf_motion(g.glb(), "long.glb")
