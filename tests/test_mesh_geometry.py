"""Slicer vs MeshLab's planar section, loop measures, k-lines, renderer."""
from __future__ import annotations

import zlib

import numpy as np
import pymeshlab
import pytest

from conftest import shared_path
from lazyrig.mesh.contours import join_loops
from lazyrig.mesh.klines import fit_klines
from lazyrig.mesh.io import read_working_mesh
from lazyrig.report.render import encode_png, render_views
from lazyrig.mesh.slicing import slice_planes, slice_with_pymeshlab


def torus(h=3.0, v=1.0):
    ms = pymeshlab.MeshSet()
    ms.create_torus(hradius=h, vradius=v, hsubdiv=48, vsubdiv=24)
    m = ms.current_mesh()
    return np.array(m.vertex_matrix()), np.array(m.face_matrix(), dtype=np.int64)


def sphere(r=1.0):
    ms = pymeshlab.MeshSet()
    ms.create_sphere(radius=r, subdiv=4)
    m = ms.current_mesh()
    return np.array(m.vertex_matrix()), np.array(m.face_matrix(), dtype=np.int64)


def _match(a, b):
    """Pair loops of a and b by plane and nearest centroid; return max centroid/perimeter errors."""
    assert a.n == b.n
    worst_c, worst_p = 0.0, 0.0
    for c in range(a.n):
        same = np.flatnonzero(b.plane == a.plane[c])
        key = np.linalg.norm(b.centroid[same] - a.centroid[c], axis=1) + np.abs(b.radius[same] - a.radius[c])
        j = same[np.argmin(key)]
        worst_c = max(worst_c, float(np.linalg.norm(b.centroid[j] - a.centroid[c])))
        worst_p = max(worst_p, abs(b.perimeter[j] - a.perimeter[c]) / a.perimeter[c])
        assert abs(b.area[j] - a.area[c]) <= 1e-5 * max(a.area[c], 1e-9) + 1e-9  # MeshLab works in float32
    return worst_c, worst_p


@pytest.mark.parametrize("normal", [(1, 0, 0), (0, 0, 1), (0.3, 0.5, 0.8)])
def test_numpy_slicer_matches_meshlab_on_torus(normal):
    v, f = torus()
    offsets = np.linspace(-3.9, 3.9, 9) + 0.0123  # off the vertex rings: MeshLab differs on exact hits
    ours = join_loops(slice_planes(v, f, normal, offsets))
    ref = join_loops(slice_with_pymeshlab(v, f, normal, offsets))
    c, p = _match(ours, ref)
    assert c < 1e-5 and p < 1e-5
    assert ours.closed.all()


def test_numpy_slicer_matches_meshlab_on_a_body():
    m = read_working_mesh(shared_path("meshes", "makehuman_base", "mesh.obj"))
    lo, hi = m.vertices[:, 1].min(), m.vertices[:, 1].max()
    offsets = np.linspace(lo, hi, 14)[1:-1]
    ours = join_loops(slice_planes(m.vertices, m.faces, (0, 1, 0), offsets))
    ref = join_loops(slice_with_pymeshlab(m.vertices, m.faces, (0, 1, 0), offsets))
    c, p = _match(ours, ref)
    assert c < 1e-5 * (hi - lo) and p < 1e-5


def test_torus_sections_have_the_expected_topology_and_measures():
    v, f = torus(3.0, 1.0)
    loops = join_loops(slice_planes(v, f, (0, 0, 1), [0.0]))  # equator: two concentric circles
    assert loops.n == 2
    assert sorted(np.round(loops.radius, 1)) == [2.0, 4.0]
    assert np.allclose(loops.centroid, 0.0, atol=1e-6)
    assert loops.outer.sum() == 1  # the inner circle is nested in the outer one
    side = join_loops(slice_planes(v, f, (1, 0, 0), [0.0]))  # across the ring: two tube sections
    assert side.n == 2
    assert np.allclose(np.sort(np.abs(side.centroid[:, 1])), [3.0, 3.0], atol=0.02)
    assert np.allclose(side.area, np.pi * 1.0, rtol=0.03)


def test_open_loop_from_a_hole_is_bridged_and_centred():
    v, f = sphere(1.0)
    # punch a hole: drop the faces around +X near the equator
    c = v[f].mean(axis=1)
    keep = ~((c[:, 0] > 0.9) & (np.abs(c[:, 1]) < 0.15))
    f = f[keep]
    seg = slice_planes(v, f, (0, 1, 0), [0.0])
    raw = join_loops(seg)
    assert raw.n == 1 and not raw.closed[0]
    bridged = join_loops(seg, gap_tol=1.0)  # the gap chord is about 0.88
    assert bridged.n == 1 and not bridged.closed[0]
    assert np.linalg.norm(bridged.centroid[0]) < 0.02  # the bridge restores the centre
    assert abs(bridged.area[0] - np.pi) < 0.1
    assert np.linalg.norm(raw.centroid[0]) > np.linalg.norm(bridged.centroid[0])


def test_plane_through_vertices_is_still_closed():
    v, f = torus()
    loops = join_loops(slice_planes(v, f, (1, 0, 0), [0.0]))
    assert loops.closed.all() and loops.n == 2


def test_klines_recovers_an_l_shape():
    t = np.linspace(0, 1, 40)[:, None]
    pts = np.vstack([t * [0, 1, 0], [0, 0, 0] + t * [1, 0, 0]])
    pts = pts + np.random.default_rng(0).normal(scale=0.003, size=pts.shape)
    kl = fit_klines(pts, k0=6, tol=0.02, max_steps=30)
    assert len(kl.segments) == 2
    dirs = [abs((s[1] - s[0]) / np.linalg.norm(s[1] - s[0])) for s in kl.segments]
    assert sorted(int(np.argmax(d)) for d in dirs) == [0, 1]
    assert kl.error / len(pts) < 0.01


def test_klines_splits_when_tolerance_is_exceeded():
    t = np.linspace(0, 1, 60)[:, None]
    arc = np.hstack([np.cos(t * np.pi), np.sin(t * np.pi), 0 * t])
    coarse = fit_klines(arc, k0=1, tol=0.5, max_steps=10)
    fine = fit_klines(arc, k0=1, tol=0.02, max_steps=30)
    assert len(fine.segments) > len(coarse.segments)


def _decode_png(data: bytes) -> np.ndarray:
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    pos, idat, w, h = 8, b"", 0, 0
    while pos < len(data):
        n = int.from_bytes(data[pos : pos + 4], "big")
        tag = data[pos + 4 : pos + 8]
        body = data[pos + 8 : pos + 8 + n]
        assert zlib.crc32(tag + body) & 0xFFFFFFFF == int.from_bytes(data[pos + 8 + n : pos + 12 + n], "big")
        if tag == b"IHDR":
            w, h = int.from_bytes(body[:4], "big"), int.from_bytes(body[4:8], "big")
        elif tag == b"IDAT":
            idat += body
        pos += 12 + n
    raw = np.frombuffer(zlib.decompress(idat), dtype=np.uint8).reshape(h, 1 + 3 * w)
    assert (raw[:, 0] == 0).all()
    return raw[:, 1:].reshape(h, w, 3)


def test_render_views_draws_mesh_lines_and_dots(tmp_path):
    v, f = sphere(1.0)
    out = tmp_path / "s.png"
    img = render_views(v, f, polylines=[(np.array([[0, -1.5, 0], [0, 1.5, 0]]), (255, 0, 0))],
                       points=[(np.array([[0.8, 0, 0]]), (0, 0, 255))], path=str(out), size=128)
    back = _decode_png(out.read_bytes())
    assert back.shape == (128, 256, 3) and (back == img).all()
    left, right = img[:, :128], img[:, 128:]
    for view in (left, right):
        shaded = (view != 250).any(axis=-1) & (view[..., 0] != 255) & (view[..., 2] != 255)
        disc = np.pi * (0.92 * 128 / 2) ** 2  # the sphere fills 92 % of the view
        assert 0.8 * disc < shaded.sum() < 1.1 * disc
        assert ((view[..., 0] == 255) & (view[..., 1] == 0)).sum() > 50  # the red line
    # front view: the dot at +X (the character's left) is on the image's right
    blue = np.argwhere((left[..., 2] == 255) & (left[..., 0] == 0))
    assert blue[:, 1].mean() > 64
    assert encode_png(img) == out.read_bytes()
