"""The skinning bench's contact sheet: a strong motion (the CMU pirouette) on three bodies, the
artist's weights against lazyrig's on the same fitted skeleton, rendered by Blender from the FBX.

For each body: lazyrig fits the motion's skeleton and skins it (the default ATTACH); the
artist's weights are carried onto that skeleton (each artist joint counts for the fitted joint
of its body segment nearest to it), so the two FBX files differ in their weights alone. Blender
imports both (its own FBX importer) and renders SHEET_TIMES of the clip with the workbench
engine (`bench/blender_sheet.py`); rows: artist, lazyrig per body; columns: the times.
"""
from __future__ import annotations

import json
import subprocess
import tempfile
from pathlib import Path

import numpy as np
from scipy.spatial import cKDTree

SHEET_MOTION = ("cmu_pirouette.asf", "cmu_pirouette.amc")
SHEET_TIMES = (0.2, 0.4, 0.6, 0.8)  # shares of the clip's length
SHEET_SIZE = 256  # pixels per rendered cell


def artist_on_fit(prepared, fit, gt, gt_skin, obj_verts, fit_keys: dict, labels):
    """SkinWeights of the input vertices with the artist's weights moved onto the fitted
    skeleton: every artist joint to the nearest fitted joint of its body segment."""
    from lazyrig.skin.metrics import joint_segments
    from lazyrig.skin.weights import SkinWeights, as_sparse, top_weights

    seg_gt = joint_segments(gt.parents, gt.keys)
    seg_fit = joint_segments(fit.parents, fit_keys)
    fit_pos = prepared.frame.to_input(fit.positions)
    target = np.zeros(len(gt.parents), dtype=np.int64)
    for j in range(len(gt.parents)):
        same = np.flatnonzero(seg_fit == seg_gt[j])
        cand = same if len(same) else np.arange(len(fit_pos))
        target[j] = cand[np.argmin(np.linalg.norm(fit_pos[cand] - gt.positions[j], axis=1))]
    rows = cKDTree(obj_verts).query(prepared.input_vertices)[1]
    j, w = gt_skin[0][rows], gt_skin[1][rows]
    tj, tw = top_weights(as_sparse(target[j], w, len(fit.parents)), None, target[j[:, 0]])
    return SkinWeights(joints=tj, weights=tw, labels=labels)


def body_rigs(folder: Path, shared: Path, canon: dict, out: Path, load_gt, read_obj) -> tuple[Path, Path]:
    """(artist FBX, lazyrig FBX) of one body with the pirouette."""
    from lazyrig.fit.match import fit_skeleton
    from lazyrig.formats.fbx_write import save_fbx
    from lazyrig.formats.motion_io import read_motion
    from lazyrig.mesh.prepare import prepare_cached
    from lazyrig.pipeline.assemble import build_rigged_mesh
    from lazyrig.skin.attach import skin_prepared
    from lazyrig.skin.metrics import Skeleton

    loaded = read_motion(shared / "motions" / SHEET_MOTION[0], shared / "motions" / SHEET_MOTION[1])
    prepared = prepare_cached(folder / "mesh.obj")
    fit = fit_skeleton(prepared, loaded.motion.skeleton, loaded.motion, loaded.path)
    ours = skin_prepared(prepared, fit.positions, fit.parents, fit.roles)
    gt, gt_skin, _ = load_gt(folder, canon)
    keys = Skeleton.from_names(list(fit.names), fit.parents, fit.positions, canon["motions"]["cmu_pirouette"]).keys
    artist = artist_on_fit(prepared, fit, gt, gt_skin, read_obj(folder / "mesh.obj")[0], keys, ours.labels)
    paths = []
    for name, skin in (("artist", artist), ("lazyrig", ours)):
        path = out / f"{folder.name}_{name}.fbx"
        save_fbx(build_rigged_mesh(prepared, loaded, fit, skin, source_checked=True), str(path))
        paths.append(path)
    return paths[0], paths[1]


def read_bmp(path: Path) -> np.ndarray:
    """(H, W, 3) uint8 of an uncompressed 24-bit BMP (as Blender writes it: rows bottom-up, BGR)."""
    data = path.read_bytes()
    offset, width, height = (int.from_bytes(data[a:a + 4], "little", signed=True) for a in (10, 18, 22))
    stride = (width * 3 + 3) // 4 * 4
    rows = np.frombuffer(data, dtype=np.uint8, count=stride * abs(height), offset=offset).reshape(abs(height), stride)
    img = rows[:, : width * 3].reshape(abs(height), width, 3)[:, :, ::-1]
    return img[::-1] if height > 0 else img


def render_sheet(bodies: list[Path], shared: Path, canon: dict, png: Path, load_gt, read_obj) -> str:
    """Write the contact sheet PNG; its one-line caption."""
    from lazyrig.report.render import encode_png

    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        jobs, grid = [], []
        for folder in bodies:
            for rig in body_rigs(folder, shared, canon, tmp, load_gt, read_obj):
                outs = [str(tmp / f"{rig.stem}_{k}.bmp") for k in range(len(SHEET_TIMES))]
                jobs.append({"fbx": str(rig), "shares": list(SHEET_TIMES), "out": outs})
                grid.append(outs)
        (tmp / "jobs.json").write_text(json.dumps({"size": SHEET_SIZE, "jobs": jobs}))
        run = subprocess.run(["blender", "-b", "--factory-startup", "--python-exit-code", "1", "--python",
                              str(Path(__file__).with_name("blender_sheet.py")), "--", str(tmp / "jobs.json")],
                             capture_output=True, text=True)
        if run.returncode != 0:
            raise SystemExit(f"blender sheet render failed:\n{run.stdout[-3000:]}\n{run.stderr[-3000:]}")
        sheet = np.concatenate([np.concatenate([read_bmp(Path(p)) for p in row], axis=1) for row in grid])
    png.parent.mkdir(parents=True, exist_ok=True)
    png.write_bytes(encode_png(sheet))
    return (f"contact sheet: {png} (Blender workbench; CMU pirouette at {', '.join(f'{s:g}' for s in SHEET_TIMES)} of the clip; "
            f"rows: artist, lazyrig for {', '.join(b.name for b in bodies)})")
