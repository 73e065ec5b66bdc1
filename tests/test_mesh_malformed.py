"""Malformed meshes that crash or hang pymeshlab are caught before it sees them (exit 2)."""
import struct
import subprocess
import sys

import pytest

from lazyrig.errors import InputError
from lazyrig.mesh.io import read_working_mesh

TRIANGLE_OBJ = "v 0 0 0\nv 1 0 0\nv 0 1 0\n"


def write(tmp_path, name, data):
    path = tmp_path / name
    path.write_bytes(data if isinstance(data, bytes) else data.encode())
    return path


@pytest.mark.parametrize(
    "name, data, message, line",
    [
        ("past_end.obj", TRIANGLE_OBJ + "f 1 2 3\nf 1 2 9\n", "vertex 9", 5),
        ("zero.obj", TRIANGLE_OBJ + "f 0 1 2\n", "vertex 0", 4),
        ("slashes.obj", TRIANGLE_OBJ + "vt 0 0\nf 1/1 2/1 3/1\nf 1/1 2/1 4/1\n", "vertex 4", 6),
        ("negative.obj", TRIANGLE_OBJ + "f -1 -2 -4\n", "vertex -4", 4),
        ("bad.off", "OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 7\n", "outside 0..2", None),
        ("short.off", "OFF\n3 2 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n", "truncated", None),
    ],
)
def test_bad_indices_are_input_errors(tmp_path, name, data, message, line):
    path = write(tmp_path, name, data)
    with pytest.raises(InputError) as err:
        read_working_mesh(path)
    assert message in str(err.value) and name in str(err.value)
    assert err.value.line == line


def test_binary_stl_with_a_lying_count(tmp_path):
    path = write(tmp_path, "lying.stl", b"\0" * 80 + struct.pack("<I", 10**8) + b"\0" * 100)
    with pytest.raises(InputError, match="100000000 triangles"):
        read_working_mesh(path)


def test_valid_negative_and_slashed_indices_still_load(tmp_path):
    path = write(tmp_path, "fine.obj", TRIANGLE_OBJ + "vt 0 0\nf -3/1 -2/1 -1/1\n")
    mesh = read_working_mesh(path)
    assert mesh.faces.shape == (1, 3)


def test_cli_exit_code_2_without_traceback(tmp_path):
    path = write(tmp_path, "past_end.obj", TRIANGLE_OBJ + "f 1 2 3\nf 1 2 9\n")
    proc = subprocess.run(
        [sys.executable, "-m", "lazyrig.cli", "inspect-mesh", str(path), "--json"],
        capture_output=True, text=True, timeout=120,
    )
    assert proc.returncode == 2
    assert "Traceback" not in proc.stderr and "past_end.obj:5" in proc.stderr
