"""The export reuses the working read's arrays of a plain OBJ only where re-reading the file
(formats.obj_read) gives those same arrays: same file, same stamp, nothing cleaned away, nothing
the export keeps besides (texture coordinates, normals, materials)."""
from __future__ import annotations

from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

import lazyrig.mesh.file_stamp as file_stamp
from lazyrig.formats.mesh_read import read_source_mesh, transfer_map
from lazyrig.mesh.io import read_as_exported, read_working_mesh
from lazyrig.pipeline.assemble import source_again, source_transfer

from conftest import shared_path

SQUARE = "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv 0 0 1\n"
FACES = "f 1 2 3\nf 1 3 4\nf 1 2 5\nf 2 3 5\n"


@pytest.fixture
def trusted(monkeypatch):
    """Every stamp trusted (a file written by the test is younger than RACY_NS)."""
    monkeypatch.setattr(file_stamp, "RACY_NS", -(10 ** 12))


def prepared_of(path) -> SimpleNamespace:
    """What source_again reads of a prepared mesh: its path and input arrays."""
    mesh = read_working_mesh(path)
    return SimpleNamespace(source_path=str(path), input_vertices=mesh.vertices, input_faces=mesh.faces)


def assert_same_source(a, b) -> None:
    """Two SourceMesh with the same arrays (dtype included) and attributes."""
    for name in ("vertices", "faces", "normals", "uvs", "colors", "face_materials"):
        x, y = getattr(a, name), getattr(b, name)
        assert (x is None) == (y is None), name
        if x is not None:
            assert x.dtype == y.dtype and np.array_equal(x, y), name
    assert [repr(m) for m in a.materials] == [repr(m) for m in b.materials]


def write(tmp_path, text: str):
    path = tmp_path / "body.obj"
    path.write_text(text)
    return path


def test_plain_obj_reused_as_its_reread(tmp_path, trusted):
    path = write(tmp_path, SQUARE + FACES)
    prepared = prepared_of(path)
    assert read_as_exported(path, prepared.input_vertices, prepared.input_faces)
    source = source_again(prepared)
    assert source.vertices is prepared.input_vertices and source.faces is prepared.input_faces
    assert_same_source(source, read_source_mesh(str(path)))
    moved, expected = source_transfer(source, prepared), transfer_map(source.vertices, prepared.input_vertices)
    assert moved.nearest.dtype == expected.nearest.dtype and np.array_equal(moved.nearest, expected.nearest)
    assert moved.distance.dtype == expected.distance.dtype and np.array_equal(moved.distance, expected.distance)


@pytest.mark.parametrize("text, why", [
    (SQUARE + "vt 0 0\n" + FACES, "texture coordinates"),
    (SQUARE + "vn 0 0 1\n" + FACES, "normals"),
    (SQUARE + "usemtl skin\n" + FACES, "a material"),
    (SQUARE + "v 1 1 0\n" + FACES + "f 1 6 4\n", "a duplicate vertex merged"),
    (SQUARE + "v 5 5 5\n" + FACES, "an unreferenced vertex dropped"),
    (SQUARE + FACES + "f 1 2 2\nf 1 4 3\n", "a repeated-index face skipped, a duplicate face"),
    (SQUARE + "v 2 0 0\n" + FACES + "f 1 2 6\n", "a null face dropped"),
    (SQUARE + FACES.replace("f 2 3 5", "f 2 3 5 4"), "a polygon (pymeshlab reads it)"),
])
def test_what_the_export_reads_otherwise_is_read_again(tmp_path, trusted, text, why):
    path = write(tmp_path, text)
    prepared = prepared_of(path)
    assert not read_as_exported(path, prepared.input_vertices, prepared.input_faces), why
    source = source_again(prepared)
    assert source.vertices is not prepared.input_vertices
    assert_same_source(source, read_source_mesh(str(path)))


def test_a_file_changed_since_is_read_again(tmp_path, trusted):
    path = write(tmp_path, SQUARE + FACES)
    prepared = prepared_of(path)
    path.write_text(SQUARE.replace("v 0 0 1", "v 0 0 2") + FACES)
    assert not read_as_exported(path, prepared.input_vertices, prepared.input_faces)
    source = source_again(prepared)
    assert source.vertices[4, 2] == 2.0


def test_only_the_very_arrays_read_are_reused(tmp_path, trusted):
    path = write(tmp_path, SQUARE + FACES)
    prepared = prepared_of(path)
    assert not read_as_exported(path, prepared.input_vertices.copy(), prepared.input_faces)
    assert not read_as_exported(tmp_path / "other.obj", prepared.input_vertices, prepared.input_faces)
    again = prepared_of(path)  # a second read of the same file: its own arrays count, not the first's
    assert read_as_exported(path, again.input_vertices, again.input_faces)


def test_a_racily_new_file_is_read_again(tmp_path):
    path = write(tmp_path, SQUARE + FACES)  # written now: within RACY_NS of the read
    prepared = prepared_of(path)
    assert not read_as_exported(path, prepared.input_vertices, prepared.input_faces)


def test_a_shared_body_rigs_the_same_with_and_without_the_reuse(tmp_path, monkeypatch):
    """The whole rig's outputs are the same bytes whether the export re-reads the OBJ or reuses
    the working read's arrays (makehuman_base: a plain OBJ cleaning leaves as it is)."""
    import lazyrig.pipeline.assemble as assemble
    from lazyrig.memo import forget
    from lazyrig.pipeline.rig import rig_mesh

    mesh = shared_path("meshes", "makehuman_base", "mesh.obj")
    motion = shared_path("motions", "cmu_cgspeed_01_01.bvh")
    outputs = {}
    for reuse in (True, False):
        if not reuse:
            monkeypatch.setattr(assemble, "read_as_exported", lambda *a: False)
        forget()
        out = tmp_path / f"reuse_{reuse}"
        out.mkdir()
        run = rig_mesh(str(mesh), str(motion), outputs=[str(out / "r.glb"), str(out / "r.fbx")], use_cache=False)
        assert (run.rigged.vertices is run.prepared.input_vertices) == reuse
        assert run.rigged.metadata["export_mesh"]["mesh"] == "source"
        outputs[reuse] = [(out / n).read_bytes() for n in ("r.glb", "r.fbx")]
        reports = run.report
        reports.pop("timings_s")
        reports["outputs"] = sorted(Path(p).name for p in reports["outputs"])
        outputs[reuse].append(reports)
    assert outputs[True] == outputs[False]
