"""A pruned run's bone set taken from its label's (`BoneSet.of_owners`: rows and columns of the label's
tables) is `BoneSet.of` of its bones, bit for bit: the skin's weights are those of the sets made whole."""
from __future__ import annotations

import numpy as np
import pytest

from lazyrig.skin.gaussian import BoneSet, _inner_joints, _joined_ends, body_bones
from lazyrig.skin.roots import limb_of_joint, root_pairs
from lazyrig.skin.ties import bent_ends
from test_skin_prune import _body

FIELDS = ("cols", "a", "b", "starts", "owners", "length", "cap", "share", "ends", "limb", "ties")


def _every(pos, parents, roles, roots):
    """Every bone of the figure as `skin_vertices` reads them (by owner, joined ends, limb pairs, bent ends)."""
    child, owner, a, b = body_bones(pos, parents)
    order = np.argsort(owner, kind="stable")
    inner = _inner_joints(parents, roles)
    ends = _joined_ends(child, owner, roots)[order]
    ties = bent_ends(child, owner, a, b, parents, inner)[order]
    args = (a[order], b[order], owner[order])
    rest = (inner, ends, root_pairs(parents, roots), limb_of_joint(parents, roots), ties)
    return args, rest


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_a_set_of_owners_is_of_of_its_bones(seed):
    """Random owner subsets (one owner, all, none left out, of a label's set too): every field bit for bit."""
    rng = np.random.default_rng(seed)
    args, rest = _every(*_body())
    label = np.sort(rng.choice(len(args[0]), len(args[0]) - 7, replace=False))
    for cols in (np.arange(len(args[0])), label):
        whole = BoneSet.of(*args, cols, *rest)
        assert (whole.widths > 1).any()  # owners with several bones (a hand's three fingers)
        for keep in [rng.random(len(whole.owners)) < p for p in (0.3, 0.7, 1.0)] + [np.eye(len(whole.owners), dtype=bool)[3]]:
            got = whole.of_owners(keep)
            want = BoneSet.of(*args, whole.cols[np.repeat(keep, whole.widths)], *rest)
            for name in FIELDS:
                assert np.array_equal(getattr(got, name), getattr(want, name)), name
                assert getattr(got, name).dtype == getattr(want, name).dtype, name
