"""The expected error of every filled span, including gaps without room for a same-length
pseudo-gap (issue 10, err-honest)."""

from __future__ import annotations

import numpy as np
import pytest

from skelfix import Motion, skeletons
from skelfix.expected_error import expected_errors, own_pseudo_fills, pseudo_gap_errors
from skelfix.filling import get_method

FPS = 30.0


def _take(n: int, seed: int = 0):
    """A body swaying as a whole (neighbouring joints move alike, as in a real take), each joint
    with a little motion of its own."""
    sk = skeletons.get("kinect_v1")
    t = np.arange(n) / FPS
    rng = np.random.default_rng(seed)
    base = rng.normal(size=(1, sk.n_joints, 3)) * 0.3
    sway = np.stack([0.15 * np.sin(2 * np.pi * 0.5 * t), 0.05 * np.sin(2 * np.pi * 0.9 * t + 1.0),
                     0.08 * np.cos(2 * np.pi * 0.5 * t)], axis=1)
    own = rng.uniform(0.0, 0.02, (1, sk.n_joints, 3)) * np.sin(
        2 * np.pi * 1.3 * t[:, None, None] + rng.uniform(0, 6.3, (1, sk.n_joints, 3)))
    return sk, t, base + sway[:, None, :] + own


def _long_gap_in_a_short_take():
    # 100 frames, a 40-frame gap at 30..70: a same-length pseudo-gap needs 30..70 shifted by 44
    # frames (plus its edge frames) inside the take, which neither side has; 30 frames (3/4) after
    # it do fit (74..104 does not, 20 frames (1/2) at 74..94 does)
    sk, t, truth = _take(100)
    cut = np.zeros(truth.shape[:2], dtype=bool)
    cut[30:70, 7] = True
    pos = truth.copy()
    pos[cut] = np.nan
    return sk, t, truth, pos, cut


@pytest.mark.parametrize("method", ["linear", "pchip"])
def test_a_gap_without_room_for_its_length_is_measured_on_shorter_pseudo_gaps(method):
    sk, t, truth, pos, cut = _long_gap_in_a_short_take()
    m = Motion(positions=pos, time=t, skeleton=sk)
    fm = get_method(method)
    (e,) = expected_errors(m, cut, fm, constrain=False)
    # before: no same-length pseudo-gap and no other gap in the take -> no estimate at all
    assert e["expected_error_from"] == "shorter pseudo-gaps beside it"
    assert e["n_pseudo_gaps"] >= 1 and e["expected_error_mm"] is not None
    ((j, a, b),), (spans,) = pseudo_gap_errors(m, cut, fm, constrain=False)
    assert (j, a, b) == (7, 30, 70)
    assert spans and all(pb - pa < b - a and (pa >= b + 4 or pb <= a - 4) for pa, pb, _e in spans)
    # the estimate is of the right size: the actual error of the fill, within a factor of two
    est = fm.fill_array(pos.copy(), t, fillable=cut, skeleton=sk)
    actual = 1000 * np.linalg.norm(est[cut] - truth[cut], axis=1).mean()
    assert 0.5 * actual < e["expected_error_mm"] < 2.0 * actual


def test_average_hands_over_its_fills_of_the_shorter_pseudo_gaps():
    """``average`` scores such a gap on the same shorter pseudo-gaps: its own fills of them are
    used (nothing run again), and with one candidate they are that candidate's fills."""
    sk, t, truth, pos, cut = _long_gap_in_a_short_take()
    m = Motion(positions=pos, time=t, skeleton=sk)
    avg = get_method("average", candidates=("pchip",))
    est = avg.fill_array(pos.copy(), t, fillable=cut, skeleton=sk)
    wrote = cut & np.isfinite(est).all(axis=2)
    own = own_pseudo_fills(avg, pos, wrote)
    assert own is not None
    (_g,), (spans,) = pseudo_gap_errors(m, wrote, get_method("pchip"), constrain=False)
    for pa, pb, _e in spans:
        assert np.isfinite(own[pa:pb, 7]).all()      # every shorter pseudo-gap was handed over
    (got,) = expected_errors(m, wrote, avg, constrain=False)
    (ref,) = expected_errors(m, wrote, get_method("pchip"), constrain=False)
    assert got["expected_error_from"] == "shorter pseudo-gaps beside it"
    assert got["expected_error_mm"] == pytest.approx(ref["expected_error_mm"], rel=1e-9)
