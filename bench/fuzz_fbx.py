"""Fuzz the FBX motion reader (fbx_read node tree + fbx_motion bake): only InputError may escape.
Seeds: a small binary FBX 7.4 with a three-joint LimbNode chain, pre-rotation, rotation order,
a BindPose and linear/cubic curves, written with the project's FBX record helpers, and its
ASCII spelling.

Run: ``nice -n 15 python bench/fuzz_fbx.py --runs 1000000`` (see bench/fuzzing.py)."""
from __future__ import annotations

import sys

import numpy as np

import fuzzing


def seed_binary() -> bytes:
    """A tiny animated skeleton as binary FBX bytes."""
    from lazyrig.formats.fbx_nodes import (Node, array, encode_document, f64, i32, i64, object_name, p_node, prop,
                                           prop_vec, string)

    header = Node(b"FBXHeaderExtension")
    header.add(b"FBXVersion", i32(7400))
    settings = Node(b"GlobalSettings")
    p70 = p_node(settings)
    prop(p70, "TimeMode", "enum", "", "", i32(11))
    objects, conns = Node(b"Objects"), Node(b"Connections")
    arm = objects.add(b"Model", i64(10), object_name("Armature", "Model"), string("Null"))
    prop_vec(p_node(arm), "Lcl Scaling", "Lcl Scaling", (100, 100, 100))
    conns.add(b"C", string("OO"), i64(10), i64(0))
    for k, (name, t) in enumerate([("Hips", (0, 1, 0)), ("Spine", (0, 0.5, 0)), ("Head", (0, 0.5, 0.1))]):
        m = objects.add(b"Model", i64(20 + k), object_name(name, "Model"), string("LimbNode"))
        p = p_node(m)
        prop_vec(p, "Lcl Translation", "Lcl Translation", t)
        prop(p, "RotationActive", "bool", "", "", i32(1))
        prop(p, "RotationOrder", "enum", "", "", i32(k + 2))
        prop_vec(p, "PreRotation", "Vector3D", (10 * k, 0, 5))
        conns.add(b"C", string("OO"), i64(20 + k), i64(10 if k == 0 else 19 + k))
    pose = objects.add(b"Pose", i64(30), object_name("bind", "Pose"), string("BindPose"))
    node = pose.add(b"PoseNode")
    node.add(b"Node", i64(20))
    node.add(b"Matrix", array(b"d", np.eye(4).ravel()))
    objects.add(b"AnimationStack", i64(40), object_name("Take", "AnimStack"), string(""))
    objects.add(b"AnimationLayer", i64(41), object_name("Base", "AnimLayer"), string(""))
    conns.add(b"C", string("OO"), i64(41), i64(40))
    cn = objects.add(b"AnimationCurveNode", i64(50), object_name("R", "AnimCurveNode"), string(""))
    p_node(cn)
    conns.add(b"C", string("OO"), i64(50), i64(41))
    conns.add(b"C", string("OP"), i64(50), i64(21), string("Lcl Rotation"))
    for axis, flags in enumerate((0x4, 0x8, 0x2)):
        c = objects.add(b"AnimationCurve", i64(60 + axis), object_name("", "AnimCurve"), string(""))
        c.add(b"Default", f64(0))
        c.add(b"KeyTime", array(b"l", [0, 46186158000 // 24, 46186158000 // 8]))
        c.add(b"KeyValueFloat", array(b"f", [0, 30 + axis, -10]))
        c.add(b"KeyAttrFlags", array(b"i", [flags]))
        c.add(b"KeyAttrDataFloat", array(b"f", [1, -1, 0, 0]))
        c.add(b"KeyAttrRefCount", array(b"i", [3]))
        conns.add(b"C", string("OP"), i64(60 + axis), i64(50), string("d|" + "XYZ"[axis]))
    return encode_document([header, settings, objects, conns])


def seed_ascii() -> bytes:
    """The ASCII FBX spelling of a two-joint skeleton with one curve."""
    return b"""; FBX 7.4.0 project file
FBXHeaderExtension:  {
\tFBXVersion: 7400
}
GlobalSettings:  {
\tProperties70:  {
\t\tP: "TimeMode", "enum", "", "",6
\t}
}
Objects:  {
\tModel: 1, "Model::Hips", "LimbNode" {
\t\tProperties70:  {
\t\t\tP: "Lcl Translation", "Lcl Translation", "", "A",0,1,0
\t\t}
\t}
\tModel: 2, "Model::Knee", "LimbNode" {
\t\tProperties70:  {
\t\t\tP: "Lcl Translation", "Lcl Translation", "", "A",0,-1,0
\t\t}
\t}
\tAnimationStack: 3, "AnimStack::Take", "" {
\t}
\tAnimationLayer: 4, "AnimLayer::Base", "" {
\t}
\tAnimationCurveNode: 5, "AnimCurveNode::R", "" {
\t}
\tAnimationCurve: 6, "AnimCurve::", "" {
\t\tKeyTime: *2 {
\t\t\ta: 0,46186158000
\t\t}
\t\tKeyValueFloat: *2 {
\t\t\ta: 0.5,45.25
\t\t}
\t}
}
Connections:  {
\tC: "OO",1,0
\tC: "OO",2,1
\tC: "OO",4,3
\tC: "OO",5,4
\tC: "OP",5,2, "Lcl Rotation"
\tC: "OP",6,5, "d|X"
}
"""


def target(data: bytes) -> None:
    from lazyrig.formats.fbx_motion import parse_fbx_motion

    parse_fbx_motion(data, "fuzz.fbx", [])


if __name__ == "__main__":
    try:
        import atheris

        with atheris.instrument_imports(include=["lazyrig"]):
            import lazyrig.formats.fbx_motion  # noqa: F401
    except ImportError:
        pass
    sys.exit(fuzzing.run("fbx", target, [seed_binary(), seed_ascii()]))
