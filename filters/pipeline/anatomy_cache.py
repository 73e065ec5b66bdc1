"""A motion's analysis (`fit.motion_anatomy.MotionAnatomy`) as exact arrays and JSON, so the
motion cache keeps it with the reading: a cached rig does not analyse its motion again.

Arrays keep their dtype and bytes; floats are stored as their hex form, ints, strings, the
landmark dict (in its order) and the tuples of ints as JSON. Only exactly these types are
stored (an analysis holding anything else is not cached: it is made afresh on every run), and
a stored analysis that does not decode into every field is ignored.
"""
from __future__ import annotations

import dataclasses

import numpy as np

from lazyrig.fit.motion_anatomy import MotionAnatomy
from lazyrig.fit.semantics import JointSemantics

PREFIX = "anatomy."  # the analysis's arrays in a motion entry, and its metadata's key
PARTS = (("a", MotionAnatomy), ("s", JointSemantics))  # the analysis ("a") and its semantics ("s")


def _encode(value):
    """(type tag, JSON value) of a stored scalar, dict or tuple, or None when it is of no stored kind."""
    kind = type(value)
    if kind is float:
        return ["float", value.hex()]
    if kind in (int, str):
        return [kind.__name__, value]
    if kind is dict and all(type(k) is str and type(v) is int for k, v in value.items()):
        return ["dict", [[k, v] for k, v in value.items()]]
    if kind is tuple and all(type(t) is tuple and all(type(e) is int for e in t) for t in value):
        return ["tuples", [list(t) for t in value]]
    return None


def _decode(tagged):
    """The value of an `_encode`d pair."""
    tag, value = tagged
    if tag == "float":
        return float.fromhex(value)
    if tag == "int":
        return int(value)
    if tag == "str":
        return str(value)
    if tag == "dict":
        return {str(k): int(v) for k, v in value}
    if tag == "tuples":
        return tuple(tuple(int(e) for e in t) for t in value)
    raise ValueError(f"no stored kind {tag!r}")


def anatomy_parts(anatomy) -> tuple[dict, dict] | None:
    """(arrays, metadata) of an analysis, or None when a field is of no stored kind."""
    arrays, meta = {}, {}
    for tag, cls in PARTS:
        owner = anatomy if tag == "a" else anatomy.semantics
        for f in dataclasses.fields(cls):
            if tag == "a" and f.name == "semantics":
                continue
            value = getattr(owner, f.name)
            if isinstance(value, np.ndarray) and value.dtype.kind in "biuf":
                arrays[f"{PREFIX}{tag}.{f.name}"] = value
            elif (encoded := _encode(value)) is not None:
                meta[f"{tag}.{f.name}"] = encoded
            else:
                return None
    return arrays, meta


def anatomy_from(arrays: dict, meta: dict) -> MotionAnatomy:
    """The analysis back from `anatomy_parts` (KeyError, TypeError or ValueError when a field is missing)."""
    fields = {}
    for tag, cls in PARTS:
        values = {}
        for f in dataclasses.fields(cls):
            if tag == "a" and f.name == "semantics":
                continue
            key = f"{tag}.{f.name}"
            values[f.name] = arrays[PREFIX + key] if PREFIX + key in arrays else _decode(meta[key])
        fields[tag] = values
    return MotionAnatomy(semantics=JointSemantics(**fields["s"]), **fields["a"])
