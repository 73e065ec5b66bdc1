"""Session 20's re-match steps keep their bits: the rig's entry points run with a small ufunc
buffer and give the caller's back, the heights' depth layout (`kinematics.HeightPlan`) sums what
the per-level gathers summed, `rotation_between` by row forms is np.cross / np.linalg.norm's, and
floor_gap's row dots are the einsum's sum order."""
from __future__ import annotations

import numpy as np
import pytest

from lazyrig.animate import floor, kinematics
from lazyrig.animate.kinematics import HeightPlan, fork_floor, tree_levels
from lazyrig.animate.thresholds import ANIMATE_THRESHOLDS
from lazyrig.model.skeleton import Motion
from lazyrig.rotations import rotation_between
from lazyrig.ufunc_buffer import UFUNC_BUFFER, in_small_buffers
from random_motion import random_motion


def _random_parents(rng, n: int) -> np.ndarray:
    """A random tree of n joints in topological order."""
    return np.array([-1] + [int(rng.integers(0, j)) for j in range(1, n)])


def _heights_by_gathers(motion: Motion, up: np.ndarray) -> np.ndarray:
    """(F,) each frame's lowest height as the per-level pass in the joints' own order computed it
    (gathers of the parents and the inner joints, scatters back): the reference the plan must keep."""
    parents = np.asarray(motion.skeleton.parents)
    n = len(parents)
    has_child = np.zeros(n, dtype=bool)
    has_child[parents[parents >= 0]] = True
    local = kinematics.rotation_entries(motion.rotations).reshape(3, 3, n, -1)
    offsets = kinematics._local_offsets(motion, slice(None))
    turned, height = np.empty((3, n, local.shape[-1])), np.empty((n, local.shape[-1]))
    height[0] = up @ kinematics._root_positions(motion, slice(None))
    for c in range(3):
        turned[c, 0] = local[0, c, 0] * up[0] + local[1, c, 0] * up[1] + local[2, c, 0] * up[2]
    for joints in tree_levels(parents):
        vp = turned[:, parents[joints]]
        o = offsets[:, joints]
        height[joints] = height[parents[joints]] + (vp[0] * o[0] + vp[1] * o[1] + vp[2] * o[2])
        inner = joints[has_child[joints]]
        v, r = turned[:, parents[inner]], local[:, :, inner]
        for c in range(3):
            turned[c, inner] = r[0, c] * v[0] + r[1, c] * v[1] + r[2, c] * v[2]
    return height.min(axis=0)


def test_small_buffers_inside_the_call_and_the_callers_size_after_it_also_on_an_error():
    seen = []

    @in_small_buffers
    def inner(fail: bool):
        seen.append(np.getbufsize())
        if fail:
            raise ValueError("boom")
        return nested()

    @in_small_buffers
    def nested():
        seen.append(np.getbufsize())
        return 7

    old = np.setbufsize(4096)
    try:
        assert inner(False) == 7
        assert np.getbufsize() == 4096
        with pytest.raises(ValueError):
            inner(True)
        assert np.getbufsize() == 4096
    finally:
        np.setbufsize(old)
    assert seen == [UFUNC_BUFFER] * 3


def test_the_rigs_entry_points_run_in_small_buffers():
    import lazyrig.fit.motion_anatomy as anatomy
    import lazyrig.pipeline.assemble as assemble
    import lazyrig.pipeline.rig as rig
    import lazyrig.formats.gltf_write as gltf_write

    wrapper = in_small_buffers(lambda: None).__code__
    for fn in (anatomy.analyse_motion, assemble.fit_motion_skeleton, assemble.build_rigged_mesh, rig.rig_mesh, gltf_write.gltf_chunks):
        assert fn.__code__ is wrapper and fn.__wrapped__.__name__ == fn.__name__


def test_height_plan_levels_are_slices_inner_joints_first_parents_before_children():
    rng = np.random.default_rng(20)
    for n in (1, 2, 5, 13, 40, 90):
        parents = _random_parents(rng, n)
        has_child = np.zeros(n, dtype=bool)
        has_child[parents[parents >= 0]] = True
        plan = HeightPlan.of(parents, has_child)
        assert sorted(plan.order.tolist()) == list(range(n)) and plan.order[0] == 0
        assert plan.inner[0] == 0 and sorted(plan.inner[1:].tolist()) == sorted(np.flatnonzero(has_child[1:]) + 1)
        place = np.empty(n, dtype=np.int64)
        place[plan.order] = np.arange(n)
        for (a, b, kids_end, t), up_h, up_t in zip(plan.levels, plan.parent_height, plan.parent_turned):
            level = plan.order[a:b]
            assert has_child[level[: kids_end - a]].all() and not has_child[level[kids_end - a :]].any()
            assert np.array_equal(plan.inner[t : t + kids_end - a], level[: kids_end - a])
            assert np.array_equal(plan.order[up_h], parents[level]) and np.array_equal(plan.inner[up_t], parents[level])
            assert (place[parents[level]] < a).all()


def test_fork_floor_heights_by_the_plan_are_the_per_level_gathers_bits():
    rng = np.random.default_rng(21)
    up = np.array([0.2, 0.95, -0.1])
    for n, frames, animated in ((1, 3, False), (9, 1, False), (30, 700, False), (45, 1100, True), (70, 40, True)):
        motion = random_motion(rng, _random_parents(rng, n), frames, animated)
        _, lowest = fork_floor(motion, 0, up)
        assert lowest.tobytes() == _heights_by_gathers(motion, up).tobytes()


def _rotation_between_by_numpy(a, b) -> np.ndarray:
    """rotation_between as written before its row forms (np.linalg.norm, np.sum, np.cross)."""
    va, vb = np.asarray(a, dtype=np.float64), np.asarray(b, dtype=np.float64)
    shape = np.broadcast_shapes(va.shape, vb.shape)
    va, vb = np.broadcast_to(va, shape), np.broadcast_to(vb, shape)
    na, nb = np.linalg.norm(va, axis=-1, keepdims=True), np.linalg.norm(vb, axis=-1, keepdims=True)
    degenerate = ((na < 1e-300) | (nb < 1e-300))[..., 0]
    ua, ub = va / np.where(na < 1e-300, 1.0, na), vb / np.where(nb < 1e-300, 1.0, nb)
    cross = np.cross(ua, ub)
    sin = np.linalg.norm(cross, axis=-1)
    cos = np.clip(np.sum(ua * ub, axis=-1), -1.0, 1.0)
    angle = np.arctan2(sin, cos)
    perp = np.cross(ua, np.eye(3)[np.argmin(np.abs(ua), axis=-1)])
    near_flat = sin < 1e-12
    axis = np.where(near_flat[..., None], perp, cross)
    angle = np.where(near_flat, np.where(cos < 0.0, np.pi, 0.0), angle)
    angle = np.where(degenerate, 0.0, angle)
    ax = np.broadcast_to(axis, np.broadcast_shapes(axis.shape[:-1], angle.shape) + (3,))
    norm = np.linalg.norm(ax, axis=-1)
    safe = norm > 1e-300
    unit = np.where(safe[..., None], ax / np.where(safe, norm, 1.0)[..., None], 0.0)
    theta = np.where(safe, angle, 0.0)
    x, y, z = np.moveaxis(unit, -1, 0)
    c, s = np.cos(theta), np.sin(theta)
    v = 1.0 - c
    rows = [c + x * x * v, x * y * v - z * s, x * z * v + y * s, y * x * v + z * s, c + y * y * v,
            y * z * v - x * s, z * x * v - y * s, z * y * v + x * s, c + z * z * v]
    return np.stack(rows, axis=-1).reshape(shape[:-1] + (3, 3))


def test_rotation_between_by_row_forms_has_the_numpy_forms_bits():
    rng = np.random.default_rng(22)
    for _ in range(60):
        k = int(rng.integers(1, 40))
        a = rng.standard_normal((k, 3)) * 10.0 ** rng.integers(-6, 6)
        b = rng.standard_normal((k, 3))
        pick = rng.random(k)
        b[pick < 0.15] = 3.0 * a[pick < 0.15]  # parallel
        b[(pick >= 0.15) & (pick < 0.3)] = -0.5 * a[(pick >= 0.15) & (pick < 0.3)]  # antiparallel
        a[(pick >= 0.3) & (pick < 0.35)] = 0.0
        a[(pick >= 0.35) & (pick < 0.4)] = np.eye(3)[int(rng.integers(0, 3))]
        for x, y in ((a, b), (a[0], b), (a, b[0]), (a[0], b[0]), (a[None], b[:, None])):
            got = rotation_between(x, y)
            assert got.tobytes() == _rotation_between_by_numpy(x, y).tobytes()


def test_row_dots_sum_x_plus_z_then_y_within_rounding_of_the_einsum():
    rng = np.random.default_rng(23)
    for k, f in ((1, 1), (7, 3), (300, 64)):
        a, v = rng.standard_normal((k, f, 3)), rng.standard_normal((k, 3))
        got = floor._row_dots(a, v)
        p = a * v[:, None, :]
        assert got.tobytes() == ((p[..., 0] + p[..., 2]) + p[..., 1]).tobytes()
        np.testing.assert_allclose(got, np.einsum("kfc,kc->kf", a, v), rtol=0, atol=8e-16 * np.abs(p).sum(-1).max())


def test_kept_points_are_the_unique_of_the_stable_sorts_lowest_and_the_spread():
    rng = np.random.default_rng(24)
    for n, m, half in ((50, 0, 8), (50, 5, 8), (3000, 2500, 512), (3000, 700, 512), (400, 400, 16)):
        on_legs = np.sort(rng.choice(n, size=m, replace=False)) if m else np.arange(0)
        for height in (rng.normal(size=m), np.round(rng.normal(size=m), 1), np.zeros(m), -np.zeros(m)):
            want = np.unique(np.concatenate((on_legs[np.argsort(height, kind="stable")[:half]],
                                             on_legs[:: max(1, len(on_legs) // half)]))) if m else np.arange(0)
            got = floor._kept_points(on_legs, height, half, n)
            assert got.dtype == np.int64 and np.array_equal(got, want)


def test_floor_frames_spread_and_rounded_are_distinct_and_ascending():
    for spread in (ANIMATE_THRESHOLDS.floor_frames, 7, 200):
        for frames in range(0, 3000):
            picked = np.linspace(0, frames - 1, min(frames, spread)).round().astype(np.int64)
            assert np.array_equal(picked, np.unique(picked))


def test_has_rank_is_matrix_rank_above_zero_at_every_scale_around_the_tolerance():
    from lazyrig.animate.retarget import _has_rank

    rng = np.random.default_rng(25)
    tol = ANIMATE_THRESHOLDS.spread_rank_tol
    for _ in range(3000):
        rows = int(rng.integers(1, 6))
        a = rng.normal(size=(rows, 3)) * tol * 10.0 ** rng.uniform(-3, 3)
        if rng.random() < 0.3:  # rank one (parallel cross products), or exactly zero
            a = np.outer(rng.normal(size=rows), rng.normal(size=3)) * tol * 10.0 ** rng.uniform(-3, 3) * (rng.random() < 0.8)
        assert _has_rank(a, tol) == (np.linalg.matrix_rank(a, tol=tol) > 0)
