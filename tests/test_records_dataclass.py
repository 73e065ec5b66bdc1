"""lazyrig.records.dataclass: the same classes as dataclasses.dataclass, made without compiling each method.

Every class shape below is made twice, by dataclasses and by lazyrig.records, from the same body;
the two must agree in everything a caller can see: signature, fields, params, match args, doc,
hash, methods' names, instances' state, repr, equality, frozenness, replace and pickling.
"""
from __future__ import annotations

import dataclasses
import inspect
import pickle
import sys
from dataclasses import field
from typing import ClassVar  # noqa: F401 (read by dataclasses from the string annotation)

import pytest

from lazyrig import records
from lazyrig.records import dataclass

FAST = sys.version_info[:2] in records.FAST_VERSIONS


def _full():
    class Full:
        """Fields of every kind the fast path makes."""

        x: int
        y: list[int] = field(default_factory=list)
        z: float = 2.0
        w: dict = field(default_factory=dict, repr=False, compare=False)
        q: int = field(default=5, init=False)
        r: list = field(default_factory=list, init=False)
        h: str = field(default="h", hash=False)

        def __post_init__(self):
            object.__setattr__(self, "seen", self.x)

    return Full


def _empty():
    class Empty:
        """No fields."""

    return Empty


def _own_eq():
    class OwnEq:
        """Its own __eq__ (so no __hash__ of the class body's)."""

        a: int

        def __eq__(self, other):
            return True

    return OwnEq


def _own_hash():
    class OwnHash:
        """Its own __hash__ and __repr__."""

        a: int
        b: str = "s"

        def __hash__(self):
            return 7

        def __repr__(self):
            return "mine"

    return OwnHash


def _undocumented():
    class Undocumented:
        a: int
        b: dict = field(default_factory=dict)
        c: "np.ndarray | None" = None

    return Undocumented


SHAPES = (_full, _empty, _own_eq, _own_hash, _undocumented)
OPTIONS = ({}, {"frozen": True}, {"frozen": True, "eq": False}, {"eq": False})


def _fields(cls) -> list:
    return [(f.name, f.type, f.default, f.default_factory, f.init, f.repr, f.compare, f.hash, f.kw_only)
            for f in dataclasses.fields(cls)]


@pytest.mark.parametrize("options", OPTIONS, ids=str)
@pytest.mark.parametrize("shape", SHAPES, ids=lambda s: s.__name__)
def test_the_class_is_the_one_dataclasses_makes(shape, options):
    real, fast = dataclasses.dataclass(**options)(shape()), dataclass(**options)(shape())
    assert (fast.__init__.__code__.co_filename == "<dataclass>") == FAST  # made by the fast path
    assert str(inspect.signature(real)) == str(inspect.signature(fast))
    assert real.__init__.__annotations__ == fast.__init__.__annotations__
    assert real.__init__.__defaults__ == fast.__init__.__defaults__
    assert _fields(real) == _fields(fast)
    assert real.__match_args__ == fast.__match_args__ and real.__doc__ == fast.__doc__
    for name in ("init", "repr", "eq", "order", "unsafe_hash", "frozen"):
        assert getattr(real.__dataclass_params__, name) == getattr(fast.__dataclass_params__, name)
    assert sorted(real.__dict__) == sorted(fast.__dict__)
    for name, value in real.__dict__.items():
        if inspect.isfunction(value):
            assert value.__qualname__ == fast.__dict__[name].__qualname__
    assert (real.__hash__ is None) == (fast.__hash__ is None)
    assert (real.__hash__ is object.__hash__) == (fast.__hash__ is object.__hash__)


@pytest.mark.parametrize("options", OPTIONS, ids=str)
@pytest.mark.parametrize("shape", SHAPES, ids=lambda s: s.__name__)
def test_instances_behave_as_dataclasses_do(shape, options):
    real, fast = dataclasses.dataclass(**options)(shape()), dataclass(**options)(shape())
    args = (1,) if dataclasses.fields(real) and dataclasses.fields(real)[0].default is dataclasses.MISSING else ()
    a, b = real(*args), fast(*args)
    assert a.__dict__ == b.__dict__
    assert repr(a).replace(real.__qualname__, "") == repr(b).replace(fast.__qualname__, "")
    assert (a == real(*args)) == (b == fast(*args)) and (a == 5) == (b == 5)
    assert a.__eq__(5) is b.__eq__(5)
    if real.__hash__ not in (None, object.__hash__) and shape not in (_full, _undocumented):
        assert hash(a) == hash(b)
    assert dataclasses.replace(a).__dict__ == dataclasses.replace(b).__dict__
    assert dataclasses.asdict(a) == dataclasses.asdict(b)
    if options.get("frozen"):
        for obj in (a, b):
            with pytest.raises(dataclasses.FrozenInstanceError):
                obj.x = 3
            with pytest.raises(dataclasses.FrozenInstanceError):
                del obj.z


def test_keywords_factories_and_errors():
    Full = dataclass(frozen=True)(_full())
    one, two = Full(1), Full(1)
    assert one.y is not two.y and one.y == [] and one.r == [] and one.q == 5 and one.seen == 1
    made = Full(x=2, y=[3], z=4.0, w={"a": 1}, h="k")
    assert (made.x, made.y, made.z, made.w, made.h) == (2, [3], 4.0, {"a": 1}, "k")
    assert Full(1, w={"a": 1}) == Full(1)  # w takes no part in equality
    with pytest.raises(TypeError):
        Full()
    with pytest.raises(TypeError):
        Full(1, q=3)  # not an __init__ field
    with pytest.raises(TypeError, match="non-default argument 'b' follows default argument"):
        @dataclass
        class Wrong:
            """A field without a default after one with."""

            a: int = 1
            b: int


@dataclass(frozen=True)
class Picklable:
    """A module-level frozen class: batch workers receive such objects by pickle."""

    a: int
    b: list = field(default_factory=list)


def test_pickled_and_copied_instances_are_equal():
    import copy

    p = Picklable(3, [1])
    for c in (pickle.loads(pickle.dumps(p)), copy.deepcopy(p), copy.copy(p)):
        assert c == p and c.__dict__ == p.__dict__


def test_what_the_fast_path_leaves_to_dataclasses():
    """A dataclass base, order, slots, kw_only and ClassVar fields: made by dataclasses itself."""
    Base = dataclass(frozen=True)(_full())

    @dataclass(frozen=True)
    class Child(Base):
        """From a dataclass."""

        extra: int = 0

    @dataclass(order=True)
    class Ordered:
        """Ordered."""

        a: int

    @dataclass
    class WithClassVar:
        """A ClassVar."""

        a: int
        counter: ClassVar[int] = 0

    for cls in (Child, Ordered, WithClassVar):
        assert cls.__init__.__code__.co_filename != "<dataclass>"
    assert Child(1).extra == 0 and Ordered(1) < Ordered(2) and [f.name for f in dataclasses.fields(WithClassVar)] == ["a"]


def test_the_package_dataclasses_are_made_fast():
    """The classes a rig loads take the fast path (the import time it saves is what it is for)."""
    from lazyrig.model.prepared import PreparedMesh
    from lazyrig.model.rigged import RiggedMesh
    from lazyrig.pipeline.rig import RigRun

    for cls in (PreparedMesh, RiggedMesh, RigRun):  # on another Python, dataclasses makes them
        assert (cls.__init__.__code__.co_filename == "<dataclass>") == FAST and dataclasses.is_dataclass(cls)
