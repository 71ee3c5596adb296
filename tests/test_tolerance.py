"""The tolerance helpers of tests/tolerance.py fail where they must: a decision may differ only
at a pose within a few ulp of its threshold, a value only by the ulp it allows."""

from __future__ import annotations

import numpy as np
import pytest

from tolerance import EPS, assert_decisions_agree, assert_rel_close, assert_ulp_close

# compares numerical code paths: .ci/portable runs it again with another machine's rounding
pytestmark = pytest.mark.numerics


def _decide(X):
    return np.asarray(X)[:, 0] < 0.1


def test_a_decision_may_differ_only_within_rounding_of_its_threshold():
    P = np.array([[0.1, 0.0, 0.0], [0.05, 0.2, 0.0], [np.nextafter(0.1, 0.0), 0.0, 0.0]])
    want = _decide(P)
    got = want.copy()
    got[0] = True                      # exactly on the threshold: the other answer is 1 ulp away
    got[2] = False                     # 1 ulp below it
    assert_decisions_agree(got, want, P, _decide)
    got[1] = False                     # 0.05 is far from 0.1: a real disagreement
    with pytest.raises(AssertionError, match="pose 1"):
        assert_decisions_agree(got, want, P, _decide)
    far = np.array([[0.1 + 1e-15, 0.0, 0.0]])     # ~70 ulp above: beyond 4 ulp
    with pytest.raises(AssertionError):
        assert_decisions_agree(np.array([True]), _decide(far), far, _decide)


def test_ulp_and_relative_tolerances_are_as_tight_as_they_say():
    x = np.array([0.3, -2.0, 1e-13])
    assert_ulp_close(x + 4 * EPS * 2.0 * np.array([0, 1, 0]), x)         # 4 ulp of 2.0
    with pytest.raises(AssertionError):
        assert_ulp_close(x + 5 * EPS * 2.0 * np.array([0, 1, 0]), x)
    # small entries are held to ulp of the largest one, the scale they were computed at
    assert_ulp_close(x + np.array([0, 0, 2 * EPS]), x)
    assert_rel_close(x * (1 + 0.9e-12), x)
    with pytest.raises(AssertionError):
        assert_rel_close(x + np.array([0, 3e-12, 0]), x)
