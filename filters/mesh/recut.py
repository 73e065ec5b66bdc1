"""Limb re-cuts, one at a time or several at once.

`cut_at` cuts one plane through the faces near a point. The marches along independent limbs
(both legs and both arms, each towards the body and away from it) are written as cutting
generators: each yields the list of cuts it needs next, (point, normal, ball) requests, and
receives their loops. `side_by_side` runs several in lockstep, so that `run` slices and
joins the cuts of all of them in one batch per step (`slicing.slice_cuts`,
`contours.join_cuts`): the per-call overhead of a small cut is paid once per step instead of
once per limb, and every cut gets the same loops, with the same bits, as on its own.
"""
from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

import numpy as np

from lazyrig.mesh.contours import Loops, join_cuts, join_loops
from lazyrig.mesh.nearest import kd_tree
from lazyrig.mesh.slicing import slice_cuts, slice_one_plane
from lazyrig.mesh.thresholds import MESH_THRESHOLDS as TOL
from lazyrig.mesh.vec import cross_rows


@dataclass
class Mesh:
    """The working mesh with its search trees (face centres and vertices)."""

    v: np.ndarray
    f: np.ndarray
    tree: "cKDTree"  # face centres
    face_reach: float
    vtree: "cKDTree"  # vertices
    centres: np.ndarray | None = None  # face centres (v[f].mean(axis=1))
    corners: tuple | None = None  # (v[f[:, 0]], v[f[:, 1]], v[f[:, 2]]), gathered once
    _cross: np.ndarray | None = None  # face_cross(), once asked

    @classmethod
    def build(cls, v, f):
        """The mesh with its face-centre and vertex trees."""
        corners = tuple(np.take(v, f[:, k], axis=0) for k in range(3))
        cent = (corners[0] + corners[1] + corners[2]) / 3.0  # vec.face_centres, from the corners gathered once
        reach = _largest_reach(corners, cent) if len(f) else 0.0
        return cls(v, f, kd_tree(cent), reach, kd_tree(v), cent, corners)

    def face_cross(self) -> np.ndarray:
        """(F, 3) cross_rows(b - a, c - a) of each face's corners (twice its area along its
        normal), as vec.face_areas and symmetry's vertex normals form it: made once for both."""
        if self._cross is None:
            a, b, c = self.corners if self.corners is not None else (np.take(self.v, self.f[:, k], axis=0) for k in range(3))
            self._cross = cross_rows(b - a, c - a)
        return self._cross


def _largest_reach(corners: list, cent: np.ndarray) -> float:
    """norm_rows(v[f] - centres).max() of the faces' corner rows v[f[:, k]]: the root of the
    largest squared distance (a correctly rounded root is monotonic, so the largest root is the
    root of the largest square), corner by corner (the same squares, one gather less)."""
    largest = []
    for c in corners:
        d = c - cent
        sq = d * d
        largest.append((sq[:, 0] + sq[:, 1] + sq[:, 2]).max())
    return math.sqrt(float(np.max(largest)))  # (a NaN stays a NaN, as in the one reduction)


def _near_faces(mesh: Mesh, point: np.ndarray, ball: float) -> np.ndarray:
    """The faces whose centre lies within `ball` (plus the largest face's reach) of `point`, in the tree's order."""
    return np.asarray(mesh.tree.query_ball_point(point, ball + mesh.face_reach), dtype=np.int64)


def cut_at(mesh: Mesh, point: np.ndarray, normal: np.ndarray, ball: float) -> Loops:
    """Loops of the plane through `point` with `normal`, using only faces within `ball`."""
    return join_loops(slice_one_plane(mesh.v, mesh.f, normal, float(point @ normal), _near_faces(mesh, point, ball)),
                      gap_tol=TOL.gap_tol * TOL.cut_gap_share)


def cut_many(mesh: Mesh, requests: list) -> list[Loops]:
    """cut_at of every (point, normal, ball) request, sliced and joined in one batch."""
    if len(requests) == 1:
        return [cut_at(mesh, *requests[0])]
    points = np.array([p for p, _, _ in requests])
    reach = np.array([ball + mesh.face_reach for _, _, ball in requests])
    # One query for all points: each point's faces in the tree's order, as its own query gives them,
    # read into one array (one conversion instead of one per cut).
    lists = mesh.tree.query_ball_point(points, reach, return_sorted=False)
    counts = np.fromiter(map(len, lists), dtype=np.int64, count=len(lists))
    face_ids = np.fromiter(itertools.chain.from_iterable(lists), dtype=np.int64, count=int(counts.sum()))
    seg, units = slice_cuts(mesh.v, mesh.f, [n for _, n, _ in requests], [float(p @ n) for p, n, _ in requests],
                            (face_ids, counts))
    return join_cuts(seg, units, gap_tol=TOL.gap_tol * TOL.cut_gap_share)


def run(mesh: Mesh, gen):
    """Drive a cutting generator to its end, each step's cuts made in one batch; its return value."""
    try:
        requests = next(gen)
        while True:
            requests = gen.send(cut_many(mesh, requests))
    except StopIteration as done:
        return done.value


def _start(gen) -> tuple:
    """A cutting generator's first requests: ("ask", requests), ("done", value) or ("error", exception)."""
    try:
        return "ask", next(gen)
    except StopIteration as done:
        return "done", done.value
    except Exception as exc:  # noqa: BLE001  (kept, raised in the sequential order by the caller)
        return "error", exc


def _step(gen, loops: list) -> tuple:
    """The generator's next state after it receives the loops of its requests (as `_start`)."""
    try:
        return "ask", gen.send(loops)
    except StopIteration as done:
        return "done", done.value
    except Exception as exc:  # noqa: BLE001
        return "error", exc


def outcomes(gens: list):
    """A cutting generator running `gens` in lockstep (one list of all their requests per
    step); returns each one's ("done", value) or ("error", exception), in order."""
    state = [_start(g) for g in gens]
    while True:
        asking = [i for i, (kind, _) in enumerate(state) if kind == "ask"]
        if not asking:
            return state
        loops = yield [r for i in asking for r in state[i][1]]
        at = 0
        for i in asking:
            n = len(state[i][1])
            state[i] = _step(gens[i], loops[at : at + n])
            at += n


def side_by_side(gens: list):
    """`outcomes`, returning the values in order, or raising the first generator's exception
    (as running them one after the other would: a later one's work is then simply unused)."""
    return [value_of(o) for o in (yield from outcomes(gens))]


def value_of(outcome: tuple):
    """The value of an `outcomes` entry, or its exception raised."""
    kind, value = outcome
    if kind == "error":
        raise value
    return value
