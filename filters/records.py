"""Frozen records of named tuning numbers (each stage's thresholds object) made without
dataclass's code generation.

A frozen dataclass writes and compiles an __init__, __repr__, __eq__, __hash__ and __setattr__
over every field when its module is imported: 8 ms for the mesh's 170 fields, 18 ms in all for
the stages' thresholds, paid by every `lazyrig` command. A record keeps its defaults where the
class body puts them, as class attributes; an instance holds only the fields given to it.
"""
from __future__ import annotations

import _thread
import dataclasses
import inspect
import operator
import sys
import types
from dataclasses import asdict, field, fields, is_dataclass, replace  # noqa: F401 (with `dataclass`: one import for a module's records)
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


# ---- dataclasses without compiling source --------------------------------------------------------
# `dataclass` below is dataclasses.dataclass with the same classes as a result (fields, params,
# match args, every generated method's behaviour), made without writing and compiling each method's
# source: a frozen dataclass's six methods cost 0.5-1.2 ms to compile, 30-45 ms over the 33-44
# classes a `lazyrig rig` loads. Here the field bookkeeping is dataclasses' own (asked for no methods,
# it compiles nothing), __init__ is a template's code (one per shape: frozen, which fields take a
# factory, post-init; the package's shapes compiled ahead in lazyrig.records_shapes, any other once)
# with the names put in, and the other methods are closures. Where the
# interpreter's dataclasses may generate other code (not CPython 3.11 or 3.12) or the class uses
# what the fast path does not cover (InitVar, ClassVar, KW_ONLY, slots, order, a dataclass base,
# ...), dataclasses.dataclass makes it.

FAST_VERSIONS = ((3, 11), (3, 12))  # whose dataclasses generate the methods this one reproduces
_FACTORY = getattr(dataclasses, "_HAS_DEFAULT_FACTORY", None)  # the default a factory's parameter shows
_SPECIAL = ("InitVar", "ClassVar", "KW_ONLY")  # annotations the fast path leaves to dataclasses
_OBJECT = "__dataclass_builtins_object__"
_TEMPLATES: dict[tuple, types.CodeType] = {}


def dataclass(cls=None, /, *, init=True, repr=True, eq=True, order=False, unsafe_hash=False, frozen=False,
              match_args=True, kw_only=False, slots=False, weakref_slot=False):
    """dataclasses.dataclass (the same arguments and class), its common case made without compiling."""
    plain = init and repr and match_args and not (order or unsafe_hash or kw_only or slots or weakref_slot)

    def wrap(c):
        if plain and sys.version_info[:2] in FAST_VERSIONS and _fast_ok(c, frozen):
            return _fast_dataclass(c, eq, frozen)
        return dataclasses.dataclass(c, init=init, repr=repr, eq=eq, order=order, unsafe_hash=unsafe_hash,
                                     frozen=frozen, match_args=match_args, kw_only=kw_only, slots=slots,
                                     weakref_slot=weakref_slot)

    return wrap if cls is None else wrap(cls)


def _fast_ok(cls, frozen: bool) -> bool:
    """Whether `cls` is one the fast path makes as dataclasses would."""
    own = cls.__dict__
    notes = own.get("__annotations__", {})
    return "self" not in notes \
        and not any(hasattr(b, "__dataclass_fields__") for b in cls.__mro__[1:]) \
        and not any(word in str(t) for t in notes.values() for word in _SPECIAL) \
        and not any(isinstance(v, dataclasses.Field) and v.kw_only is True for v in own.values()) \
        and not (frozen and ("__setattr__" in own or "__delattr__" in own)) \
        and not any(n.startswith("__dataclass") or n.startswith("_dc_") for n in notes) \
        and (_FACTORY is not None or not any(isinstance(v, dataclasses.Field) for v in own.values()))


def _fast_dataclass(cls, eq: bool, frozen: bool):
    """`cls` made a dataclass: dataclasses' fields, then the methods it would have generated."""
    own = cls.__dict__
    class_hash = own.get("__hash__", dataclasses.MISSING)
    explicit_hash = not (class_hash is dataclasses.MISSING or (class_hash is None and "__eq__" in own))
    undocumented = not getattr(cls, "__doc__")
    dataclasses.dataclass(cls, init=False, repr=False, eq=False)  # fields, params, __match_args__: no code
    params = cls.__dataclass_params__
    params.init, params.repr, params.eq, params.frozen = True, True, eq, frozen
    flds = dataclasses.fields(cls)
    _set_new(cls, "__init__", _init_fn(cls, flds, frozen))
    _set_new(cls, "__repr__", _repr_fn(tuple(f.name for f in flds if f.repr)))
    if eq:
        _set_new(cls, "__eq__", _eq_fn(_getter(tuple(f.name for f in flds if f.compare))))
    if frozen:
        for fn in _frozen_fns(cls, tuple(f.name for f in flds)):
            _set_new(cls, fn.__name__, fn)
    if eq and not explicit_hash:
        if frozen:
            cls.__hash__ = _qualified(cls, _hash_fn(_getter(tuple(
                f.name for f in flds if (f.compare if f.hash is None else f.hash)))))
        else:
            cls.__hash__ = None
    if undocumented:  # dataclasses' doc: the name and the signature (its own made one of no __init__)
        try:
            cls.__doc__ = cls.__name__ + str(inspect.signature(cls)).replace(" -> None", "")
        except (TypeError, ValueError):
            cls.__doc__ = cls.__name__
    return cls


def _set_new(cls, name: str, fn) -> None:
    """dataclasses' _set_new_attribute: a method the class body defines is kept."""
    if name not in cls.__dict__:
        setattr(cls, name, _qualified(cls, fn))


def _qualified(cls, fn):
    """`fn` named as a method of `cls`."""
    fn.__qualname__ = f"{cls.__qualname__}.{fn.__name__}"
    return fn


def _init_fn(cls, flds, frozen: bool):
    """The __init__ dataclasses would generate, from the template of its shape."""
    kinds = tuple("f" if f.init and f.default_factory is not dataclasses.MISSING else "v" if f.init
                  else "F" if f.default_factory is not dataclasses.MISSING else "" for f in flds)
    post = hasattr(cls, "__post_init__")
    args = [f for f in flds if f.init]
    defaults, seen = [], False
    for f in args:
        if f.default is not dataclasses.MISSING or f.default_factory is not dataclasses.MISSING:
            seen = True
            defaults.append(_FACTORY if f.default_factory is not dataclasses.MISSING else f.default)
        elif seen:
            raise TypeError(f"non-default argument {f.name!r} follows default argument")
    code = _template(frozen, kinds, post)
    names = {f"_dc_a{i}": f.name for i, f in enumerate(flds)} | {f"_dc_n{i}": f.name for i, f in enumerate(flds)}
    code = code.replace(co_varnames=tuple(names.get(n, n) for n in code.co_varnames),
                        co_names=tuple(names.get(n, n) for n in code.co_names),
                        co_consts=tuple(names.get(c, c) if isinstance(c, str) else c for c in code.co_consts))
    cells = {_OBJECT: object, "_dc_factory": _FACTORY} | {f"_dc_d{i}": f.default_factory for i, f in enumerate(flds)}
    fn = types.FunctionType(code, sys.modules[cls.__module__].__dict__ if cls.__module__ in sys.modules else {},
                            "__init__", tuple(defaults) or None,
                            tuple(types.CellType(cells[n]) for n in code.co_freevars))
    fn.__annotations__ = {f.name: f.type for f in args} | {"return": None}
    return fn


def _template(frozen: bool, kinds: tuple[str, ...], post: bool) -> types.CodeType:
    """The code of an __init__ of this shape, names as placeholders (_dc_aI parameters, _dc_nI fields,
    _dc_dI factories): compiled once per shape."""
    key = (frozen, kinds, post)
    if key not in _TEMPLATES:
        params = ["self"] + [f"_dc_a{i}" for i, k in enumerate(kinds) if k in ("v", "f")]  # defaults: __defaults__
        values = {"v": "_dc_a{i}", "f": "_dc_d{i}() if _dc_a{i} is _dc_factory else _dc_a{i}", "F": "_dc_d{i}()"}
        body = [(f"{_OBJECT}.__setattr__(self, '_dc_n{i}', {values[k].format(i=i)})" if frozen
                 else f"self._dc_n{i} = {values[k].format(i=i)}") for i, k in enumerate(kinds) if k]
        body += ["self.__post_init__()"] if post else []
        free = sorted({_OBJECT, "_dc_factory"} | {f"_dc_d{i}" for i, k in enumerate(kinds) if k in ("f", "F")})
        source = (f"def _dc_outer({', '.join(free)}):\n def __init__({', '.join(params)}):\n"
                  + "".join(f"  {line}\n" for line in body or ["pass"]) + " return __init__\n")
        outer = compile(source, "<dataclass>", "exec").co_consts[0]
        _TEMPLATES[key] = next(c for c in outer.co_consts if isinstance(c, types.CodeType))
    return _TEMPLATES[key]


def _getter(names: tuple[str, ...]):
    """A function giving the tuple of these attributes of an object (dataclasses' field tuples)."""
    if len(names) >= 2:
        return operator.attrgetter(*names)
    if names:
        one = operator.attrgetter(names[0])
        return lambda obj: (one(obj),)
    return lambda obj: ()


def _repr_fn(names: tuple[str, ...]):
    """dataclasses' __repr__ (with its guard against recursion)."""
    running: set = set()

    def __repr__(self):
        key = id(self), _thread.get_ident()
        if key in running:
            return "..."
        running.add(key)
        try:
            return self.__class__.__qualname__ + "(" + ", ".join(f"{n}={getattr(self, n)!r}" for n in names) + ")"
        finally:
            running.discard(key)

    return __repr__


def _eq_fn(values):
    """dataclasses' __eq__: the field tuples compared, for two objects of the same class."""
    def __eq__(self, other):
        if other.__class__ is self.__class__:
            return values(self) == values(other)
        return NotImplemented

    return __eq__


def _hash_fn(values):
    """dataclasses' __hash__ of a frozen class: the hash of the field tuple."""
    def __hash__(self):
        return hash(values(self))

    return __hash__


def _frozen_fns(cls, names: tuple[str, ...]):
    """dataclasses' __setattr__ and __delattr__ of a frozen class."""
    def __setattr__(self, name, value):
        if type(self) is cls or name in names:
            raise dataclasses.FrozenInstanceError(f"cannot assign to field {name!r}")
        super(cls, self).__setattr__(name, value)

    def __delattr__(self, name):
        if type(self) is cls or name in names:
            raise dataclasses.FrozenInstanceError(f"cannot delete field {name!r}")
        super(cls, self).__delattr__(name)

    return __setattr__, __delattr__
