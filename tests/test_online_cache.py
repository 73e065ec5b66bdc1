"""The online path's reuse and fast forms: per prepared mesh memo (lazyrig.memo), the skin
weights kept per fitted skeleton, and the fast forms that must give the same bits as the plain ones."""
from __future__ import annotations

import gc
import weakref

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from lazyrig.animate.retarget import _proper_rotations, _quats
from lazyrig.memo import _BY_OWNER, forget, remembered
from lazyrig.sample import write_sample
from lazyrig.skin.attach import skeleton_key, skin_prepared
from lazyrig.skin.gaussian import _mesh_labels, segment_distance, skin_prepared_gaussian


def _skin_keys(prepared) -> list:
    return [k for k in _BY_OWNER.get(prepared, {}) if isinstance(k, tuple) and k[0] == "skin"]


def test_skin_hit_gives_the_weights_made_afresh(sample_fit):
    prepared, fit = sample_fit
    forget(prepared)
    first = skin_prepared(prepared, fit.positions, fit.parents, fit.roles)
    assert len(_skin_keys(prepared)) == 1
    first.weights[:] = 0.0  # a caller writing to its weights must not change what is kept
    hit = skin_prepared(prepared, fit.positions.copy(), fit.parents.copy(), fit.roles.copy())
    assert len(_skin_keys(prepared)) == 1
    fresh = skin_prepared_gaussian(prepared, fit.positions, fit.parents, fit.roles)
    np.testing.assert_array_equal(hit.joints, fresh.joints)
    np.testing.assert_array_equal(hit.weights, fresh.weights)
    np.testing.assert_array_equal(hit.labels, fresh.labels)
    assert hit.method == fresh.method == "gaussian"


def test_changed_skeleton_misses(sample_fit):
    prepared, fit = sample_fit
    forget(prepared)
    base = skin_prepared(prepared, fit.positions, fit.parents, fit.roles)
    moved = fit.positions.copy()
    moved[len(moved) // 2] += (0.0, 0.02, 0.0)  # one joint 2 % of the body height higher
    other = skin_prepared(prepared, moved, fit.parents, fit.roles)
    assert len(_skin_keys(prepared)) == 2
    assert not np.array_equal(base.weights, other.weights), "a moved joint must change the weights"
    fresh = skin_prepared_gaussian(prepared, moved, fit.parents, fit.roles)
    np.testing.assert_array_equal(other.weights, fresh.weights)
    np.testing.assert_array_equal(other.joints, fresh.joints)


def test_skeleton_key_sees_positions_parents_roles_and_method(sample_fit):
    _, fit = sample_fit
    key = skeleton_key(fit.positions, fit.parents, fit.roles, "gaussian")
    assert key == skeleton_key(fit.positions.copy(), list(fit.parents), fit.roles.astype(np.int32), "gaussian")
    nudged = fit.positions.copy()
    nudged[3, 0] = np.nextafter(nudged[3, 0], np.inf)  # the last bit of one coordinate
    roles = fit.roles.copy()
    roles[-1] = (roles[-1] + 1) % 7
    parents = fit.parents.copy()
    parents[-1] = 0
    for other in (skeleton_key(nudged, fit.parents, fit.roles, "gaussian"),
                  skeleton_key(fit.positions, parents, fit.roles, "gaussian"),
                  skeleton_key(fit.positions, fit.parents, roles, "gaussian"),
                  skeleton_key(fit.positions, fit.parents, fit.roles, "heat")):
        assert other != key


def test_memo_lives_with_its_owner_only():
    class Owner:
        pass

    owner = Owner()
    calls = []
    assert remembered(owner, "k", lambda: calls.append(1) or len(calls)) == 1
    assert remembered(owner, "k", lambda: calls.append(1) or len(calls)) == 1
    assert remembered(owner, ("k2", 1), lambda: 7) == 7 and len(calls) == 1
    forget(owner, "k2")
    assert list(_BY_OWNER[owner]) == ["k"]
    del owner
    gc.collect()
    assert not any(type(o).__name__ == "Owner" for o in _BY_OWNER.keys())


def test_mesh_labels_are_those_made_afresh(sample_fit):
    prepared, fit = sample_fit
    forget(prepared)
    kept = remembered(prepared, "gaussian_labels", lambda: _mesh_labels(prepared))
    for a, b in zip(kept, _mesh_labels(prepared)):
        np.testing.assert_array_equal(a, b)


def _plain_segment_distance(points, a, b):
    """The distance as first written: (P, B, 3) closest points and np.linalg.norm."""
    ab = b - a
    ll = np.einsum("bk,bk->b", ab, ab)
    ap = points[:, None, :] - a[None, :, :]
    t = np.clip(np.einsum("pbk,bk->pb", ap, ab) / np.where(ll > 0, ll, 1.0), 0.0, 1.0)
    closest = a[None] + t[..., None] * ab[None]
    return np.linalg.norm(points[:, None, :] - closest, axis=2)


def test_segment_distance_same_bits_as_norm():
    rng = np.random.default_rng(15)
    points = rng.normal(size=(3000, 3))
    a, b = rng.normal(size=(40, 3)), rng.normal(size=(40, 3))
    b[5] = a[5]  # a zero-length bone
    np.testing.assert_array_equal(segment_distance(points, a, b), _plain_segment_distance(points, a, b))


def test_quaternions_same_bits_as_scipys_validated_path():
    mats = Rotation.random(5000, random_state=15).as_matrix().reshape(50, 100, 3, 3)
    assert _proper_rotations(mats.reshape(-1, 3, 3))
    expected = Rotation.from_matrix(mats.reshape(-1, 3, 3)).as_quat().reshape(50, 100, 4)
    np.testing.assert_array_equal(_quats(mats), expected)
    bad = mats.copy()
    bad[3, 7] *= 1.001  # not orthogonal: scipy's own orthogonalisation must run
    assert not _proper_rotations(bad.reshape(-1, 3, 3))
    np.testing.assert_array_equal(_quats(bad), Rotation.from_matrix(bad.reshape(-1, 3, 3)).as_quat().reshape(50, 100, 4))
    mirrored = mats[:1, :2].copy()
    mirrored[0, 1] = -mirrored[0, 1]  # det -1: scipy refuses it, so must the fast path
    assert not _proper_rotations(mirrored.reshape(-1, 3, 3))
    with pytest.raises(ValueError):
        _quats(mirrored)


@pytest.mark.parametrize("textured", [False, True])
def test_glb_bytes_are_pygltflibs(tmp_path, textured):
    """The GLB and .gltf written without pygltflib are what pygltflib writes for the document, byte for byte."""
    import base64

    from lazyrig.formats.gltf_write import build_gltf, gltf_bytes
    from lazyrig.pipeline.rig import rig_mesh

    paths = write_sample(tmp_path, pose="A", textured=textured)
    mesh = paths["textured_mesh"] if textured else paths["mesh"]
    run = rig_mesh(str(mesh), str(paths["motion"]), cache_dir=str(tmp_path / "cache"))
    doc = build_gltf(run.rigged)
    assert gltf_bytes(run.rigged) == b"".join(doc.save_to_bytes())
    doc.buffers[0].uri = "data:application/octet-stream;base64," + base64.b64encode(doc.binary_blob()).decode("ascii")
    assert gltf_bytes(run.rigged, binary=False) == doc.to_json(separators=(",", ":")).encode("utf-8")
    if textured:
        assert doc.images, "the textured sample must exercise the embedded images"


def test_memo_keeps_at_most_limit_of_a_kind():
    class Owner:
        pass

    owner = Owner()
    for i in range(6):
        remembered(owner, ("skin", i), lambda i=i: i, limit=4)
    remembered(owner, "labels", lambda: "kept")
    assert [k for k in _BY_OWNER[owner] if k != "labels"] == [("skin", i) for i in range(2, 6)]
    assert remembered(owner, ("skin", 5), lambda: -1, limit=4) == 5, "a hit is not made again"
    assert remembered(owner, "labels", lambda: "made again") == "kept"


def test_what_is_kept_does_not_keep_the_prepared_mesh_alive(tmp_path):
    """Nothing remembered for a prepared mesh refers back to it: a batch worker's meshes are freed."""
    from lazyrig.pipeline.rig import rig_mesh

    paths = write_sample(tmp_path, pose="A")
    run = rig_mesh(str(paths["mesh"]), str(paths["motion"]), cache_dir=str(tmp_path / "cache"))
    skin_prepared(run.prepared, run.fit.positions, run.fit.parents, run.fit.roles)
    kinds = {k if isinstance(k, str) else k[0] for k in _BY_OWNER[run.prepared]}
    assert {"gaussian_labels", "smoothing_step", "inside_tester", "export_source", "skin"} <= kinds
    owners = len(_BY_OWNER)
    alive = weakref.ref(run.prepared)
    del run
    gc.collect()
    assert alive() is None
    assert len(_BY_OWNER) <= owners - 1  # the prepared mesh's slot (and its motion's world positions) went with it
