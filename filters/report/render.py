"""A small pure-numpy renderer: z-buffered flat-shaded triangles, orthographic front and side
views side by side, polylines and dots drawn on top, written as an RGB PNG with zlib.

Front view: the viewer faces the character, so the character's left is on the image's right.
Side view: seen from the character's right side, its front is on the image's right.
"""
from __future__ import annotations

import struct
import zlib
from typing import Sequence

import numpy as np

from lazyrig.atomic import write_bytes_atomic

BACKGROUND = (250, 250, 250)
MESH_RGB = np.array([190.0, 196.0, 205.0])
POINT_RADIUS = 3  # pixels of a dot


def encode_png(image: np.ndarray) -> bytes:
    """Encode an (H, W, 3) uint8 image as PNG (filter 0 on every row, zlib level 6)."""
    img = np.ascontiguousarray(image, dtype=np.uint8)
    h, w, _ = img.shape
    raw = np.concatenate([np.zeros((h, 1), np.uint8), img.reshape(h, w * 3)], axis=1).tobytes()

    def chunk(tag: bytes, data: bytes) -> bytes:
        return struct.pack(">I", len(data)) + tag + data + struct.pack(">I", zlib.crc32(tag + data) & 0xFFFFFFFF)

    header = struct.pack(">IIBBBBB", w, h, 8, 2, 0, 0, 0)
    return b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", header) + chunk(b"IDAT", zlib.compress(raw, 6)) + chunk(b"IEND", b"")


def _rasterize(xy: np.ndarray, depth: np.ndarray, faces: np.ndarray, shade: np.ndarray, size: tuple[int, int]) -> np.ndarray:
    """Z-buffer triangles given pixel coordinates (V, 2), per-vertex depth (larger = nearer)."""
    h, w = size
    img = np.empty((h, w, 3), dtype=np.float64)
    img[:] = BACKGROUND
    tri = xy[faces]  # (F, 3, 2)
    lo = np.floor(tri.min(axis=1)).astype(np.int64)
    hi = np.ceil(tri.max(axis=1)).astype(np.int64)
    lo = np.clip(lo, 0, [w - 1, h - 1])
    hi = np.clip(hi, 0, [w - 1, h - 1])
    nx = hi[:, 0] - lo[:, 0] + 1
    ny = hi[:, 1] - lo[:, 1] + 1
    count = nx * ny
    keep = count <= 4096  # a triangle larger than that is far outside any sane view: skip
    fid = np.repeat(np.flatnonzero(keep), count[keep])
    if fid.size == 0:
        return img.astype(np.uint8)
    start = np.cumsum(count[keep]) - count[keep]
    local = np.arange(fid.size) - np.repeat(start, count[keep])
    px = lo[fid, 0] + local % nx[fid] + 0.5
    py = lo[fid, 1] + local // nx[fid] + 0.5
    a, b, c = tri[fid, 0], tri[fid, 1], tri[fid, 2]
    den = (b[:, 1] - c[:, 1]) * (a[:, 0] - c[:, 0]) + (c[:, 0] - b[:, 0]) * (a[:, 1] - c[:, 1])
    den = np.where(np.abs(den) < 1e-12, np.nan, den)
    l1 = ((b[:, 1] - c[:, 1]) * (px - c[:, 0]) + (c[:, 0] - b[:, 0]) * (py - c[:, 1])) / den
    l2 = ((c[:, 1] - a[:, 1]) * (px - c[:, 0]) + (a[:, 0] - c[:, 0]) * (py - c[:, 1])) / den
    l3 = 1.0 - l1 - l2
    inside = (l1 >= -1e-9) & (l2 >= -1e-9) & (l3 >= -1e-9)
    fz = depth[faces]
    z = l1 * fz[fid, 0] + l2 * fz[fid, 1] + l3 * fz[fid, 2]
    pix = (py.astype(np.int64)) * w + px.astype(np.int64)
    pix, z, fid = pix[inside], z[inside], fid[inside]
    order = np.lexsort((-z, pix))
    pix, fid = pix[order], fid[order]
    first = np.ones(pix.size, dtype=bool)
    first[1:] = pix[1:] != pix[:-1]
    flat = img.reshape(-1, 3)
    flat[pix[first]] = MESH_RGB[None, :] * shade[fid[first], None]
    return img.astype(np.uint8)


def _stamp(img: np.ndarray, pts: np.ndarray, rgb, radius: int) -> None:
    h, w, _ = img.shape
    if len(pts) == 0:
        return
    offs = np.arange(-radius, radius + 1)
    dx, dy = np.meshgrid(offs, offs)
    disk = dx * dx + dy * dy <= radius * radius + radius
    dx, dy = dx[disk], dy[disk]
    x = (np.round(pts[:, 0]).astype(np.int64)[:, None] + dx[None, :]).ravel()
    y = (np.round(pts[:, 1]).astype(np.int64)[:, None] + dy[None, :]).ravel()
    ok = (x >= 0) & (x < w) & (y >= 0) & (y < h)
    img[y[ok], x[ok]] = np.asarray(rgb, dtype=np.uint8)


def _polyline_pixels(p: np.ndarray) -> np.ndarray:
    if len(p) < 2:
        return p
    seg = np.diff(p, axis=0)
    n = np.maximum(np.ceil(np.linalg.norm(seg, axis=1) * 2).astype(np.int64), 1)
    t = np.concatenate([np.arange(k) / k for k in n])
    idx = np.repeat(np.arange(len(seg)), n)
    return np.vstack([p[idx] + seg[idx] * t[:, None], p[-1:]])


def render_views(
    vertices: np.ndarray,
    faces: np.ndarray,
    polylines: Sequence[tuple[np.ndarray, tuple[int, int, int]]] = (),
    points: Sequence[tuple] = (),
    path: str | None = None,
    up=(0.0, 1.0, 0.0),
    front=(0.0, 0.0, 1.0),
    size: int = 512,
) -> np.ndarray:
    """Draw front and side views of a mesh with polylines and dots; write a PNG if `path`.

    `up`/`front` are the body's axes in the coordinates of `vertices`; polylines and points
    are (points (n, 3), rgb) pairs in the same coordinates, points optionally with a dot radius in
    pixels as a third item (default POINT_RADIUS). Returns the (size, 2*size, 3) image."""
    v = np.asarray(vertices, dtype=np.float64)
    f = np.asarray(faces, dtype=np.int64)
    up = np.asarray(up, dtype=np.float64)
    up = up / np.linalg.norm(up)
    front = np.asarray(front, dtype=np.float64)
    front = front - up * (front @ up)
    front = front / np.linalg.norm(front)
    left = np.cross(up, front)
    basis = np.stack([left, up, front])  # working axes
    w = v @ basis.T
    lo, hi = w.min(axis=0), w.max(axis=0)
    extent = float(max(hi[0] - lo[0], hi[1] - lo[1], hi[2] - lo[2])) or 1.0
    scale = 0.92 * size / extent
    center = 0.5 * (lo + hi)
    normals = np.cross(w[f[:, 1]] - w[f[:, 0]], w[f[:, 2]] - w[f[:, 0]])
    normals /= np.maximum(np.linalg.norm(normals, axis=1, keepdims=True), 1e-30)
    views = []
    # (image-x axis index, sign, depth axis index, depth sign, view direction towards viewer)
    for hx, sx, dz, sz in ((0, 1.0, 2, 1.0), (2, 1.0, 0, -1.0)):
        toward = np.zeros(3)
        toward[dz] = sz
        light = toward * 0.8 + np.array([0.0, 0.5, 0.0]) + np.eye(3)[hx] * 0.3 * sx
        light /= np.linalg.norm(light)
        shade = 0.35 + 0.65 * np.abs(normals @ light)

        def project(p: np.ndarray) -> np.ndarray:
            p = np.asarray(p, dtype=np.float64).reshape(-1, 3) @ basis.T
            x = (p[:, hx] - center[hx]) * sx * scale + size / 2
            y = size / 2 - (p[:, 1] - center[1]) * scale
            return np.stack([x, y], axis=1)

        img = _rasterize(project(v), w[:, dz] * sz, f, shade, (size, size))
        for pts, rgb in polylines:
            _stamp(img, _polyline_pixels(project(pts)), rgb, 1)
        for pts, rgb, *radius in points:
            _stamp(img, project(pts), rgb, radius[0] if radius else POINT_RADIUS)
        views.append(img)
    image = np.concatenate(views, axis=1)
    if path is not None:
        write_bytes_atomic(path, encode_png(image))
    return image
