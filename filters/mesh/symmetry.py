"""The body's mirror plane, found from the mesh alone (working frame, unit = body height).

A standing body's mirror plane is vertical and close to the working frame's x = const plane
(left-right is the line between the legs). Starting there, each step reflects a sample of the
surface's vertices, pairs each reflected vertex with the nearest surface vertex and refits
the plane that bisects the pairs (normal: the dominant direction of the pair differences, kept
horizontal; offset: the pairs' mean midpoint). The median pairing distance after the last step
says whether the body is mirror-symmetric (a modelled character) or not (a scan, a raised arm,
a prop in one hand). MATCH fits left and right joints as mirror pairs only on symmetric bodies.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from lazyrig.mesh.nearest import TIE_GAP, Pairing, kd_tree, nearest_rows, nearest_within, pairing, tree_distance
from lazyrig.mesh.thresholds import MESH_THRESHOLDS as TOL
from lazyrig.mesh.vec import cross_rows, norm_rows

PARAM_DIGITS = 6  # not tuning: decimals of the plane's numbers in params
# Not tuning (the answers are the same for any value, only the search's cost changes): a
# reflected vertex of a mirror-symmetric body lands within rounding of its partner, so its
# nearest vertex is found by a search bounded to this share of the median edge length
# (nearest.nearest_within; 1e-6 to 0.1 edges measured alike on the shared bodies).
PARTNER_REACH = 0.05


@dataclass(frozen=True)
class MirrorPlane:
    """Plane n . p = offset (n horizontal, pointing to the body's left) and how well it mirrors."""

    normal: np.ndarray  # (3,)
    offset: float
    residual: float  # share of reflected vertices farther than TOL.off_mirror from the surface
    symmetric: bool

    def reflect(self, points: np.ndarray) -> np.ndarray:
        """Mirror images of `points` (..., 3) across the plane."""
        p = np.asarray(points, dtype=np.float64)
        return p - 2.0 * ((p @ self.normal) - self.offset)[..., None] * self.normal

    def project(self, points: np.ndarray) -> np.ndarray:
        """Nearest points on the plane."""
        p = np.asarray(points, dtype=np.float64)
        return p - ((p @ self.normal) - self.offset)[..., None] * self.normal

    limbs: dict = field(default_factory=dict)  # "arms"/"legs" -> share of their vertices without a mirror image

    def to_params(self) -> dict:
        """The plane as JSON-ready params (rounded)."""
        return {"normal": [round(float(x), PARAM_DIGITS) for x in self.normal], "offset": round(float(self.offset), PARAM_DIGITS),
                "residual": round(float(self.residual), PARAM_DIGITS), "symmetric": bool(self.symmetric),
                "limbs": {k: round(float(x), PARAM_DIGITS) for k, x in sorted(self.limbs.items())}}

    def limb_mirrored(self, limb: str) -> bool:
        """Whether the surface around a limb pair mirrors (TOL.symmetric_fraction)."""
        return limb in self.limbs and self.limbs[limb] <= TOL.symmetric_fraction

    @classmethod
    def from_params(cls, d: dict) -> "MirrorPlane":
        """The plane back from to_params."""
        return cls(np.asarray(d["normal"], dtype=np.float64), float(d["offset"]), float(d["residual"]), bool(d["symmetric"]),
                   dict(d.get("limbs", {})))


@dataclass(frozen=True, eq=False)
class PartnerSearch:
    """A vertex tree whose `query` is nearest_within's with `bound` (> 0), else the tree's own:
    the same answers, cheaper where the reflected points land on their partners."""

    tree: "cKDTree"
    bound: float

    def query(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """tree.query(points), bit for bit."""
        return nearest_within(self.tree, points, self.bound) if self.bound > 0 else self.tree.query(points)

    def pair(self, points: np.ndarray, before: Pairing | None) -> Pairing:
        """`query`'s answers as a Pairing (nearest.pairing: the rows whose point moved little from
        `before`'s keep their partner unsearched)."""
        if self.bound > 0:
            return pairing(self.tree, points, self.bound, before)
        return Pairing(points, *self.tree.query(points), np.zeros(len(points)))


def _vertex_normals(v: np.ndarray, f: np.ndarray, cross: np.ndarray | None = None) -> np.ndarray:
    """Area-weighted unit vertex normals (`cross`: the faces' cross_rows(b - a, c - a), when the caller has them)."""
    if cross is None:
        a = np.take(v, f[:, 0], axis=0)
        cross = cross_rows(np.take(v, f[:, 1], axis=0) - a, np.take(v, f[:, 2], axis=0) - a)
    fn = cross  # area-weighted
    idx = np.concatenate([f[:, 0], f[:, 1], f[:, 2]])  # np.add.at's order (corner 0 of every face, then 1, 2)
    n = np.stack([np.bincount(idx, weights=np.tile(fn[:, c], 3), minlength=len(v)) for c in range(3)], axis=1)
    return n / np.maximum(norm_rows(n)[:, None], 1e-300)


def _query(tree: "cKDTree", points: np.ndarray, known: tuple | None, rows: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """tree.query(points); with `known` = (step, some points, their query), the rows ::step
    taken from it when they are those very points (a point's answer is its own). With `rows`
    (a mask holding every ::step row), only those rows are asked: the others get (inf, 0)."""
    if known is None or not np.array_equal(points[:: known[0]], known[1]):
        if rows is None:
            return tree.query(points)
        dist, idx = np.full(len(points), np.inf), np.zeros(len(points), dtype=np.intp)
        dist[rows], idx[rows] = tree.query(points[rows])
        return dist, idx
    step, _, (k_dist, k_idx) = known
    rest = np.ones(len(points), dtype=bool) if rows is None else rows.copy()
    rest[::step] = False
    dist, idx = np.full(len(points), np.inf), np.zeros(len(points), dtype=k_idx.dtype)
    dist[::step], idx[::step] = k_dist, k_idx
    dist[rest], idx[rest] = tree.query(points[rest])
    return dist, idx


def surface_distance(v: np.ndarray, normals: np.ndarray, tree: "cKDTree", points: np.ndarray, edge: float,
                     known: tuple | None = None, rows: np.ndarray | None = None) -> np.ndarray:
    """Distance of `points` to the surface, tessellation-free: to the tangent plane of the
    nearest vertex when that vertex is within two edge lengths, else to the vertex
    (`known`, `rows`: see _query; rows not asked get inf)."""
    dist, idx = _query(tree, points, known, rows)
    plane = np.abs(np.einsum("ij,ij->i", points - np.take(v, idx, axis=0), np.take(normals, idx, axis=0)))
    return np.where(dist <= 2.0 * edge, plane, dist)


def _off_mirror(v: np.ndarray, f: np.ndarray, cross: np.ndarray | None, tree: PartnerSearch, points: np.ndarray,
                edge: float, known: tuple | None, rows: np.ndarray) -> np.ndarray:
    """surface_distance(v, normals, tree, points, edge, known, rows) > TOL.off_mirror, the same
    booleans, measuring only the rows it takes to tell: a point with some vertex nearer than
    REACH (TOL.off_mirror less TIE_GAP) is not off, whichever vertex is its nearest (its surface
    distance is at most its nearest vertex's: the vertex's, or the tangent plane's along a unit
    normal). Such a vertex is the sample's known partner (`known`, its distance), the sample
    row itself for the image of its partner (measured: tree_distance), or found by a search
    bounded to the partner search's bound, then to REACH; only the rows with none are measured,
    and the vertex normals made only for them."""
    reach = TOL.off_mirror * (1.0 - TIE_GAP)
    unsure = rows.copy()
    if known is not None and np.array_equal(points[:: known[0]], known[1]):
        step, (k_dist, k_idx) = known[0], known[2]
        sample = np.arange(0, len(points), step)
        near = k_dist < reach
        unsure[sample[near]] = False
        partner, by = k_idx[near], sample[near]  # the image of each partner lands by its sample row
        close = tree_distance(np.take(points, partner, axis=0), np.take(v, by, axis=0)) < reach
        unsure[partner[close]] = False
    for bound in (min(tree.bound, reach), reach) if tree.bound > 0 else (reach,):  # the partner's reach first: cheaper
        ask = np.flatnonzero(unsure)
        if ask.size:
            d = tree.tree.query(np.take(points, ask, axis=0), distance_upper_bound=bound)[0]
            unsure[ask[d < bound]] = False
    off = np.zeros(len(points), dtype=bool)
    if unsure.any():
        off[unsure] = surface_distance(v, _vertex_normals(v, f, cross), tree, points, edge, None, unsure)[unsure] > TOL.off_mirror
    return off


LIMBS = {"arms": ("left_arm", "right_arm"), "legs": ("left_leg", "right_leg")}


def find_mirror_plane(vertices: np.ndarray, faces: np.ndarray, limb_points: dict | None = None, tree=None,
                      nearest=None, corners: tuple | None = None, cross: np.ndarray | None = None) -> MirrorPlane:
    """The mirror plane of a body's surface (working frame), see the module docstring. With
    `limb_points` (chain role -> points, all chains), also the share of each limb pair's
    vertices (those nearest its chains) without a mirror image. `tree`: a cKDTree of exactly
    these vertices, when the caller has one (the same tree gives the same answers); `nearest`:
    mesh.nearest's answer for the chains of `limb_points`, when the caller has it; `corners`,
    `cross`: the faces' corner rows and their cross_rows(b - a, c - a) (recut.Mesh's), likewise."""
    v = np.asarray(vertices, dtype=np.float64)
    f = np.asarray(faces, dtype=np.int64)
    c0, c1 = corners[:2] if corners is not None else (np.take(v, f[:, 0], axis=0), np.take(v, f[:, 1], axis=0))
    edge = float(np.median(norm_rows(c0 - c1))) if len(f) else 0.0
    tree = PartnerSearch(kd_tree(v) if tree is None else tree, PARTNER_REACH * edge if np.isfinite(edge) else 0.0)
    step = max(1, len(v) // TOL.symmetry_samples)
    sample = v[::step]
    normal = np.array([1.0, 0.0, 0.0])
    offset = float(np.median(v[:, 0]))
    plane = MirrorPlane(normal, offset, np.inf, False)
    dist = np.zeros(len(sample))
    known, paired = None, None
    for _ in range(TOL.symmetry_steps):
        reflected = plane.reflect(sample)
        paired = tree.pair(reflected, paired)  # a refit plane moves the reflected points little: most keep their partner
        dist, idx = paired.dist, paired.idx
        known = (step, reflected, (dist, idx))  # the last pairing: reused below when the plane stayed
        partner = np.take(v, idx, axis=0)
        keep = dist <= TOL.pair_outlier * max(float(np.median(dist)), 1e-9)
        diff = np.compress(keep, sample - partner, axis=0)
        diff[:, 1] = 0.0  # the plane of a standing body is vertical
        _, _, vt = np.linalg.svd(diff, full_matrices=False)
        n = vt[0] if vt[0] @ normal >= 0 else -vt[0]
        n[1] = 0.0
        if np.linalg.norm(n) < 1e-9:
            break
        n = n / np.linalg.norm(n)
        mid = 0.5 * np.compress(keep, sample + partner, axis=0)
        refit = MirrorPlane(n, float(np.mean(mid @ n)), np.inf, False)
        if np.array_equal(refit.normal, plane.normal) and refit.offset == plane.offset:
            break  # a fixed point: every further step would pair and refit exactly the same
        plane = refit
    limbs = {}
    if limb_points:
        # The vertices nearest each limb pair's chains are measured, and the sample (whose rows
        # are its own measurement: each reflected point is paired on its own); no other is read.
        mine = _limb_vertices(v, limb_points, nearest)
        needed = np.zeros(len(v), dtype=bool)
        needed[::step] = True
        for rows in mine.values():
            needed |= rows
        off_all = _off_mirror(v, f, cross, tree, plane.reflect(v), edge, known, needed)
        off = off_all[::step]
        limbs = {limb: float(off_all[rows].mean()) for limb, rows in mine.items() if rows.any()}
    else:
        off = surface_distance(v, _vertex_normals(v, f, cross), tree, plane.reflect(sample), edge) > TOL.off_mirror
    residual = float(off.mean())
    return MirrorPlane(plane.normal, plane.offset, residual, residual <= TOL.symmetric_fraction, limbs)


def _limb_vertices(v: np.ndarray, limb_points: dict, nearest) -> dict:
    """Per limb pair (LIMBS), the vertices nearest its chains' points (chains: role -> points;
    `nearest`: mesh.nearest's answer for them, when the caller has it)."""
    roles = sorted(limb_points)
    pts = np.concatenate([np.asarray(limb_points[r], dtype=np.float64) for r in roles])
    owner = np.concatenate([np.full(len(limb_points[r]), i) for i, r in enumerate(roles)])
    row_of = None if nearest is None else _rows_in(nearest, limb_points, roles)
    near = kd_tree(pts).query(v)[1] if row_of is None else nearest_rows(nearest, pts, row_of, v)[1]
    return {limb: np.isin(owner[near], [roles.index(r) for r in pair if r in roles]) for limb, pair in LIMBS.items()}


def _rows_in(nearest, limb_points: dict, roles: list) -> np.ndarray | None:
    """The row of the limb points (their arrays in `roles` order, concatenated) holding each of
    nearest.points' rows, or None unless those are the same chains' very points."""
    if sorted(nearest.roles) != roles:
        return None
    start = dict(zip(roles, np.cumsum([0] + [len(limb_points[r]) for r in roles]).tolist()))
    row_of = np.empty(len(nearest.points), dtype=np.int64)
    for c, role in enumerate(nearest.roles):
        rows = np.flatnonzero(nearest.chain == c)
        block = np.asarray(limb_points[role], dtype=np.float64)
        if block.shape != (len(rows), 3) or not np.array_equal(block, nearest.points[rows]):
            return None
        row_of[rows] = start[role] + np.arange(len(rows))
    return row_of
