"""Acclaim ASF (skeleton) / AMC (motion) reader, converted into the BVH-style Motion model.

Joints: ``root`` at the root position, then one joint at each bone's proximal end, named after
the bone, in depth-first ``:hierarchy`` order, plus an end-effector joint ``<bone>_end`` at the
tip of each leaf bone. A bone's proximal end is its parent bone's tip (the root position for
children of ``root``), so a joint's OFFSET is its parent bone's ``length * direction``
(zero below the root) in the ASF's global rest frame.

Rotations (column vectors, angles applied in the order listed, about fixed axes):

* ``C_b`` = the bone's ``axis a b c ORDER`` rotation (value i about letter i of ORDER, the first
  letter applied first); ``M_b`` = the AMC ``dof`` rotations in the order the dof are listed.
  The bone's world rotation is ``W_b = W_parent @ C_b @ M_b @ C_b^T`` (the Acclaim/CMU
  ``L = C^-1 M C`` formula in row-vector form), so the joint's local rotation in the BVH model is
  ``R_b = C_b @ M_b @ C_b^T``, and the bone's tip is ``p_b + W_b @ (length_b * direction_b)``.
* Root: ``R_root = O @ M_root`` with ``O`` the ``:root orientation`` (in the ``:root axis``
  order; zero in CMU files) and ``M_root`` the AMC root rotations in the ``:root order``. The
  root's position is ``:root position`` plus the AMC root translation.

Units: lengths stay in the file's own units, unscaled (``:units length`` is stored in
:attr:`AsfSkeleton.units`; CMU's ``length 0.45`` means file value / 0.45 = inches, as CMU's
FAQ says, and CMU's BVH conversions use the same unscaled numbers). ``angle deg|rad`` applies
to the ASF's angles and to the AMC values unless the AMC header says ``:DEGREES`` or
``:RADIANS``. ``limits`` are parsed and kept, not enforced. AMC carries no frame rate; the
default frame time is 1/120 s (CMU's capture rate). A bone missing from an AMC frame keeps a
zero rotation in that frame. Translation/length dof (``tx ty tz l``) are refused.

Malformed input (hierarchy cycle, unknown bone in ``:hierarchy`` or AMC, wrong value count in
an AMC line, NaN, non-numeric values) raises :class:`InputError` with file and line.
"""
from __future__ import annotations

import re
from dataclasses import dataclass, field

import numpy as np

from lazyrig.errors import InputError, RefusedError
from lazyrig.rotations import euler_to_matrix
from lazyrig.model.skeleton import Skeleton

CMU_FRAME_TIME = 1.0 / 120.0
ROTATION_DOF = ("rx", "ry", "rz")
_LIMIT_RE = re.compile(r"\(\s*([^\s()]+)\s+([^\s()]+)\s*\)")
_ROOT_TOKENS = ("TX", "TY", "TZ", "RX", "RY", "RZ")
ZERO_DIRECTION = 1e-12  # a bone direction shorter than this has none (allowed for zero-length bones)


@dataclass(frozen=True)
class AsfBone:
    """One ``:bonedata`` block; angles converted to degrees."""

    name: str
    direction: np.ndarray  # (3,) unit vector
    length: float
    axis_deg: np.ndarray  # (3,) angles about the letters of axis_order
    axis_order: str
    dof: tuple[str, ...]
    limits: tuple[tuple[float, float], ...]
    line: int

    @property
    def c_matrix(self) -> np.ndarray:
        """The bone's axis rotation C (first letter of axis_order applied first)."""
        return fixed_axes_matrix(self.axis_deg, self.axis_order)


@dataclass(frozen=True)
class AsfSkeleton:
    """A parsed ASF file: units, root set-up, bones and hierarchy, plus the joint layout."""

    path: str | None
    units: dict
    angle_in_degrees: bool
    root_order: tuple[str, ...]
    root_axis: str
    root_position: np.ndarray
    root_orientation_deg: np.ndarray
    bones: dict[str, AsfBone]
    children: dict[str, tuple[str, ...]]
    skeleton: Skeleton = field(repr=False)
    joint_bone: tuple[str | None, ...] = field(repr=False)  # bone of each joint (None for *_end)


def fixed_axes_matrix(angles_deg, order: str) -> np.ndarray:
    """Rotation from angles about fixed axes applied in `order` (value i about letter i, the
    first letter applied first): for "XYZ" that is ``Rz @ Ry @ Rx``."""
    a = np.asarray(angles_deg, dtype=np.float64)
    return euler_to_matrix(a[..., ::-1], order[::-1])


def parse_number(tok: str, what: str, path: str | None, line: int) -> float:
    """`tok` as a number (not NaN); else InputError naming the file and line."""
    try:
        value = float(tok)
    except ValueError:
        raise InputError(path, f"{what}: {tok!r} is not a number", line) from None
    if np.isnan(value):
        raise InputError(path, f"{what}: NaN is not allowed", line)
    return value


def _floats(toks: list[str], n: int, what: str, path: str | None, line: int) -> np.ndarray:
    """The first `n` of `toks` as finite numbers; else InputError."""
    if len(toks) < n:
        raise InputError(path, f"{what} needs {n} numbers, found {len(toks)}", line)
    vals = np.array([parse_number(t, what, path, line) for t in toks[:n]])
    if not np.all(np.isfinite(vals)):
        raise InputError(path, f"{what}: values must be finite", line)
    return vals


def _order_token(tok: str, path: str | None, line: int) -> str:
    """A rotation order token as upper-case letters, a permutation of XYZ; else InputError."""
    order = tok.upper()
    if sorted(order) != ["X", "Y", "Z"]:
        raise InputError(path, f"rotation order {tok!r} must be a permutation of XYZ", line)
    return order


def _lines(text: str) -> list[tuple[int, list[str]]]:
    """(line number, tokens) of non-empty lines with '#' comments removed."""
    out = []
    for i, raw in enumerate(text.splitlines(), start=1):
        body = raw.split("#", 1)[0]
        toks = body.split()
        if toks:
            out.append((i, toks))
    return out


def _parse_bone(block: list[tuple[int, list[str]]], start: int, path: str | None,
                to_deg: float) -> AsfBone:
    """One ``begin``/``end`` bone block (its lines without those two) as an AsfBone."""
    fields: dict = {"name": None, "direction": None, "length": None, "axis": np.zeros(3), "axis_order": "XYZ",
                    "dof": (), "limits": []}
    in_limits = False
    for line, toks in block:
        key = toks[0].lower()
        if in_limits and toks[0].startswith("("):
            text = " ".join(toks)
        elif key == "limits":
            in_limits = True
            text = " ".join(toks[1:])
        else:
            in_limits = False
            text = None
        if text is not None:
            fields["limits"].extend(_limit_pairs(text, path, line))
            continue
        _bone_field(fields, key, toks, path, line, to_deg)
    return _bone(fields, start, path)


def _limit_pairs(text: str, path: str | None, line: int) -> list[tuple[float, float]]:
    """The '(low high)' pairs of a limits line."""
    pairs = _LIMIT_RE.findall(text)
    if not pairs or _LIMIT_RE.sub("", text).strip():
        raise InputError(path, f"limits must be '(low high)' pairs, found {text!r}", line)
    return [(parse_number(a, "limits", path, line), parse_number(b, "limits", path, line)) for a, b in pairs]


def _bone_field(fields: dict, key: str, toks: list[str], path: str | None, line: int, to_deg: float) -> None:
    """Store one keyword line of a bone block in `fields` (unknown keys carry nothing needed)."""
    if key == "name":
        if len(toks) != 2:
            raise InputError(path, "bone 'name' needs exactly one word", line)
        fields["name"] = toks[1]
    elif key == "direction":
        fields["direction"] = _floats(toks[1:], 3, "direction", path, line)
    elif key == "length":
        fields["length"] = float(_floats(toks[1:], 1, "length", path, line)[0])
        if fields["length"] < 0:
            raise InputError(path, "bone length cannot be negative", line)
    elif key == "axis":
        fields["axis"] = _floats(toks[1:], 3, "axis", path, line) * to_deg
        if len(toks) < 5:
            raise InputError(path, "axis needs three angles and an order such as XYZ", line)
        fields["axis_order"] = _order_token(toks[4], path, line)
    elif key == "dof":
        dof = tuple(t.lower() for t in toks[1:])
        for d in dof:
            if d in ("tx", "ty", "tz", "l"):
                raise RefusedError(path, f"line {line}: translation/length dof {d!r} is not supported")
            if d not in ROTATION_DOF:
                raise InputError(path, f"unknown dof {d!r} (expected rx, ry, rz)", line)
        if len(set(dof)) != len(dof):
            raise InputError(path, "a dof is listed twice", line)
        fields["dof"] = dof
    # id, bodymass, cofmass and other keys carry nothing the motion model needs


def _bone(fields: dict, start: int, path: str | None) -> AsfBone:
    """The bone of a block's fields, checked: named, with a direction and length, limits per dof."""
    name, direction, length, dof, limits = (fields[k] for k in ("name", "direction", "length", "dof", "limits"))
    if name is None:
        raise InputError(path, "bone without a name", start)
    if direction is None or length is None:
        raise InputError(path, f"bone {name!r} needs 'direction' and 'length'", start)
    norm = float(np.linalg.norm(direction))
    if norm < ZERO_DIRECTION:
        if length > 0:
            raise InputError(path, f"bone {name!r} has a zero direction", start)
        unit = np.zeros(3)
    else:
        unit = direction / norm
    if limits and len(limits) != len(dof):
        raise InputError(path, f"bone {name!r} has {len(limits)} limits for {len(dof)} dof", start)
    return AsfBone(name=name, direction=unit, length=length, axis_deg=fields["axis"], axis_order=fields["axis_order"],
                   dof=dof, limits=tuple(limits), line=start)


def parse_asf(text: str, path: str | None = None) -> AsfSkeleton:
    """Parse ASF text (see the module docstring for the conventions)."""
    lines = _lines(text)
    if not lines:
        raise InputError(path, "empty file", 1)
    sections = _sections(lines, path)
    units = _units(sections, path)
    in_degrees = units["angle"] == "deg"
    to_deg = 1.0 if in_degrees else 180.0 / np.pi
    root_order, root_axis, root_pos, root_ori = _root(sections, path, to_deg)
    bones = _bones(sections, path, to_deg)
    children = _hierarchy(sections, bones, path)
    skeleton, joint_bone = _layout(bones, children)
    return AsfSkeleton(path=path, units=units, angle_in_degrees=in_degrees, root_order=root_order,
                       root_axis=root_axis, root_position=root_pos, root_orientation_deg=root_ori,
                       bones=bones, children={k: tuple(v) for k, v in children.items()},
                       skeleton=_with_root_offset(skeleton, root_pos), joint_bone=joint_bone)


def _sections(lines: list[tuple[int, list[str]]], path: str | None) -> dict[str, list[tuple[int, list[str]]]]:
    """The lines of each ':section' (a keyword's own words first); the required ones present."""
    sections: dict[str, list[tuple[int, list[str]]]] = {}
    current = None
    for line, toks in lines:
        if toks[0].startswith(":"):
            current = toks[0].lower()
            if current in sections:
                raise InputError(path, f"section {toks[0]} appears twice", line)
            sections[current] = []
            rest = toks[1:]
            if rest:
                sections[current].append((line, rest))
            continue
        if current is None:
            raise InputError(path, f"expected a ':section' keyword, found {toks[0]!r}", line)
        sections[current].append((line, toks))
    for required in (":root", ":bonedata", ":hierarchy"):
        if required not in sections:
            raise InputError(path, f"missing {required} section (truncated file?)", lines[-1][0])
    return sections


def _units(sections: dict, path: str | None) -> dict:
    """The ':units' (mass, length, angle 'deg' or 'rad'), defaults where absent."""
    units = {"mass": 1.0, "length": 1.0, "angle": "deg"}
    for line, toks in sections.get(":units", []):
        key = toks[0].lower()
        if len(toks) != 2:
            raise InputError(path, f"units line needs 'key value', found {' '.join(toks)!r}", line)
        if key == "angle":
            if toks[1].lower() not in ("deg", "rad"):
                raise InputError(path, f"angle unit {toks[1]!r} must be deg or rad", line)
            units["angle"] = toks[1].lower()
        else:
            units[key] = parse_number(toks[1], f"units {key}", path, line)
    return units


def _root(sections: dict, path: str | None, to_deg: float) -> tuple[tuple[str, ...], str, np.ndarray, np.ndarray]:
    """(AMC root value order, orientation axis order, position, orientation in degrees)."""
    root_order: tuple[str, ...] = _ROOT_TOKENS
    root_axis, root_pos, root_ori = "XYZ", np.zeros(3), np.zeros(3)
    for line, toks in sections[":root"]:
        key = toks[0].lower()
        if key == "order":
            root_order = tuple(t.upper() for t in toks[1:])
            if any(t not in _ROOT_TOKENS for t in root_order) or len(set(root_order)) != len(root_order):
                raise InputError(path, f"root order {' '.join(toks[1:])!r} must list distinct TX TY TZ RX RY RZ", line)
        elif key == "axis":
            root_axis = _order_token(toks[1] if len(toks) > 1 else "", path, line)
        elif key == "position":
            root_pos = _floats(toks[1:], 3, "root position", path, line)
        elif key == "orientation":
            root_ori = _floats(toks[1:], 3, "root orientation", path, line) * to_deg
    return root_order, root_axis, root_pos, root_ori


def _bones(sections: dict, path: str | None, to_deg: float) -> dict[str, AsfBone]:
    """The ':bonedata' bones by name, each from its 'begin'/'end' block."""
    bones: dict[str, AsfBone] = {}
    block: list[tuple[int, list[str]]] | None = None
    start = 0
    for line, toks in sections[":bonedata"]:
        key = toks[0].lower()
        if key == "begin":
            if block is not None:
                raise InputError(path, "'begin' inside a bone block (missing 'end')", line)
            block, start = [], line
        elif key == "end":
            if block is None:
                raise InputError(path, "'end' without 'begin'", line)
            bone = _parse_bone(block, start, path, to_deg)
            if bone.name.lower() == "root" or bone.name in bones:
                raise InputError(path, f"duplicate bone name {bone.name!r}", start)
            bones[bone.name] = bone
            block = None
        elif block is None:
            raise InputError(path, f"bone data outside 'begin'/'end': {toks[0]!r}", line)
        else:
            block.append((line, toks))
    if block is not None:
        raise InputError(path, "bone block without 'end' (truncated file?)", start)
    return bones


def _hierarchy(sections: dict, bones: dict[str, AsfBone], path: str | None) -> dict[str, list[str]]:
    """Children of each bone (and 'root') from ':hierarchy'; no cycle, one parent each, all connected."""
    parent_of: dict[str, str] = {}
    edge_line: dict[str, int] = {}
    children: dict[str, list[str]] = {"root": []}
    inside = False
    for line, toks in sections[":hierarchy"]:
        key = toks[0].lower()
        if key in ("begin", "end"):
            inside = key == "begin"
            continue
        if not inside:
            raise InputError(path, f"hierarchy entry outside 'begin'/'end': {toks[0]!r}", line)
        parent = toks[0]
        if parent != "root" and parent not in bones:
            raise InputError(path, f"unknown bone {parent!r} in :hierarchy", line)
        for child in toks[1:]:
            _check_edge(parent, child, bones, parent_of, edge_line, path, line)
            parent_of[child] = parent
            edge_line[child] = line
            children.setdefault(parent, []).append(child)
    unconnected = [b for b in bones if b not in parent_of]
    if unconnected:
        raise InputError(path, f"bone {unconnected[0]!r} is not connected to root in :hierarchy",
                         bones[unconnected[0]].line)
    return children


def _check_edge(parent: str, child: str, bones: dict, parent_of: dict[str, str], edge_line: dict[str, int],
                path: str | None, line: int) -> None:
    """`child` may hang below `parent`: a known bone, not an ancestor of it, without a parent yet."""
    if child == "root":
        raise InputError(path, "hierarchy cycle: 'root' listed as a child", line)
    if child not in bones:
        raise InputError(path, f"unknown bone {child!r} in :hierarchy", line)
    walk = parent
    while True:  # is `parent` already `child` or below it?
        if walk == child:
            raise InputError(path, f"hierarchy cycle: {child!r} is an ancestor of (or is) "
                                   f"{parent!r}", line)
        if walk not in parent_of:
            break
        walk = parent_of[walk]
    if child in parent_of:
        raise InputError(path, f"bone {child!r} has two parents ({parent_of[child]!r} on line "
                               f"{edge_line[child]} and {parent!r})", line)


def _layout(bones: dict[str, AsfBone], children: dict[str, list[str]]) -> tuple[Skeleton, tuple]:
    """Joints in depth-first order: root, bones at their proximal ends, ``<leaf>_end`` tips."""
    names, parents, offsets, ends, joint_bone = ["root"], [-1], [np.zeros(3)], [False], [None]
    taken = {"root", *bones}
    stack = [(c, 0, None) for c in reversed(children.get("root", []))]
    while stack:
        bone, parent_joint, parent_bone = stack.pop()
        j = len(names)
        names.append(bone)
        parents.append(parent_joint)
        pb = bones[parent_bone] if parent_bone else None
        offsets.append(np.zeros(3) if pb is None else pb.length * pb.direction)
        ends.append(False)
        joint_bone.append(bone)
        kids = children.get(bone, [])
        if not kids:
            end, k = f"{bone}_end", 2
            while end in taken:
                end, k = f"{bone}_end_{k}", k + 1
            taken.add(end)
            names.append(end)
            parents.append(j)
            offsets.append(bones[bone].length * bones[bone].direction)
            ends.append(True)
            joint_bone.append(None)
        stack.extend((c, j, bone) for c in reversed(kids))
    sk = Skeleton(names=names, parents=np.array(parents), offsets=np.array(offsets), end_effector=np.array(ends))
    return sk, tuple(joint_bone)


def _with_root_offset(sk: Skeleton, root_pos: np.ndarray) -> Skeleton:
    """`sk` with the root's OFFSET at the ASF root position."""
    offsets = sk.offsets.copy()
    offsets[0] = root_pos
    return Skeleton(names=sk.names, parents=sk.parents, offsets=offsets, end_effector=sk.end_effector)
