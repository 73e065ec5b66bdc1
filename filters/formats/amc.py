"""AMC motion frames on an ASF skeleton (see :mod:`.asf` for the conventions), and the ASF/AMC
readers that give a Motion."""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from lazyrig.errors import InputError
from lazyrig.formats.decimals import plain_decimals
from lazyrig.formats.asf import CMU_FRAME_TIME, AsfBone, AsfSkeleton, fixed_axes_matrix, parse_asf, parse_number
from lazyrig.formats.text import decode_motion_text, read_motion_bytes, read_motion_text
from lazyrig.model.skeleton import Motion
from lazyrig.rotations import AXES, BLAS_ROWS, conjugated, elementary_matrix


@dataclass(frozen=True)
class AmcFrames:
    """AMC values per bone: ``values[name]`` is (F, n_dof) in the ASF's dof (or root order)."""

    n_frames: int
    values: dict[str, np.ndarray]
    in_degrees: bool


def parse_amc(text: str, asf: AsfSkeleton, path: str | None = None) -> AmcFrames:
    """Parse AMC text against its ASF skeleton, checking names and value counts per line."""
    expected = {name: len(b.dof) for name, b in asf.bones.items()}
    expected["root"] = len(asf.root_order)
    raw_lines = text.splitlines()
    fast = _regular_amc(raw_lines, expected, asf.angle_in_degrees, path)
    if fast is not None:
        return fast
    lines = _AmcLines(asf.angle_in_degrees)
    for i, raw in enumerate(raw_lines, start=1):
        toks = raw.split("#", 1)[0].split()
        if toks:
            lines.add(toks, i, expected, path)
    if not lines.any_line:
        raise InputError(path, "empty file", 1)
    if lines.frame < 0:
        raise InputError(path, "no frames (expected a frame number line)", 1)
    n_frames = lines.frame + 1
    values = {name: _bone_values(lines, name, n, n_frames, path) for name, n in expected.items()}
    return AmcFrames(n_frames=n_frames, values=values, in_degrees=lines.in_degrees)


def _is_frame_line(raw: str) -> bool:
    """A frame number line (one unsigned integer), as `_AmcLines.add` tells them."""
    toks = raw.split("#", 1)[0].split()
    return len(toks) == 1 and toks[0].isascii() and toks[0].isdigit()


def _regular_amc(raw_lines: list[str], expected: dict[str, int], in_degrees: bool, path: str | None) -> AmcFrames | None:
    """`parse_amc`'s result for the common layout, read a bone at a time: after the header,
    every frame is its number and then the same bone lines in the same order, each ``name`` and
    its values, no comments, keywords or blank lines among them. None for anything else, which
    the line-by-line reading then takes (and names what is wrong); the header goes through it."""
    first = next((k for k, raw in enumerate(raw_lines) if _is_frame_line(raw)), None)
    if first is None:
        return None
    header = _AmcLines(in_degrees)
    for i, raw in enumerate(raw_lines[:first], start=1):
        toks = raw.split("#", 1)[0].split()
        if toks:
            header.add(toks, i, expected, path)
    section = raw_lines[first:]
    while section and not section[-1].strip():
        section.pop()
    joined = "\n".join(section)
    period = next((k for k in range(1, len(section)) if _is_frame_line(section[k])), len(section))
    if "#" in joined or ":" in joined or len(section) % period or not all(map(_is_frame_line, section[::period])):
        return None
    names = [(section[o].split(None, 1) or [""])[0] for o in range(1, period)]
    if len(set(names)) != len(names) or any(name not in expected for name in names):
        return None
    n_frames = len(section) // period
    values = _bone_columns([section[o::period] for o in range(1, period)], names, expected)
    if values is None:
        return None
    values = {name: values[name] if name in values else np.zeros((n_frames, n)) for name, n in expected.items()}
    return AmcFrames(n_frames=n_frames, values=values, in_degrees=header.in_degrees)


def _bone_columns(columns: list[list[str]], names: list[str], expected: dict[str, int]) -> dict | None:
    """{name: (F, n) values} of every bone's lines (`_bone_column`), their numbers read in one
    `plain_decimals` pass when all are plain decimals (else bone by bone); None as `_bone_column`."""
    bodies = [_column_body(column, name, expected[name]) for column, name in zip(columns, names)]
    if any(body is None for body in bodies):
        return None
    fast = plain_decimals("".join(bodies).encode("ascii"), lines=True)
    if fast is None:
        values = {name: _bone_column(column, name, expected[name]) for column, name in zip(columns, names)}
        return None if any(v is None for v in values.values()) else values
    flat, counts = fast
    want = np.repeat([expected[name] for name in names], [len(column) for column in columns])
    if not np.array_equal(counts[1:], want) or not np.isfinite(flat).all():
        return None
    sizes = [len(column) * expected[name] for column, name in zip(columns, names)]
    parts = np.split(flat, np.cumsum(sizes)[:-1])
    return {name: part.reshape(len(column), -1) for name, column, part in zip(names, columns, parts)}


def _column_body(column: list[str], name: str, n: int) -> str | None:
    """One bone's lines without the name, each after a line break; None unless every line
    starts with the name and a space (ASCII, n > 0)."""
    joined, start = "\n" + "\n".join(column), "\n" + name + " "
    if n == 0 or joined.count(start) != len(column) or not joined.isascii():
        return None  # a line that does not start with the name and a space ("\n" only starts lines)
    return joined.replace(start, "\n")


def _bone_column(column: list[str], name: str, n: int) -> np.ndarray | None:
    """(F, n) values of one bone's lines (one a frame, each ``name v1 .. vn``), the bits the
    line-by-line reading gives (float()'s); None when a line is not exactly that."""
    body = _column_body(column, name, n)
    if body is None:
        return None
    fast = plain_decimals(body.encode("ascii"), lines=True)
    if fast is not None:
        values, counts = fast
        ok = bool(np.all(counts[1:] == n))
    else:
        ok = all(len(line.split()) == n for line in body.split("\n")[1:])
        try:
            values = np.array(body.split(), dtype=np.float64) if ok else None
        except ValueError:
            return None
    if not ok or not np.isfinite(values).all():
        return None
    return values.reshape(len(column), n)


@dataclass
class _AmcLines:
    """The AMC's bone lines gathered per bone: value tokens, frame of each, line of each."""

    in_degrees: bool
    tokens: dict[str, list[list[str]]] = field(default_factory=dict)
    rows: dict[str, list[int]] = field(default_factory=dict)
    lines_of: dict[str, list[int]] = field(default_factory=dict)
    frame: int = -1
    seen_in_frame: set[str] = field(default_factory=set)
    any_line: bool = False

    def add(self, toks: list[str], i: int, expected: dict[str, int], path: str | None) -> None:
        """Take one non-empty line: a ':' keyword, a frame number, or a bone's values."""
        self.any_line = True
        if toks[0].startswith(":"):
            key = toks[0].upper()
            if key == ":DEGREES":
                self.in_degrees = True
            elif key == ":RADIANS":
                self.in_degrees = False
            return
        if len(toks) == 1 and toks[0].isascii() and toks[0].isdigit():
            self.frame += 1
            self.seen_in_frame = set()
            return
        name = toks[0]
        if self.frame < 0:
            raise InputError(path, f"bone line {name!r} before the first frame number", i)
        if name not in expected:
            raise InputError(path, f"unknown bone {name!r} (not in the ASF)", i)
        if name in self.seen_in_frame:
            raise InputError(path, f"bone {name!r} appears twice in frame {self.frame + 1}", i)
        if len(toks) - 1 != expected[name]:
            raise InputError(path, f"{name!r} has {len(toks) - 1} values, the ASF gives it {expected[name]} dof", i)
        self.seen_in_frame.add(name)
        self.tokens.setdefault(name, []).append(toks[1:])
        self.rows.setdefault(name, []).append(self.frame)
        self.lines_of.setdefault(name, []).append(i)


def _bone_values(lines: _AmcLines, name: str, n: int, n_frames: int, path: str | None) -> np.ndarray:
    """(F, n) values of one bone, zero in frames that leave it out; finite numbers checked."""
    arr = np.zeros((n_frames, n))
    if name in lines.tokens and n:
        tokens, lines_of = lines.tokens[name], lines.lines_of[name]
        try:
            data = np.array(tokens, dtype=np.float64)
        except ValueError:
            for toks, line in zip(tokens, lines_of):
                for t in toks:
                    parse_number(t, f"value of {name!r}", path, line)
            raise InputError(path, f"non-numeric value for {name!r}", lines_of[0]) from None
        bad = ~np.isfinite(data)
        if bad.any():
            r = int(np.argwhere(bad)[0][0])
            raise InputError(path, f"{name!r}: {tokens[r][int(np.argwhere(bad)[0][1])]!r} is not a "
                                   "finite number", lines_of[r])
        arr[np.array(lines.rows[name])] = data
    return arr


def _dof_matrix(values_deg: np.ndarray, axes: list[str]) -> np.ndarray:
    """Rotation of angles about fixed axes applied in the listed order (first applied first):
    `fixed_axes_matrix` entry by entry, the axes a bone does not turn about at angle 0 (exact
    identities); a repeated axis by one product per turn."""
    if len(set(axes)) == len(axes):
        angles = np.zeros((len(values_deg), len(AXES)))
        angles[:, : len(axes)] = values_deg
        return fixed_axes_matrix(angles, "".join(axes) + "".join(a for a in AXES if a not in axes))
    m = np.broadcast_to(np.eye(3), values_deg.shape[:1] + (3, 3)).copy()
    for k, axis in enumerate(axes):
        m = elementary_matrix(axis, values_deg[:, k]) @ m
    return m


def _bone_rotations(asf: AsfSkeleton, amc: AmcFrames, scale: float, rotations: np.ndarray) -> None:
    """rotations[:, j] = C_b M_b C_b^T of every bone b with dof (joint j), the bones turning about
    the same axes in the same order together: one `fixed_axes_matrix` call for their M (and one
    per axis order for their C), one stacked product for their conjugations. Elementwise, and per
    bone the product `conjugated` makes (its (F, 9) x (9, 9) BLAS product, BLAS_ROWS frames at a
    time): the bits of one bone at a time."""
    joints = [(j, asf.bones[b]) for j, b in enumerate(asf.joint_bone) if b is not None and asf.bones[b].dof]
    c = {}
    for axis_order in {bone.axis_order for _, bone in joints}:
        same = [j for j, bone in joints if bone.axis_order == axis_order]
        c.update(zip(same, fixed_axes_matrix(np.array([asf.bones[asf.joint_bone[j]].axis_deg for j in same]), axis_order)))
    groups: dict[tuple[str, ...], list[tuple[int, AsfBone]]] = {}
    for j, bone in joints:
        groups.setdefault(tuple(d[1].upper() for d in bone.dof), []).append((j, bone))
    n_frames = amc.n_frames
    for axes, members in groups.items():
        if len(set(axes)) != len(axes):  # a repeated axis (no ASF gives one): one bone at a time
            for j, bone in members:
                rotations[:, j] = conjugated(c[j], _dof_matrix(amc.values[bone.name] * scale, list(axes)))
            continue
        angles = np.zeros((n_frames, len(members), len(AXES)))
        for k, (_, bone) in enumerate(members):
            angles[:, k, : len(axes)] = amc.values[bone.name] * scale
        m = fixed_axes_matrix(angles, "".join(axes) + "".join(a for a in AXES if a not in axes)).reshape(n_frames, -1, 9)
        kron = np.array([np.kron(c[j], c[j]) for j, _ in members])  # (k, 9, 9), as `conjugated` makes it
        out = np.empty((len(members), n_frames, 9))
        for s in range(0, n_frames, BLAS_ROWS):
            np.matmul(m[s : s + BLAS_ROWS].transpose(1, 0, 2), kron.transpose(0, 2, 1), out=out[:, s : s + BLAS_ROWS])
        rotations[:, [j for j, _ in members]] = out.transpose(1, 0, 2).reshape(n_frames, -1, 3, 3)


def asf_motion(asf: AsfSkeleton, amc: AmcFrames | None = None, frame_time: float = CMU_FRAME_TIME) -> Motion:
    """Motion of an ASF skeleton driven by AMC frames (one rest frame when `amc` is None)."""
    sk = asf.skeleton
    n_frames = 1 if amc is None else amc.n_frames
    rotations = np.broadcast_to(np.eye(3), (n_frames, sk.n_joints, 3, 3)).copy()
    root_translation = np.broadcast_to(asf.root_position, (n_frames, 3)).copy()
    orient = fixed_axes_matrix(asf.root_orientation_deg, asf.root_axis)
    rotations[:, 0] = orient
    if amc is not None:
        scale = 1.0 if amc.in_degrees else 180.0 / np.pi
        root_vals = amc.values["root"]
        rot_axes, rot_cols = [], []
        for col, tok in enumerate(asf.root_order):
            if tok.startswith("T"):
                root_translation[:, "XYZ".index(tok[1])] += root_vals[:, col]
            else:
                rot_axes.append(tok[1])
                rot_cols.append(col)
        if rot_axes:
            rotations[:, 0] = orient @ _dof_matrix(root_vals[:, rot_cols] * scale, rot_axes)
        _bone_rotations(asf, amc, scale, rotations)
    return Motion(skeleton=sk, frame_time=frame_time, root_translation=root_translation, rotations=rotations)


def parse_asf_data(data: bytes, path: str, warnings: list[str] | None = None, amc: str | Path | None = None) -> Motion:
    """An ASF file's bytes and, when given, the AMC file beside it to a Motion (one rest frame
    without AMC): the motion registry's ASF reader. ASF/AMC readings give no warnings."""
    skeleton = parse_asf(decode_motion_text(data), path)
    frames = None
    if amc is not None:
        amc_p = Path(amc)
        if amc_p.suffix.lower() != ".amc":
            raise InputError(str(amc_p), f"expected an .amc motion file, got {amc_p.suffix or '(no extension)'!r}")
        frames = parse_amc(decode_motion_text(read_motion_bytes(amc_p)), skeleton, str(amc_p))
    return asf_motion(skeleton, frames)


def read_asf(path: str | Path) -> Motion:
    """Read an ASF skeleton as a one-frame rest Motion."""
    return asf_motion(parse_asf(read_motion_text(path), str(path)))


def read_asf_amc(asf_path: str | Path, amc_path: str | Path | None = None,
                 frame_time: float = CMU_FRAME_TIME) -> Motion:
    """Read an ASF skeleton and, when given, its AMC motion (else one rest frame)."""
    asf = parse_asf(read_motion_text(asf_path), str(asf_path))
    if amc_path is None:
        return asf_motion(asf, None, frame_time)
    amc = parse_amc(read_motion_text(amc_path), asf, str(amc_path))
    return asf_motion(asf, amc, frame_time)
