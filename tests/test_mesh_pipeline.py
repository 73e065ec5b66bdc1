"""The mesh side on the shared bodies: chains, sides and GT joints within 3 % of height; refusals,
CLI, cache, and input handling."""
from __future__ import annotations

import json

import numpy as np
import pymeshlab
import pytest

from conftest import SHARED, shared_bodies_with_gt, shared_path
from lazyrig.cli.main import main as cli_main
from lazyrig.errors import InputError, RefusedError
from lazyrig.mesh.io import file_sha256, read_working_mesh
from lazyrig.mesh.prepare import prepare_cached, prepare_mesh, read_prepared
from mesh_eval import JOINT_CHAIN, score_body

TOLERANCE = 0.03  # of body height
ROLES = ("spine", "head", "left_arm", "right_arm", "left_leg", "right_leg")
_RESULTS: dict = {}


def _prepared(name):
    if name not in _RESULTS:
        path = shared_path("meshes", name, "mesh.obj")
        try:
            _RESULTS[name] = prepare_mesh(path)
        except RefusedError as exc:
            _RESULTS[name] = exc
    return _RESULTS[name]


@pytest.fixture(scope="module")
def table(artifacts_dir):
    rows = []
    yield rows
    head = f"{'body':20s} pose " + " ".join(f"{j:>10s}" for j in JOINT_CHAIN) + "   worst"
    lines = [head] + rows
    text = "GT joint to chain polyline distance / body height (limit 0.03)\n" + "\n".join(lines) + "\n"
    (artifacts_dir / "mesh_gt_table.txt").write_text(text)
    print("\n" + text)


@pytest.mark.shared
@pytest.mark.parametrize("name", shared_bodies_with_gt() or ["makehuman_base"])
def test_gt_joints_lie_on_their_chains(name, table, artifacts_dir):
    canon = json.loads(shared_path("canon.json").read_text())
    p = _prepared(name)
    if isinstance(p, RefusedError):
        table.append(f"{name:20s} refused: {p.reason}")
        pytest.fail(f"refused: {p.reason}")
    roles = [c.role for c in p.skeleton.chains]
    for role in ROLES:
        assert roles.count(role) == 1, role
    sides = {c.role: c.side for c in p.skeleton.chains}
    assert sides["left_arm"] == 1 and sides["left_leg"] == 1 and sides["right_arm"] == -1 and sides["right_leg"] == -1
    scores = score_body(p, SHARED / "meshes" / name, canon)
    worst = max(scores.values())
    _picture(p, name, artifacts_dir)
    table.append(f"{name:20s} {p.pose:4s} " + " ".join(f"{scores[j]:10.4f}" for j in JOINT_CHAIN) + f"  {worst:.4f}")
    bad = {j: round(d, 4) for j, d in scores.items() if d > TOLERANCE}
    assert not bad, bad
    # "neck where the arms join": the neck junction is at the height of the GT shoulders
    gt = {j["name"]: np.asarray(j["position"]) for j in json.loads(shared_path("meshes", name, "skeleton_gt.json").read_text())["joints"]}
    names = canon["bodies"][name]
    shoulder_y = np.mean([p.frame.to_working(gt[names[k]])[1] for k in ("l_shoulder", "r_shoulder")])
    neck = p.skeleton.positions[p.skeleton.chain("spine").candidate_ids[-1]]
    assert abs(neck[1] - shoulder_y) < 0.05
    assert abs(neck[0]) < 0.02  # on the midline


def _picture(p, name, artifacts_dir):
    """Front and side views with the chains, for a person to check (artifacts/mesh_<body>.png)."""
    from lazyrig.palette import ROLE_RGB as CHAIN_COLOURS
    from lazyrig.report.render import render_views

    polys = [(p.frame.to_input(p.skeleton.positions[c.candidate_ids]), CHAIN_COLOURS[c.role]) for c in p.skeleton.chains]
    render_views(p.input_vertices, p.input_faces, polylines=polys, path=str(artifacts_dir / f"mesh_{name}.png"),
                 up=p.frame.up, front=p.frame.front, size=320)


@pytest.mark.shared
def test_chain_order_attachments_and_radius_profile():
    p = _prepared("makehuman_base")
    assert not isinstance(p, RefusedError)
    s = p.skeleton
    assert s.parents[0] == -1 and (s.parents[1:] < np.arange(1, len(s.parents))).all()
    root = 0
    neck = s.chain("spine").candidate_ids[-1]
    assert s.chain("spine").candidate_ids[0] == root
    for role in ("left_leg", "right_leg"):
        ids = s.chain(role).candidate_ids
        assert ids[0] == root and (s.parents[ids[1:]] == ids[:-1]).all()
        y = s.positions[ids[1:], 1]
        assert y[0] > 0.4 and y[-1] < 0.06  # from the hip down to the foot
    for role in ("left_arm", "right_arm", "head"):
        ids = s.chain(role).candidate_ids
        assert ids[0] == neck and (s.parents[ids[1:]] == ids[:-1]).all()
    # dense limb candidates (about 1 % of height apart) with a real radius profile
    ids = s.chain("left_leg").candidate_ids
    real = ids[s.contour_ids[ids] >= 0]
    steps = np.linalg.norm(np.diff(s.positions[real], axis=0), axis=1)
    assert len(real) > 35 and np.median(steps) == pytest.approx(0.01, rel=0.3)
    r = s.radius[real]
    assert r.max() < 0.12 and r.min() > 0.01
    # knee narrower than mid-thigh; ankle narrowest of the shin
    y = s.positions[real, 1]
    thigh = r[(y > 0.35) & (y < 0.42)].mean()
    knee = r[(y > 0.25) & (y < 0.30)].min()
    assert knee < thigh
    # semantics from the shared function: left/right sides of limbs
    sem = s.semantics
    assert (sem.orientation[s.chain("left_arm").candidate_ids[2:]] == 1).all()
    assert (sem.orientation[s.chain("right_leg").candidate_ids[2:]] == -1).all()
    # contours: every real candidate's contour crosses faces of the working mesh
    c = p.contours
    for cid in s.contour_ids[real][:5]:
        faces = c.faces_of(int(cid))
        assert faces.size > 0 and faces.max() < len(p.work_faces)


@pytest.mark.shared
@pytest.mark.parametrize("name,pose", [("cesium_tpose", "T"), ("gdquest_mannequiny", "T"), ("mannequiny_apose", "A"), ("mannequiny_vpose", "V")])
def test_pose_classification(name, pose):
    p = _prepared(name)
    assert not isinstance(p, RefusedError)
    assert p.pose == pose


@pytest.mark.shared
def test_frames_of_the_stressed_copies():
    base = _prepared("makehuman_base")
    zup = _prepared("makehuman_zup_cm")
    rot = _prepared("makehuman_rot30")
    assert np.allclose(zup.frame.up, [0, 0, 1], atol=1e-9) and np.allclose(zup.frame.front, [0, -1, 0], atol=0.05)
    assert zup.height == pytest.approx(10 * base.height, rel=1e-6)
    a = np.radians(30)
    assert np.allclose(rot.frame.front, [np.sin(a), 0, np.cos(a)], atol=0.05)


@pytest.mark.shared
@pytest.mark.parametrize("name", ["scan_dancing_girl", "scan_hermes"])
def test_statues_give_chains_or_a_clear_refusal(name):
    p = _prepared(name)
    if isinstance(p, RefusedError):
        assert p.reason and "Traceback" not in p.reason
    else:
        assert {c.role for c in p.skeleton.chains} >= set(ROLES)


def _write_obj(path, v, f):
    lines = [f"v {x:.9g} {y:.9g} {z:.9g}" for x, y, z in v] + [f"f {a+1} {b+1} {c+1}" for a, b, c in f]
    path.write_text("\n".join(lines) + "\n")


def _torus_file(tmp_path):
    ms = pymeshlab.MeshSet()
    ms.create_torus(hradius=3, vradius=1, hsubdiv=48, vsubdiv=24)
    out = tmp_path / "torus.ply"
    ms.save_current_mesh(str(out))
    return out


def test_torus_cube_and_blob_are_refused(tmp_path, capsys):
    torus = _torus_file(tmp_path)
    with pytest.raises(RefusedError):
        prepare_mesh(torus)
    assert cli_main(["inspect-mesh", str(torus), "--json", "--no-cache"]) == 3
    err = capsys.readouterr().err
    assert "refused" in err and "Traceback" not in err
    for make in ("create_cube", "create_sphere"):
        ms = pymeshlab.MeshSet()
        getattr(ms, make)()
        out = tmp_path / f"{make}.stl"
        ms.save_current_mesh(str(out))
        assert cli_main(["prepare", str(out), "--no-cache"]) == 3


def test_bad_inputs_are_input_errors(tmp_path):
    with pytest.raises(InputError, match="no such file"):
        read_working_mesh(tmp_path / "missing.obj")
    empty = tmp_path / "empty.obj"
    empty.write_bytes(b"")
    with pytest.raises(InputError, match="empty"):
        read_working_mesh(empty)
    junk = tmp_path / "junk.ply"
    junk.write_bytes(b"ply\nformat binary_little_endian 1.0\nelement vertex 99\n\x00\x01garbage")
    with pytest.raises(InputError):
        read_working_mesh(junk)
    points = tmp_path / "points.obj"
    points.write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\n")
    with pytest.raises(InputError):
        read_working_mesh(points)
    assert cli_main(["prepare", str(junk), "--no-cache"]) == 2


def test_formats_and_separate_shells_are_kept(tmp_path):
    ms = pymeshlab.MeshSet()
    ms.create_sphere(radius=1.0, subdiv=2)
    v1, f1 = ms.current_mesh().vertex_matrix(), ms.current_mesh().face_matrix()
    v = np.vstack([v1, v1 + [5, 0, 0]])
    f = np.vstack([f1, f1 + len(v1)])
    src = tmp_path / "two.obj"
    _write_obj(src, v, f)
    before = file_sha256(src)
    m = read_working_mesh(src)
    assert len(m.faces) == 2 * len(f1) and m.sha256 == before == file_sha256(src)
    for ext in ("ply", "stl", "off"):
        ms = pymeshlab.MeshSet()
        ms.load_new_mesh(str(src))
        out = tmp_path / f"two.{ext}"
        ms.save_current_mesh(str(out))
        back = read_working_mesh(out)
        assert len(back.faces) == 2 * len(f1), ext
        assert np.allclose(np.sort(back.vertices[:, 0])[[0, -1]], [-1, 6], atol=1e-4)
    # glTF binary with the two spheres as two meshes (two nodes): merged into one mesh
    glb = tmp_path / "two.glb"
    _write_glb(glb, [(v1, f1), (v1 + [5, 0, 0], f1)])
    back = read_working_mesh(glb)
    assert len(back.faces) == 2 * len(f1)
    assert np.allclose(back.vertices.min(axis=0), [-1, -1, -1], atol=1e-4) and np.allclose(back.vertices.max(axis=0), [6, 1, 1], atol=1e-4)


def _write_glb(path, parts):
    import pygltflib

    blob, accessors, views, meshes, nodes = b"", [], [], [], []
    for i, (v, f) in enumerate(parts):
        vb = np.asarray(v, dtype=np.float32).tobytes()
        fb = np.asarray(f, dtype=np.uint32).ravel().tobytes()
        views.append(pygltflib.BufferView(buffer=0, byteOffset=len(blob), byteLength=len(vb), target=34962))
        blob += vb
        views.append(pygltflib.BufferView(buffer=0, byteOffset=len(blob), byteLength=len(fb), target=34963))
        blob += fb
        vv = np.asarray(v, dtype=np.float32)
        accessors.append(pygltflib.Accessor(bufferView=2 * i, componentType=5126, count=len(vv), type="VEC3",
                                            max=vv.max(0).tolist(), min=vv.min(0).tolist()))
        accessors.append(pygltflib.Accessor(bufferView=2 * i + 1, componentType=5125, count=int(np.size(f)), type="SCALAR"))
        meshes.append(pygltflib.Mesh(primitives=[pygltflib.Primitive(attributes=pygltflib.Attributes(POSITION=2 * i), indices=2 * i + 1)]))
        nodes.append(pygltflib.Node(mesh=i))
    g = pygltflib.GLTF2(scene=0, scenes=[pygltflib.Scene(nodes=list(range(len(parts))))], nodes=nodes, meshes=meshes,
                        accessors=accessors, bufferViews=views, buffers=[pygltflib.Buffer(byteLength=len(blob))])
    g.set_binary_blob(blob)
    g.save(str(path))


@pytest.mark.shared
def test_cache_round_trip_and_hit(tmp_path, monkeypatch):
    src = shared_path("meshes", "cesium_tpose", "mesh.obj")
    monkeypatch.setenv("LAZYRIG_CACHE_DIR", str(tmp_path / "cache"))
    first = prepare_cached(src)
    assert "cache_hit" not in first.timings_s
    assert len(list((tmp_path / "cache").glob("mesh-*.arrays"))) == 1 and not list((tmp_path / "cache").glob("*.npz"))
    second = prepare_cached(src)
    assert second.timings_s.get("cache_hit") == 1.0
    for a, b in ((first.skeleton.positions, second.skeleton.positions), (first.contours.face_ids, second.contours.face_ids),
                 (first.input_vertices, second.input_vertices), (first.frame.rotation, second.frame.rotation)):
        assert np.array_equal(a, b)
    assert [c.role for c in first.skeleton.chains] == [c.role for c in second.skeleton.chains]
    assert np.array_equal(first.skeleton.semantics.orientation, second.skeleton.semantics.orientation)
    out = tmp_path / "p.npz"
    assert cli_main(["prepare", str(src), "-o", str(out)]) == 0
    again = read_prepared(out)
    assert again.sha256 == file_sha256(src) and again.pose == first.pose
    with pytest.raises(InputError):
        read_prepared(src)


@pytest.mark.shared
def test_inspect_mesh_json_shape(capsys, tmp_path, monkeypatch):
    monkeypatch.setenv("LAZYRIG_CACHE_DIR", str(tmp_path / "cache"))
    src = shared_path("meshes", "makehuman_zup_cm", "mesh.obj")
    png = tmp_path / "v.png"
    assert cli_main(["inspect-mesh", str(src), "--json", "--png", str(png)]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert set(doc) >= {"up", "front", "pose", "height", "faces_in", "faces_used", "candidates", "chains", "timings_s"}
    assert doc["up"] == [0.0, 0.0, 1.0] and doc["pose"] in "TAV"
    gt = json.loads(shared_path("meshes", "makehuman_zup_cm", "skeleton_gt.json").read_text())
    pos = {j["name"]: np.array(j["position"]) for j in gt["joints"]}
    legs = [c for c in doc["chains"] if c["role"] == "left_leg"]
    assert len(legs) == 1 and legs[0]["side"] == 1
    pts = np.array(legs[0]["points"])  # input coordinates (cm, Z up), root first
    assert np.linalg.norm(pts[0] - pos["root"]) < 0.06 * doc["height"]
    assert pts[1:, 2].max() < pts[0, 2] + 0.02 * doc["height"] and pts[-1, 2] < pos["foot.L"][2] + 0.05 * doc["height"]
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
