"""The .mlx runner: MeshLab's XML, stock chunks through pymeshlab, LMSA filters by display
name, validation of the whole script before anything runs, shipped scripts."""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pymeshlab
import pytest

from lazyrig.cli.main import main
from lazyrig.errors import InputError
from lazyrig.meshlab.layers_ply import read_ply_header
from lazyrig.meshlab.mlx import check_mlx, parse_mlx, run_mlx
from lazyrig.meshlab.mlx_stock import quiet_stdout, stock_filter_name

REPO = Path(__file__).resolve().parents[1]
SCRIPTS = REPO / "mlx_scripts"
RECORDED_CALLS = (
    "meshing_remove_duplicate_vertices", "meshing_remove_null_faces", "meshing_invert_face_orientation",
    "apply_coord_laplacian_smoothing", "meshing_isotropic_explicit_remeshing", "compute_color_by_function_per_vertex",
    "meshing_merge_close_vertices", "compute_normal_per_vertex", "compute_scalar_by_function_per_vertex",
    "compute_matrix_from_translation_rotation_scale", "compute_selection_by_condition_per_vertex",
    "meshing_decimation_quadric_edge_collapse",
)


def torus(ms=None, fine=False):
    ms = ms or pymeshlab.MeshSet()
    ms.create_torus(hsubdiv=120, vsubdiv=60) if fine else ms.create_torus()
    return ms


def script(tmp_path, body: str, name="s.mlx") -> Path:
    path = tmp_path / name
    path.write_text(f"<!DOCTYPE FilterScript>\n<FilterScript>\n{body}\n</FilterScript>\n")
    return path


def test_display_names_map_to_pymeshlab_filters_as_recorded_by_pymeshlab(tmp_path):
    """Record a script with pymeshlab itself; every display name must map back to the filter
    that was called, every parameter must validate, and replaying gives pymeshlab's result."""
    ms = torus()
    for call in RECORDED_CALLS:
        getattr(ms, call)()
    recorded = tmp_path / "recorded.mlx"
    ms.save_filter_script(str(recorded))
    filters = parse_mlx(recorded)
    assert filters[0].name == "Torus"
    assert [stock_filter_name(f.name) for f in filters[1:]] == list(RECORDED_CALLS)
    plan = check_mlx(recorded)
    assert [kind for kind, _ in plan] == ["stock"]  # one chunk: all stock
    mine = pymeshlab.MeshSet()
    run_mlx(recorded, mine)
    np.testing.assert_allclose(mine.current_mesh().vertex_matrix(), ms.current_mesh().vertex_matrix())


def test_shipped_stock_script_loads_in_pymeshlab_unmodified_and_matches(tmp_path):
    path = SCRIPTS / "clean_and_decimate.mlx"
    text = path.read_text().replace('value="50000" name="TargetFaceNum"', 'value="3000" name="TargetFaceNum"')
    small = tmp_path / "clean_small.mlx"
    small.write_text(text)
    for p in (path, small):
        plain = torus(fine=True)
        with quiet_stdout():
            plain.load_filter_script(str(p))  # pymeshlab itself, unmodified file
            plain.apply_filter_script()
        mine = torus(fine=True)
        run = run_mlx(p, mine)
        assert run.steps[0]["kind"] == "stock" and len(run.steps) == 1
        assert mine.current_mesh().face_number() == plain.current_mesh().face_number()
        np.testing.assert_allclose(mine.current_mesh().vertex_matrix(), plain.current_mesh().vertex_matrix())
    assert plain.current_mesh().face_number() <= 3000


@pytest.mark.parametrize("body, message", [
    ('<filter name="Bogus Cleaning Filter"/>', "unknown filter 'Bogus Cleaning Filter'"),
    ('<filter name="LMSA: Generate Candidate Jionts"/>', "unknown LMSA filter 'LMSA: Generate Candidate Jionts'"),
    ('<filter name="Remove Duplicate Faces"><Param name="Threshold" type="RichFloat" value="1"/></filter>',
     "unknown parameter 'Threshold'"),
    ('<filter name="Simplification: Quadric Edge Collapse Decimation"><Param name="TargetFaceNum" type="RichInt" value="lots"/></filter>',
     "'TargetFaceNum' of type RichInt"),
    ('<filter name="LMSA: Compute Candidate Skeleton"><Param name="add_kline" type="RichBool" value="true"/></filter>',
     "unknown parameter 'add_kline'"),
    ('<filter name="LMSA: Compute Candidate Skeleton"><Param name="add_klines" type="RichBool" value="maybe"/></filter>',
     "'add_klines': expected a boolean"),
    ('<filter name="LMSA: Save Rigged Mesh"><Param name="motion_path" type="RichOpenFile" value="${MOTON}"/></filter>',
     "unknown variable ${MOTON}"),
    ('<filter name="LMSA: Save Rigged Mesh"><Param name="motion_path" type="RichOpenFile" value="${MOTION}"/></filter>',
     "${MOTION} is not set"),
])
def test_bad_scripts_fail_before_anything_runs(tmp_path, body, message):
    path = script(tmp_path, ' <filter name="Remove Duplicate Vertices"/>\n'
                            ' <filter name="Simplification: Quadric Edge Collapse Decimation"><Param name="TargetFaceNum" type="RichInt" value="100"/></filter>\n'
                            f" {body}")
    ms = torus()
    before = ms.current_mesh().face_number()
    with pytest.raises(InputError) as err:
        run_mlx(path, ms)
    assert message in str(err.value)
    assert f"{path}:5:" in str(err.value)  # file and line of the offending filter
    assert ms.current_mesh().face_number() == before  # the valid decimation before it never ran


def test_malformed_and_empty_scripts(tmp_path):
    bad = tmp_path / "bad.mlx"
    bad.write_text("<FilterScript><filter name='x'>")
    with pytest.raises(InputError, match="not a valid .mlx"):
        check_mlx(bad)
    empty = tmp_path / "empty.mlx"
    empty.write_text("")
    with pytest.raises(InputError, match="empty"):
        check_mlx(empty)
    wrong = tmp_path / "wrong.mlx"
    wrong.write_text("<Other/>")
    with pytest.raises(InputError, match="expected <FilterScript>"):
        check_mlx(wrong)


def test_mixed_script_is_chunked_in_runs(tmp_path):
    path = script(tmp_path, ' <filter name="Remove Duplicate Vertices"/>\n <filter name="Remove Unreferenced Vertices"/>\n'
                            ' <filter name="LMSA: Compute Joint Semantics"/>\n <filter name="Remove Duplicate Faces"/>')
    plan = check_mlx(path)
    assert [(k, len(items)) for k, items in plan] == [("stock", 2), ("lmsa", 1), ("stock", 1)]


def test_shipped_scripts_validate(tmp_path):
    for name in ("clean_and_decimate.mlx", "inspect_candidates.mlx", "rig.mlx"):
        check_mlx(SCRIPTS / name, {"MOTION": "walk.bvh", "OUT_DIR": str(tmp_path), "MESH_STEM": "body"})
    assert main(["run-mlx", "--check", str(SCRIPTS / "rig.mlx"), "body.obj"]) == 2  # needs --motion


def test_run_mlx_command_on_a_torus(tmp_path, capsys):
    ms = torus(fine=True)
    mesh = tmp_path / "torus.ply"
    ms.save_current_mesh(str(mesh))
    assert main(["run-mlx", str(SCRIPTS / "clean_and_decimate.mlx"), str(mesh), "-o", str(tmp_path / "out")]) == 0
    out = capsys.readouterr().out
    assert "[stock] Remove Duplicate Vertices" in out
    assert (tmp_path / "out" / "00_torus.ply").is_file()


pytestmark = pytest.mark.usefixtures("private_cache")  # preparations go to a test-private cache


def test_shipped_rig_pipeline_gives_the_rig_commands_report(tmp_path, capsys):
    """rig.mlx (stock cleaning + LMSA filters + save) == `lazyrig rig` with the same parameters."""
    from meshlab_sample import sample_files

    s = sample_files()
    out = tmp_path / "out"
    out.mkdir()
    glb, report = out / "mannequin.glb", out / "report.json"
    assert main(["rig", str(s["mesh"]), str(s["motion"]), "-o", str(glb), "--report", str(report)]) == 0
    by_command = json.loads(report.read_text())
    glb_command = glb.read_bytes()
    report.unlink()
    glb.unlink()
    assert main(["run-mlx", str(SCRIPTS / "rig.mlx"), str(s["mesh"]), "--motion", str(s["motion"]), "-o", str(out)]) == 0
    log = capsys.readouterr().out
    assert "[lmsa] LMSA: Save Rigged Mesh" in log
    by_script = json.loads(report.read_text())
    by_command.pop("timings_s")
    by_script.pop("timings_s")
    assert by_script == by_command
    assert glb.read_bytes() == glb_command  # the very same GLB
    header = read_ply_header(out / "02_mannequin.ply")  # the skinned body layer, as MeshLab opens it
    assert "lmsa_w_hips" in header["vertex_properties"]
    assert main(["report", "diff", str(out / "report.json"), str(out / "report.json")]) == 0


def test_inspect_candidates_script_writes_openable_layers(tmp_path, capsys):
    from meshlab_sample import sample_files

    s = sample_files()
    out = tmp_path / "inspect"
    assert main(["run-mlx", str(SCRIPTS / "inspect_candidates.mlx"), str(s["mesh"]), "-o", str(out)]) == 0
    names = sorted(p.name for p in out.glob("*.ply"))
    assert names == ["00_mannequin.ply", "01_lmsa_candidates.ply", "02_lmsa_klines.ply", "03_lmsa_candidate_skeleton.ply"]
    cand = read_ply_header(out / "01_lmsa_candidates.ply")
    skel = read_ply_header(out / "03_lmsa_candidate_skeleton.ply")
    assert cand["elements"]["vertex"] == skel["elements"]["vertex"] == skel["elements"]["edge"] + 1
    for h in (cand, skel):
        assert {"lmsa_orientation", "lmsa_degree", "lmsa_distance", "lmsa_magic_number", "lmsa_chain_role"} <= set(h["vertex_properties"])
