"""Frozen records (lazyrig.records): the stages' thresholds objects behave as frozen dataclasses did."""
from __future__ import annotations

import dataclasses

import pytest

from lazyrig.records import FrozenRecordError, frozen_record, record_fields, replaced


@frozen_record
class Tuning:
    """Two numbers and a tuple."""

    reach: float = 0.5  # a length
    steps: int = 3  # a count
    levels: tuple = (0.1, 0.2)  # heights


@dataclasses.dataclass(frozen=True)
class TuningDataclass:
    reach: float = 0.5
    steps: int = 3
    levels: tuple = (0.1, 0.2)


def test_defaults_overrides_and_fields():
    t = Tuning(steps=5)
    assert (t.reach, t.steps, t.levels) == (0.5, 5, (0.1, 0.2))
    assert Tuning().steps == 3  # an override does not touch the class's default
    assert record_fields(t) == record_fields(Tuning) == ("reach", "steps", "levels")
    with pytest.raises(TypeError, match="unknown fields: step"):
        Tuning(step=5)


def test_frozen():
    t = Tuning()
    with pytest.raises(FrozenRecordError):
        t.reach = 1.0
    with pytest.raises(AttributeError):  # as a frozen dataclass's FrozenInstanceError is one
        del t.steps
    assert t.reach == 0.5


def test_equality_hash_repr_and_replaced_as_a_dataclass():
    a, b = Tuning(), Tuning(reach=0.5)
    assert a == b and hash(a) == hash(b) and a != Tuning(reach=0.6)
    assert a.__eq__(TuningDataclass()) is NotImplemented
    assert repr(Tuning(steps=4)).removeprefix("Tuning") == repr(TuningDataclass(steps=4)).removeprefix("TuningDataclass")
    c = replaced(Tuning(steps=4), reach=0.25)
    assert (c.reach, c.steps, c.levels) == (0.25, 4, (0.1, 0.2))


def test_a_field_without_default_is_refused():
    with pytest.raises(TypeError, match="without a default: bare"):
        @frozen_record
        class Broken:
            bare: float


def test_the_stages_thresholds_are_frozen_records():
    """Every field of the stages' thresholds keeps its documented default (the class body's value)."""
    from lazyrig.animate.thresholds import ANIMATE_THRESHOLDS
    from lazyrig.fit.thresholds import FIT_THRESHOLDS
    from lazyrig.mesh.thresholds import MESH_THRESHOLDS
    from lazyrig.skin.thresholds import SKIN_THRESHOLDS
    for record in (ANIMATE_THRESHOLDS, FIT_THRESHOLDS, MESH_THRESHOLDS, SKIN_THRESHOLDS):
        names = record_fields(record)
        assert len(names) == len(set(names)) > 5
        assert all(getattr(record, n) == type(record).__dict__[n] for n in names)
        with pytest.raises(AttributeError):
            setattr(record, names[0], None)


def test_pickled_and_copied_records_are_equal():
    """Batch workers receive records by pickle (dask): a copy equals its original, overrides kept."""
    import copy
    import pickle
    t = Tuning(steps=7)
    for c in (pickle.loads(pickle.dumps(t)), copy.deepcopy(t), copy.copy(t)):
        assert c == t and c.steps == 7 and c.__dict__ == {"steps": 7}
