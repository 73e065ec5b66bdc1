"""`pull_inside.bisect_inside` (every midpoint of LEVELS_PER_TEST bisection steps asked in one
inside test, the first with the points all the way) against one inside test per step, the form it
replaces: the same fractions to the bit, the same answer at fraction 1, and fewer inside tests."""
from __future__ import annotations

import numpy as np
import pytest

from lazyrig.fit import pull_inside


class _Ball:
    """A pointwise inside test (points within a wobbly ball), counting its calls."""

    def __init__(self):
        self.calls = 0

    def __call__(self, points: np.ndarray) -> np.ndarray:
        self.calls += 1
        p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
        r = np.linalg.norm(p, axis=1)
        return r < 1.0 + 0.3 * np.sin(7.0 * p[:, 0]) * np.cos(5.0 * p[:, 1])


def _stepwise(inside_test, start, targets, steps):
    """The bisection one step (one inside test) at a time, then the point all the way."""
    lo, hi = np.zeros(len(start)), np.ones(len(start))
    for _ in range(steps):
        mid = 0.5 * (lo + hi)
        ok = inside_test(start + mid[:, None] * (targets - start))
        hi, lo = np.where(ok, mid, hi), np.where(ok, lo, mid)
    return hi, inside_test(start + 1.0 * (targets - start))


@pytest.mark.parametrize("levels", [1, 2, 3, 4])
@pytest.mark.parametrize("steps", [0, 1, 2, 5, 8, 9])
def test_batched_bisection_has_the_stepwise_bits(monkeypatch, levels, steps):
    monkeypatch.setattr(pull_inside, "LEVELS_PER_TEST", levels)
    rng = np.random.default_rng(steps * 10 + levels)
    start = rng.normal(size=(40, 3)) * 2.0
    targets = rng.normal(size=(40, 3)) * 0.3
    want_hi, want_end = _stepwise(_Ball(), start, targets, steps)
    ball = _Ball()
    hi, end = pull_inside.bisect_inside(ball, start, targets, steps)
    assert hi.tobytes() == want_hi.tobytes() and np.array_equal(end, want_end)
    assert ball.calls == max(1, -(-steps // levels))  # the point all the way rides with the first test
