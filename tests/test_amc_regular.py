"""The AMC reader's bone-at-a-time path (`amc._regular_amc`) gives what the line-by-line reading
gives: the same arrays to the bit, or the same error, or it steps aside."""
from __future__ import annotations

import re

import numpy as np
import pytest
from conftest import shared_path

from lazyrig.errors import InputError
from lazyrig.formats import amc
from lazyrig.formats.asf import parse_asf


def _read(text: str, asf, monkeypatch, regular: bool):
    """parse_amc's frames (or its error message), with or without the bone-at-a-time path."""
    with monkeypatch.context() as m:
        if not regular:
            m.setattr(amc, "_regular_amc", lambda *args: None)
        try:
            return amc.parse_amc(text, asf, "x.amc")
        except InputError as exc:
            return str(exc)


def _variants(text: str) -> dict[str, str]:
    lines = text.splitlines()
    return {
        "as is": text, "crlf": text.replace("\n", "\r\n"), "tabs": text.replace(" ", "\t"), "trailing blank": text + "\n\n",
        "comment": "\n".join(lines[:40] + ["# x"] + lines[40:]), "radians": "\n".join(lines[:40] + [":RADIANS"] + lines[40:]),
        "missing bone": "\n".join(lines[:40] + lines[41:]), "twice": "\n".join(lines[:40] + [lines[39]] + lines[40:]),
        "count": "\n".join(lines[:40] + [lines[40] + " 1.0"] + lines[41:]), "nan": text.replace("rtibia 40.6495", "rtibia nan", 1),
        "unknown": text.replace("rtibia 40.6495", "rtibiax 40.6495", 1), "header only": "\n".join(lines[:3]), "empty": "",
        "bone first": "\n".join(lines[:3] + [lines[4]] + lines[3:]), "indent": text.replace("\nrtibia", "\n rtibia", 1),
        "plain": re.sub(r"[-+]?\d\.\d+e[-+]\d+", "0.5", text), "one frame": "\n".join(lines[:33]),
    }


@pytest.mark.shared
def test_regular_amc_same_as_line_by_line(monkeypatch):
    asf_path, amc_path = shared_path("motions", "cmu_pirouette.asf"), shared_path("motions", "cmu_pirouette.amc")
    asf = parse_asf(asf_path.read_text(), str(asf_path))
    taken = 0
    for name, text in _variants(amc_path.read_text()).items():
        got, want = _read(text, asf, monkeypatch, True), _read(text, asf, monkeypatch, False)
        if isinstance(want, str):
            assert got == want, name
            continue
        assert (got.n_frames, got.in_degrees, list(got.values)) == (want.n_frames, want.in_degrees, list(want.values)), name
        for bone, values in want.values.items():
            assert got.values[bone].shape == values.shape and got.values[bone].tobytes() == values.tobytes(), (name, bone)
        expected = {n: len(b.dof) for n, b in asf.bones.items()} | {"root": len(asf.root_order)}
        taken += amc._regular_amc(text.splitlines(), expected, asf.angle_in_degrees, "x.amc") is not None
    assert taken >= 5  # the fast path is taken on the regular variants, not only refused


@pytest.mark.parametrize("axes", [["X"], ["Z", "X"], ["Y", "Z"], ["X", "Y", "Z"], ["Z", "Y", "X"], ["X", "X"]])
def test_dof_matrix_is_the_turns_applied_in_order(axes):
    """Entry by entry (the missing axes at angle 0) within rounding of one product per turn."""
    from lazyrig.formats.amc import _dof_matrix
    from lazyrig.rotations import elementary_matrix

    values = np.random.default_rng(3).uniform(-200, 200, size=(40, len(axes)))
    want = np.broadcast_to(np.eye(3), (40, 3, 3)).copy()
    for k, axis in enumerate(axes):
        want = elementary_matrix(axis, values[:, k]) @ want
    np.testing.assert_allclose(_dof_matrix(values, axes), want, rtol=0, atol=1e-15)


def test_bone_rotations_are_each_bones_conjugation():
    """asf_motion's bones of one dof order taken together give, bone by bone, the bits of
    conjugated(C_b, M_b) made one bone at a time (varied dof sets, axis orders and angles)."""
    from lazyrig.formats.asf import fixed_axes_matrix
    from lazyrig.rotations import conjugated

    rng = np.random.default_rng(3)
    dofs = ["rx ry rz", "rz rx", "rx", "ry rz", "rx ry rz", "rz ry rx", "rx", "ry", "rz rx"]
    orders = ["XYZ", "ZYX", "XYZ", "YZX", "XZY", "XYZ", "ZXY", "XYZ", "YXZ"]
    names = [f"b{k}" for k in range(len(dofs))]
    blocks = "".join(f"begin\nname {n}\ndirection 0 1 0\nlength 1\naxis {rng.uniform(-90, 90):.3f} {rng.uniform(-90, 90):.3f} "
                     f"{rng.uniform(-90, 90):.3f} {o}\ndof {d}\nend\n" for n, d, o in zip(names, dofs, orders))
    chain = "\n".join(f"{a} {b}" for a, b in zip(["root"] + names[:-1], names))
    asf = parse_asf(f":version 1.10\n:units\nangle deg\n:root\norder TX TY TZ RX RY RZ\naxis XYZ\nposition 0 0 0\n"
                    f"orientation 0 0 0\n:bonedata\n{blocks}:hierarchy\nbegin\n{chain}\nend\n", "x.asf")
    frames = 37
    text = "\n".join(f"{f + 1}\nroot 0 0 0 {rng.uniform(-180, 180):.4f} 1.5 -2\n" +
                     "\n".join(f"{n} " + " ".join(f"{rng.uniform(-180, 180):.5f}" for _ in d.split()) for n, d in zip(names, dofs))
                     for f in range(frames))
    frames_read = amc.parse_amc(text, asf, "x.amc")
    motion = amc.asf_motion(asf, frames_read)
    for j, name in enumerate(asf.joint_bone):
        if name is None or not asf.bones[name].dof:
            continue
        bone = asf.bones[name]
        want = conjugated(fixed_axes_matrix(bone.axis_deg, bone.axis_order),
                          amc._dof_matrix(frames_read.values[name], [d[1].upper() for d in bone.dof]))
        assert motion.rotations[:, j].tobytes() == np.ascontiguousarray(want).tobytes(), name
