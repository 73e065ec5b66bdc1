"""Frozen records of named tuning numbers (each stage's thresholds object) made without
dataclass's code generation.

A frozen dataclass writes and compiles an __init__, __repr__, __eq__, __hash__ and __setattr__
over every field when its module is imported: 8 ms for the mesh's 170 fields, 18 ms in all for
the stages' thresholds, paid by every `lazyrig` command. A record keeps its defaults where the
class body puts them, as class attributes; an instance holds only the fields given to it.
"""
from __future__ import annotations

from typing import TypeVar

T = TypeVar("T", bound=type)


class FrozenRecordError(AttributeError):
    """A field of a frozen record was assigned or deleted."""


def frozen_record(cls: T) -> T:
    """`cls` (annotated fields, each with a default) made a frozen record: `cls(**changes)`
    overrides fields by keyword; equality, hashing and repr go by the fields' values in order;
    `record_fields(cls)` lists them and `replaced(record, **changes)` copies one with changes."""
    names = tuple(cls.__dict__.get("__annotations__", {}))
    missing = [n for n in names if n not in cls.__dict__]
    if missing:
        raise TypeError(f"{cls.__name__}: fields without a default: {', '.join(missing)}")
    known = frozenset(names)

    def __init__(self, **changes) -> None:
        unknown = sorted(set(changes) - known)
        if unknown:
            raise TypeError(f"{cls.__name__}() got unknown fields: {', '.join(unknown)}")
        for name, value in changes.items():
            object.__setattr__(self, name, value)

    def __setattr__(self, name, value) -> None:
        raise FrozenRecordError(f"cannot assign to field {name!r} of a frozen {cls.__name__}")

    def __delattr__(self, name) -> None:
        raise FrozenRecordError(f"cannot delete field {name!r} of a frozen {cls.__name__}")

    def __eq__(self, other):
        if other.__class__ is not self.__class__:
            return NotImplemented
        return _values(self, names) == _values(other, names)

    def __hash__(self) -> int:
        return hash(_values(self, names))

    def __repr__(self) -> str:
        return f"{cls.__qualname__}(" + ", ".join(f"{n}={getattr(self, n)!r}" for n in names) + ")"

    for method in (__init__, __setattr__, __delattr__, __eq__, __hash__, __repr__):
        method.__qualname__ = f"{cls.__qualname__}.{method.__name__}"
        type.__setattr__(cls, method.__name__, method)
    type.__setattr__(cls, "__record_fields__", names)
    return cls


def _values(record, names: tuple[str, ...]) -> tuple:
    """The record's field values in declaration order."""
    return tuple(getattr(record, n) for n in names)


def record_fields(record_or_class) -> tuple[str, ...]:
    """The field names of a frozen record (or its class), in declaration order."""
    return record_or_class.__record_fields__


def replaced(record, **changes):
    """A copy of `record` with `changes` (dataclasses.replace for frozen records)."""
    return type(record)(**{**record.__dict__, **changes})
