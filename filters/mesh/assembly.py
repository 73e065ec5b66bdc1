"""Chains from the tracked and re-cut sections: root on the spine at the height of the surface
centroid (the seed's "end nearest the vertex centroid"), clamped to 2-6 % of height above the
crotch; neck junction on the spine at the mean height of the two shoulders ("neck where the
arms join"); spine root->neck, head neck->top, each arm neck->shoulder->...->hand tip, each leg
root->hip->...->ankle->toe. Gaps longer than 1.5 % of height are filled with synthetic
candidates so every chain is sampled about every 1 %."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from lazyrig.mesh.march import pca_dir
from lazyrig.mesh.recut import Mesh
from lazyrig.mesh.slicing import slice_planes
from lazyrig.mesh.thresholds import MESH_THRESHOLDS as TOL
from lazyrig.mesh.torso import Family0, central_point_at, trunk_centres
from lazyrig.mesh.vec import average, norm, norm_rows


@dataclass
class Built:
    """The candidate skeleton as built here (prepare wraps it into a CandidateSkeleton)."""

    positions: np.ndarray
    parents: np.ndarray
    radius: np.ndarray
    contour_ids: np.ndarray
    chains: list  # (role, side, ids)
    pose: str
    arm_angles_deg: tuple
    arm_family: int
    landmarks: dict
    extra_limbs: tuple = ()  # lazyrig.model.prepared.ExtraLimb, ... (lazyrig.mesh.extra_limbs)
    nearest: object = None  # lazyrig.mesh.nearest.NearestCandidates of the chains (the mirror plane reads it)


class ChainBuilder:
    """Candidates appended one by one (position, parent, radius, contour), parents first."""

    def __init__(self) -> None:
        """Empty: no candidates yet."""
        self.positions: list = []
        self.parents: list = []
        self.radius: list = []
        self.cids: list = []

    def add(self, p, parent, r=0.0, cid=-1) -> int:
        """Append one candidate; returns its id."""
        self.positions.append(np.asarray(p, dtype=np.float64))
        self.parents.append(parent)
        self.radius.append(float(r))
        self.cids.append(int(cid))
        return len(self.positions) - 1

    def extend(self, ids: list, p, r=0.0, cid=-1) -> None:
        """Append p to the chain, first filling gaps longer than 1.5 steps with synthetic
        candidates every limb_step (so every chain is sampled about every 1 % of height)."""
        a = self.positions[ids[-1]]
        gap = norm(np.asarray(p) - a)  # np.linalg.norm's bits (a dot product), without its overhead
        n_fill = int(np.floor(gap / TOL.limb_step + 1e-9)) - 1 if gap > TOL.fill_gap_steps * TOL.limb_step else 0
        for k in range(1, n_fill + 1):
            ids.append(self.add(a + (np.asarray(p) - a) * (k / (n_fill + 1)), ids[-1]))
        ids.append(self.add(p, ids[-1], r, cid))


def hip_point(cuts: list, crotch_y: float, root_y: float) -> np.ndarray | None:
    """Continue the thigh axis up to the root's height. The axis is fitted to the thigh
    sections 3-15 % of height below the crotch, away from the flesh of the groin."""
    pts = np.array([c.centroid for c in cuts])
    band = pts[(pts[:, 1] < crotch_y - TOL.thigh_band_top) & (pts[:, 1] > crotch_y - TOL.thigh_band_bottom)]
    if len(band) < 4:
        band = pts[: max(TOL.axis_head_min, min(TOL.axis_head_max, len(pts)))]
    if len(band) < 2:
        return None
    d = pca_dir(band)
    if d[1] < 0:
        d = -d
    if d[1] < TOL.thigh_min_vertical:
        return None
    c = band.mean(axis=0)
    return c + (root_y - c[1]) / d[1] * d


def horizontal_reach(centres: np.ndarray, point: np.ndarray) -> np.ndarray:
    """(F,) each centre's distance from `point` across up (x and z): norm_rows((centres -
    point)[:, [0, 2]])'s very steps, sqrt(dx * dx + dz * dz), without gathering the two columns."""
    dx = centres[:, 0] - point[0]
    dz = centres[:, 2] - point[2]
    dx *= dx
    dz *= dz
    dx += dz
    return np.sqrt(dx, out=dx)


def foot_points(mesh: Mesh, ankle: np.ndarray, other_ankle: np.ndarray, reaches: tuple | None = None) -> list[np.ndarray]:
    """Centres of the foot, cut front to back below the ankle (synthetic candidates); `reaches`:
    horizontal_reach of the face centres from `ankle` and from `other_ankle`, when the caller
    has them (the two legs ask for the same two arrays, swapped)."""
    v, f = mesh.v, mesh.f
    fc = mesh.centres if mesh.centres is not None else v[f].mean(axis=1)
    reach, other = reaches if reaches is not None else (horizontal_reach(fc, ankle), horizontal_reach(fc, other_ankle))
    mine = reach < other
    sel = np.flatnonzero(mine & (fc[:, 1] < ankle[1]) & (reach < TOL.foot_max_reach))
    if sel.size == 0:
        return []
    z = v[f[sel]].reshape(-1, 3)[:, 2]
    z_toe = float(z.max())
    if z_toe - ankle[2] < TOL.foot_min_length:
        return []
    offs = np.arange(ankle[2] + TOL.foot_start, z_toe - TOL.foot_end_margin, TOL.limb_step)
    if offs.size == 0:
        return []
    seg = slice_planes(v, f, np.array([0.0, 0.0, 1.0]), offs, face_subset=sel)
    pts = []
    for k in range(len(offs)):
        m = seg.plane == k
        if not m.any():
            continue
        ln = norm_rows(seg.p1[m] - seg.p0[m])  # np.linalg.norm(axis=1)'s and np.average's bits, without their overhead
        if ln.sum() <= 0:
            continue
        pts.append(average(0.5 * (seg.p0[m] + seg.p1[m]), ln, axis=0))
    return pts


@dataclass(frozen=True)
class BodyHeights:
    """Heights of the body's landmarks along the spine (working frame)."""

    crotch_y: float
    root_y: float
    neck_y: float
    surface_centroid_y: float


def _trunk(b: ChainBuilder, fam: Family0, h: BodyHeights, top_y: float, half_width: float) -> tuple[int, int, list]:
    """Root, spine (root -> neck) and head (neck -> top) chains: (root id, neck id, chains);
    the loops' centres within `half_width` of the mid-plane (`trunk_centres`)."""
    L = fam.loops
    centres = trunk_centres(fam, half_width)
    root_id = b.add(central_point_at(fam, h.root_y, centres), -1)
    spine_ids = [root_id]
    at = {c: i for i, c in enumerate(fam.central)}
    for c in [c for c in fam.central[::2] if h.root_y + TOL.spine_margin < L.offset[c] < h.neck_y - TOL.spine_margin]:
        b.extend(spine_ids, centres[at[c]], L.radius[c], c)
    b.extend(spine_ids, central_point_at(fam, h.neck_y, centres))
    neck_id = spine_ids[-1]
    head_ids = [neck_id]
    for c in [c for c in fam.central[::2] if L.offset[c] > h.neck_y + TOL.spine_margin]:
        b.extend(head_ids, centres[at[c]], L.radius[c], c)
    top = b.positions[head_ids[-1]].copy()
    top[1] = top_y
    if top[1] - b.positions[head_ids[-1]][1] > TOL.min_extension:
        b.extend(head_ids, top)
    return root_id, neck_id, [("spine", 0, spine_ids), ("head", 0, head_ids)]


def _arm_chains(b: ChainBuilder, neck_id: int, arms: dict, shoulders: dict) -> list:
    """Each arm: neck junction -> shoulder -> its sections to the hand tip."""
    chains = []
    for side, role in ((1, "left_arm"), (-1, "right_arm")):
        cuts, _ = arms[side]
        ids = [neck_id]
        if np.linalg.norm(shoulders[side] - cuts[0].centroid) > TOL.min_extension:
            b.extend(ids, shoulders[side])
        for c in cuts:
            b.extend(ids, c.centroid, c.radius, c.contour)
        chains.append((role, side, ids))
    return chains


def _leg_chains(b: ChainBuilder, mesh: Mesh, root_id: int, legs: dict, h: BodyHeights) -> list:
    """Each leg: root -> hip -> its sections to the ankle -> the foot's front-to-back centres."""
    chains = []
    ankles = {s: legs[s][0][-1].centroid for s in (1, -1)}
    fc = mesh.centres if mesh.centres is not None else mesh.v[mesh.f].mean(axis=1)
    reach = {s: horizontal_reach(fc, ankles[s]) for s in (1, -1)}  # each ankle's, once for both legs
    for side, role in ((1, "left_leg"), (-1, "right_leg")):
        cuts, pd = legs[side]
        ids = [root_id]
        hip = hip_point(cuts, h.crotch_y, h.root_y)
        if hip is not None:
            b.extend(ids, hip)
        for c in cuts:
            b.extend(ids, c.centroid, c.radius, c.contour)
        for p in foot_points(mesh, ankles[side], ankles[-side], (reach[side], reach[-side])):
            b.extend(ids, p)
        chains.append((role, side, ids))
    return chains


def assemble(mesh: Mesh, fam: Family0, arms: dict, legs: dict, shoulders: dict, h: BodyHeights) -> tuple[ChainBuilder, list]:
    """All candidates and chains, in the order spine, head, left/right arm, left/right leg."""
    b = ChainBuilder()
    mid_x = float(np.median(fam.loops.centroid[fam.central][:, 0]))
    half_width = min(abs(float(shoulders[s][0]) - mid_x) for s in (1, -1))
    root_id, neck_id, chains = _trunk(b, fam, h, float(mesh.v[:, 1].max()), half_width)
    chains += _arm_chains(b, neck_id, arms, shoulders)
    chains += _leg_chains(b, mesh, root_id, legs, h)
    return b, chains
