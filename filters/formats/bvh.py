"""BVH (Biovision Hierarchy) reader and writer.

Reading gives a :class:`lazyrig.model.skeleton.Motion` in the BVH convention
``world_j = world_parent @ T(t_j) @ R_j``:

* ``R_j`` is the product of the joint's rotation channels in the order they are listed
  (``CHANNELS 3 Zrotation Xrotation Yrotation`` gives ``Rz @ Rx @ Ry``), any order, degrees.
* Position channels **replace** the matching component of the joint's OFFSET (the channel
  value is the joint's local position, as Blender's and assimp's importers read the CMU
  files). So ``root_translation[f]`` is the root's world position and, when any non-root
  joint has position channels, ``Motion.translations`` holds every joint's local position per
  frame. A root without position channels stays at its OFFSET.
  One exception, decided per file: when *every* non-root position channel is ~0 (below 1e-3 of
  the mean bone offset) in every frame although those joints have non-zero offsets, the file
  stores displacements from the rest offset (MakeHuman's exporter does this, e.g. its
  ``tpose.bvh``); replacing would collapse those joints onto their parents, so the values are
  added to the OFFSET instead. The root's position channels are always absolute.
* Each ``End Site`` becomes an end-effector joint (identity rotation, no channels). All end
  sites are named after their parent by the seed's rule String_E = String_E + String_Parent:
  ``"EndSite_" + parent`` (e.g. ``EndSite_Head``); if that name is already taken (two end
  sites under one joint, or a real joint of that name) ``_2``, ``_3``, ... is appended in file
  order, so names are unique and the same file always gives the same names.

Lenient like Blender's importer where a file is readable: tabs, CRLF/CR line ends, blank
lines, a UTF-8 BOM, lower-case keywords and ``CHANNELS 0`` are read silently; these are read
with a warning (``FILE:LINE: ...`` strings appended to the `warnings` list the caller passes):

* a ``Frames:`` count that disagrees with the data: every frame line present is read;
* a name after ``End Site`` (``End Site Head_end``): ignored, end sites are named by the rule above;
* a joint name with spaces (``JOINT Bip01 Spine1``): the words are joined with ``_``.

Real damage is still an :class:`InputError` naming the file, the line and the defect: a frame
line with the wrong number of values (how many, expected how many), two numbers run together
(misaligned columns), a second ``HIERARCHY`` in the frame data (files glued together), a
non-number, a truncated hierarchy. Frame values are parsed in one numpy call.
"""
from __future__ import annotations

import re
from pathlib import Path

import numpy as np

from lazyrig.atomic import write_text_atomic
from lazyrig.formats.bvh_frames import parse_frames
from lazyrig.formats.decimals import plain_decimals
from lazyrig.formats.bvh_hierarchy import (POSITION_CHANNELS, Hierarchy, Tokens, end_site_names, is_count,
                                           parse_hierarchy)
from lazyrig.errors import InputError, OutputError
from lazyrig.formats.text import decode_motion_text, read_motion_text
from lazyrig.rotations import EULER_ORDERS, elementary_matrix, euler_entries, euler_to_matrix, matrix_to_euler
from lazyrig.model.skeleton import Motion, Skeleton

_FRAMES_RE = re.compile(r"^\s*Frames\s*:\s*(\S+)\s*$", re.IGNORECASE)
_FRAME_TIME_RE = re.compile(r"^\s*Frame\s+Time\s*:\s*(\S+)\s*$", re.IGNORECASE)
_NAME_FORBIDDEN = re.compile(r"[\s{}]")
_FRAME_TIME_LINE = re.compile(r"^[^\S\r\n]*frame[^\S\r\n]+time[^\S\r\n]*:[^\r\n]*", re.IGNORECASE | re.MULTILINE)
# The same line in ASCII bytes: a str pattern's [^\S\r\n] is every ASCII whitespace but CR and LF (str.isspace's
# tab, VT, FF, space and the separators 0x1c-0x1f); a bytes pattern's \s would leave the separators out.
_ASCII_BLANK = rb"[ \t\x0b\x0c\x1c-\x1f]"
_FRAME_TIME_ASCII = re.compile(rb"^" + _ASCII_BLANK + rb"*frame" + _ASCII_BLANK + rb"+time" + _ASCII_BLANK + rb"*:[^\r\n]*",
                               re.IGNORECASE | re.MULTILINE)
# Non-root position channels all below this fraction of the mean bone offset are displacements.
DISPLACEMENT_FRACTION = 1e-3
FRAME_CHUNK = 256  # frames turned into rotations at a time: no (F, J, 3, 3) temporaries


def _parse_header(lines: list[str], start: int, path: str | None) -> tuple[int, float, int]:
    """Parse ``Frames:`` and ``Frame Time:``; return (frames, frame_time, first data line index)."""
    row = start

    def next_line(expected: str) -> tuple[str, int]:
        nonlocal row
        while row < len(lines) and not lines[row].strip():
            row += 1
        if row >= len(lines):
            raise InputError(path, f"unexpected end of file, expected {expected} (truncated file?)",
                             max(len(lines), 1))
        row += 1
        return lines[row - 1], row

    text, line = next_line("'Frames:'")
    m = _FRAMES_RE.match(text)
    if not m or not is_count(m.group(1)):
        raise InputError(path, f"expected 'Frames: <count>', found {text.strip()!r}", line)
    n_frames = int(m.group(1))
    text, line = next_line("'Frame Time:'")
    m = _FRAME_TIME_RE.match(text)
    try:
        frame_time = float(m.group(1)) if m else None
    except ValueError:
        frame_time = None
    if frame_time is None:
        raise InputError(path, f"expected 'Frame Time: <seconds>', found {text.strip()!r}", line)
    if not np.isfinite(frame_time) or frame_time <= 0:
        raise InputError(path, f"Frame Time must be a positive number, found {m.group(1)!r}", line)
    return n_frames, frame_time, row


def _zero_displacements(translations: np.ndarray, offsets: np.ndarray, cols: np.ndarray) -> bool:
    """True when every non-root position channel is ~0 in every frame while some of those joints
    have non-zero offsets: the file stores displacements from the rest offset (MakeHuman)."""
    lengths = np.linalg.norm(offsets[1:], axis=1)
    scale = float(np.mean(lengths[lengths > 0])) if np.any(lengths > 0) else 0.0
    if scale == 0.0 or not np.any(lengths[np.any(cols[1:], axis=1)] > DISPLACEMENT_FRACTION * scale):
        return False
    values = translations[:, cols]
    return bool(values.size and np.max(np.abs(values)) <= DISPLACEMENT_FRACTION * scale)


def _euler_rows(rotations: np.ndarray, joints: list[int], values: np.ndarray, cols: np.ndarray, order: str,
                fixed: np.ndarray) -> None:
    """rotations[:, joints] = the Euler rotations of the angle columns `cols` (joint, 3) in
    `order`: `euler_entries` on each angle's contiguous (frames, joints) columns, each entry
    written in place, FRAME_CHUNK frames at a time (no (F, J, 3, 3) temporaries; the bits of
    `euler_to_matrix`, as its arithmetic is elementwise). A joint whose three angles keep their
    bits in every frame (`fixed`, per column: an unused joint, a finger) is turned once and that
    matrix copied to every frame: the same bits, each entry being a function of its three angles."""
    still = fixed[cols].all(axis=1)
    if still.any():
        one = euler_to_matrix(values[:1, cols[still]], order)[0]  # (joints, 3, 3) of frame 0
        rotations[:, np.asarray(joints)[still]] = one
        joints, cols = [j for j, s in zip(joints, still) if not s], cols[~still]
        if not joints:
            return
    at = _as_slice(joints)
    for s in range(0, len(values), FRAME_CHUNK):
        sel = slice(s, s + FRAME_CHUNK)
        entries = euler_entries(values[sel, cols[:, 0]], values[sel, cols[:, 1]], values[sel, cols[:, 2]], order)
        for i in range(3):
            for j in range(3):
                rotations[sel, at, i, j] = entries[i][j]


def _as_slice(joints: list[int]) -> slice | list[int]:
    """`joints` as a slice when they are consecutive (a view to write in), else the list."""
    if joints == list(range(joints[0], joints[0] + len(joints))):
        return slice(joints[0], joints[0] + len(joints))
    return joints


def _motion_from_values(h: Hierarchy, names: list[str], values: np.ndarray, frame_time: float) -> Motion:
    """Turn per-channel frame values into root translation, local translations and rotations."""
    skeleton = Skeleton(names=names, parents=np.array(h.parents), offsets=np.array(h.offsets, dtype=np.float64),
                        end_effector=np.array(h.is_end))
    n_frames, n_joints = values.shape[0], skeleton.n_joints
    rotations = np.empty((n_frames, n_joints, 3, 3))
    turned = np.zeros(n_joints, dtype=bool)  # the joints whose rows are written below (the others: identity)
    positioned = any(ch in POSITION_CHANNELS for chans in h.channels[1:] for ch in chans)  # only the root's, else
    offsets = skeleton.offsets if positioned else skeleton.offsets[:1]  # (the root's rows alone are kept then)
    translations = np.broadcast_to(offsets, (n_frames, len(offsets), 3)).copy()
    groups: dict[str, tuple[list[int], list[list[int]]]] = {}
    animated_non_root = False
    non_root_pos_cols = np.zeros((n_joints, 3), dtype=bool)
    column = 0
    for j, chans in enumerate(h.channels):
        rot_cols, order = [], ""
        for ch in chans:
            if ch in POSITION_CHANNELS:
                axis = POSITION_CHANNELS.index(ch)
                translations[:, j, axis] = values[:, column]
                if j > 0:
                    animated_non_root = True
                    non_root_pos_cols[j, axis] = True
            else:
                rot_cols.append(column)
                order += ch[0]
            column += 1
        turned[j] = bool(order)
        if len(order) == 3:
            joints, cols = groups.setdefault(order, ([], []))
            joints.append(j)
            cols.append(rot_cols)
        elif order:
            r = elementary_matrix(order[0], values[:, rot_cols[0]])
            for axis, col in zip(order[1:], rot_cols[1:]):
                r = r @ elementary_matrix(axis, values[:, col])
            rotations[:, j] = r
    rotations[:, ~turned] = np.eye(3)
    bits = values.view(np.int64)  # a column's angle the same bits in every frame (0.0 and -0.0 differ: their sines do)
    fixed = (bits == bits[:1]).all(axis=0) & (len(values) > 0)
    for order, (joints, cols) in groups.items():
        _euler_rows(rotations, joints, values, np.array(cols), order, fixed)
    if animated_non_root and _zero_displacements(translations, skeleton.offsets, non_root_pos_cols):
        root = translations[:, 0].copy()
        translations = skeleton.offsets + np.where(non_root_pos_cols, translations, 0.0)
        translations[:, 0] = root
    return Motion(skeleton=skeleton, frame_time=frame_time, root_translation=translations[:, 0].copy(),
                  rotations=rotations, translations=translations if animated_non_root else None)


def parse_bvh(text: str, path: str | None = None, warnings: list[str] | None = None, *, tried: bool = False) -> Motion:
    """Parse BVH text into a Motion; `path` names the file in messages; lenient readings are
    appended to `warnings` as ``FILE:LINE: message`` strings (see the module docstring).
    A file whose frame lines are all plain decimals is read without splitting them into lines
    (`_split_frames`; `tried`: the caller has tried that on the file's bytes); anything else,
    and every error, as the line list of the whole text."""
    if text.startswith("\ufeff"):
        text = text[1:]
    if not text or text.isspace():  # (no stripped copy of the whole text)
        raise InputError(path, "empty file", 1)
    split = None if tried else _split_frames(text, path, warnings)
    if split is not None:
        return split
    lines = text.splitlines()
    h, data_start, n_frames, frame_time, frames_line = _parse_head(lines, path, warnings)
    n_channels = sum(len(c) for c in h.channels)
    values = parse_frames(lines, data_start, n_frames, n_channels, path, warnings, frames_line)
    return _motion_from_values(h, end_site_names(h), values, frame_time)


def _parse_head(lines: list[str], path: str | None, warnings: list[str] | None):
    """(hierarchy, first frame line, frames, frame time, the Frames: line) of a BVH's lines."""
    tokens = Tokens(lines, path)
    h = parse_hierarchy(tokens, path, warnings)
    if not tokens.rest_of_line_empty():
        raise InputError(path, f"unexpected {tokens.buf[tokens.pos]!r} after the hierarchy", tokens.line)
    row = tokens.row
    while row < len(lines) and not lines[row].strip():
        row += 1
    if row >= len(lines):
        raise InputError(path, "missing MOTION section after the hierarchy", max(len(lines), 1))
    if lines[row].strip().upper() != "MOTION":
        raise InputError(path, f"expected 'MOTION' after the hierarchy, found {lines[row].strip()!r}", row + 1)
    n_frames, frame_time, data_start = _parse_header(lines, row + 1, path)
    frames_line = next(i for i in range(row + 1, data_start) if lines[i].strip()) + 1
    return h, data_start, n_frames, frame_time, frames_line


def _split_frames(text: str | bytes, path: str | None, warnings: list[str] | None) -> Motion | None:
    """The Motion when the text up to its first 'Frame Time:' line (and that line's break) is
    a valid head ending there and the rest is F lines of C plain decimals (blank lines aside):
    the head split into lines, the frames read as one text by `plain_decimals`, the same
    values (float()'s bits) and warnings as the line-by-line reading; None for anything else
    (then read as before, any warning of this attempt dropped). `text` may be a file's ASCII
    bytes (a byte a character): then only the head is decoded, the frames read in place."""
    raw = isinstance(text, bytes)
    m = (_FRAME_TIME_ASCII if raw else _FRAME_TIME_LINE).search(text)
    if m is None:
        return None
    crlf, breaks = (b"\r\n", (b"\n", b"\r")) if raw else ("\r\n", ("\n", "\r"))
    cut = m.end()
    cut += 2 if text.startswith(crlf, cut) else 1 if text.startswith(breaks, cut) else 0
    head = (text[:cut].decode("ascii") if raw else text[:cut]).splitlines()
    said: list[str] = []
    try:
        h, data_start, n_frames, frame_time, _ = _parse_head(head, path, said)
    except InputError:
        return None
    n_channels = sum(len(c) for c in h.channels)
    if data_start != len(head) or n_channels == 0:
        return None
    if raw:
        fast = plain_decimals(text, lines=True, start=cut)
    else:
        tail = text[cut:]
        if not tail.isascii():
            return None
        fast = plain_decimals(tail.encode("ascii"), lines=True)
    if fast is None:
        return None
    values, counts = fast
    if values.size != n_frames * n_channels or not np.all((counts == 0) | (counts == n_channels)):
        return None  # a stale count, a short line: the line-by-line reading names it
    if warnings is not None:
        warnings.extend(said)
    return _motion_from_values(h, end_site_names(h), values.reshape(n_frames, n_channels), frame_time)


def parse_bvh_data(data: bytes, path: str, warnings: list[str] | None = None) -> Motion:
    """A BVH file's bytes (UTF-8, BOM or Latin-1) to a Motion: the motion registry's BVH reader."""
    ascii_bytes = data.isascii()  # (then its text is a character a byte: the frames read from the bytes, no text made)
    split = _split_frames(data, path, warnings) if ascii_bytes else None
    return split if split is not None else parse_bvh(decode_motion_text(data), path, warnings, tried=ascii_bytes)


def read_bvh(path: str | Path, warnings: list[str] | None = None) -> Motion:
    """Read a BVH file into a Motion (see the module docstring for the conventions)."""
    return parse_bvh(read_motion_text(path), str(path), warnings)


def format_bvh(motion: Motion, order: str = "ZXY", precision: int = 6, path: str = "<bvh>") -> str:
    """BVH text for `motion`: root with 6 channels, other joints with 3 rotation channels in
    `order` (6 when the motion animates non-root translations); end effectors become End Sites.

    Joints are written depth-first, children in index order; end-effector names are not stored
    in BVH, reading back regenerates them with the ``EndSite_<parent>`` rule.
    """
    order = order.upper()
    if order not in EULER_ORDERS:
        raise ValueError(f"unsupported rotation order {order!r}")
    sk = motion.skeleton
    for j, name in enumerate(sk.names):
        if not sk.end_effector[j] and (not name or _NAME_FORBIDDEN.search(name)):
            raise OutputError(path, f"joint name {name!r} cannot be written to BVH (whitespace or braces)")
        if sk.end_effector[j] and (j == 0 or sk.children[j]):
            raise OutputError(path, f"end effector {name!r} must be a leaf below the root")
    fmt = f"{{:.{int(precision)}f}}"
    rot_names = " ".join(f"{a}rotation" for a in order)
    animate_all = motion.translations is not None
    out = ["HIERARCHY"]
    written: list[int] = []  # joints with channels, in channel order
    position_joints: set[int] = set()

    def emit(j: int, depth: int) -> None:
        pad = "\t" * depth
        off = " ".join(fmt.format(v) for v in sk.offsets[j])
        if sk.end_effector[j]:
            out.extend([f"{pad}End Site", f"{pad}{{", f"{pad}\tOFFSET {off}", f"{pad}}}"])
            return
        out.append(f"{pad}{'ROOT' if j == 0 else 'JOINT'} {sk.names[j]}")
        out.append(f"{pad}{{")
        out.append(f"{pad}\tOFFSET {off}")
        if j == 0 or animate_all:
            out.append(f"{pad}\tCHANNELS 6 Xposition Yposition Zposition {rot_names}")
            position_joints.add(j)
        else:
            out.append(f"{pad}\tCHANNELS 3 {rot_names}")
        written.append(j)
        for c in sk.children[j]:
            emit(c, depth + 1)
        out.append(f"{pad}}}")

    emit(0, 0)  # recursion depth = skeleton depth (tens of joints at most)
    out.append("MOTION")
    out.append(f"Frames: {motion.n_frames}")
    out.append(f"Frame Time: {format(float(motion.frame_time), '.10g')}")
    if motion.n_frames:
        trans = motion.local_translations()
        euler = matrix_to_euler(motion.rotations[:, written], order)  # (F, Jw, 3)
        blocks = []
        for k, j in enumerate(written):
            if j in position_joints:
                blocks.append(trans[:, j])
            blocks.append(euler[:, k])
        table = np.concatenate(blocks, axis=1)
        row_fmt = " ".join([f"%.{int(precision)}f"] * table.shape[1])
        out.extend(row_fmt % tuple(row) for row in table)
    return "\n".join(out) + "\n"


def write_bvh(path: str | Path, motion: Motion, order: str = "ZXY", precision: int = 6) -> None:
    """Write `motion` as a BVH file, atomically (see :func:`format_bvh`)."""
    write_text_atomic(path, format_bvh(motion, order=order, precision=precision, path=str(path)))
