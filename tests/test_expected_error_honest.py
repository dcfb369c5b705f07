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
    (ref,) = expected_errors(m, wrote, get_method("pchip"), constrain=False, per_side=1)
    assert got["expected_error_from"] == "shorter pseudo-gaps beside it"
    assert got["expected_error_mm"] == pytest.approx(ref["expected_error_mm"], rel=1e-9)


def test_two_pseudo_gaps_a_side_filled_ring_by_ring():
    """Four pseudo-gaps of a gap where there is room (PER_SIDE = 2); those one length away are
    filled as with one a side (the ones further out stay observed meanwhile), and those two
    lengths away in a call of their own."""
    sk, t, truth = _take(300, seed=2)
    cut = np.zeros(truth.shape[:2], dtype=bool)
    cut[140:152, 7] = True
    cut[100:106, 11] = True
    pos = truth.copy()
    pos[cut] = np.nan
    m = Motion(positions=pos, time=t, skeleton=sk)
    fm = get_method("dsra")
    gaps, two = pseudo_gap_errors(m, cut, fm, constrain=False, per_side=2)
    _g1, one = pseudo_gap_errors(m, cut, fm, constrain=False, per_side=1)
    assert [len(es) for es in two] == [4, 4] and [len(es) for es in one] == [2, 2]
    for es1, es2 in zip(one, two, strict=True):
        near = [e for e in es2 if e[:2] in {x[:2] for x in es1}]
        assert near == es1        # the same fills, bit for bit
    # not trivially so: hiding all four at once changes the near ones' fills
    hide = np.zeros_like(cut)
    for (j, _a, _b), es in zip(gaps, two, strict=True):
        for pa, pb, _e in es:
            hide[pa:pb, j] = True
    hid = pos.copy()
    hid[hide] = np.nan
    est = fm.fill_array(hid, t, fillable=hide, skeleton=sk)
    at_once = [float(np.linalg.norm(est[pa:pb, j] - truth[pa:pb, j], axis=1).mean())
               for (j, _a, _b), es in zip(gaps, one, strict=True) for pa, pb, _e in es]
    assert not np.allclose(at_once, [e for es in one for _pa, _pb, e in es], rtol=1e-6, atol=0)


def test_the_takes_noise_is_measured_apart_from_its_motion():
    from skelfix.expected_error import _Spans

    n = 600
    t = np.arange(n) / FPS
    sk = skeletons.get("kinect_v1")
    ang = 2 * np.pi * 1.0 * t
    clean = np.zeros((n, sk.n_joints, 3))
    clean[:, :, 0] = 0.3 * np.cos(ang)[:, None]           # a fast arm: 1.9 m/s, 63 mm a frame
    clean[:, :, 1] = 0.3 * np.sin(ang)[:, None]
    s = 0.002
    noisy = clean + np.random.default_rng(0).normal(scale=s, size=clean.shape)
    got = _Spans(noisy, t, sk.parents).noise()
    np.testing.assert_allclose(got, 1.54 * s, rtol=0.12)   # the median 3-D size of the noise
    assert np.all(_Spans(clean, t, sk.parents).noise() < 0.05 * s)   # the motion is not noise
    # (a one-frame chord would count 6.6 mm of it: the sagitta of the turn over two frames)


def test_difficulty_below_the_noise_is_not_rescaled():
    """A still joint seen with 3 mm of noise: the gap and its pseudo-gaps differ only by noise, so
    their difficulty ratios stay near 1 (with floors of 0.1 mm and 0.01 m/s, the least ones, the
    ratios of two noise values spread far wider)."""
    from skelfix.expected_error import expected_error_parts

    n = 400
    t = np.arange(n) / FPS
    sk = skeletons.get("kinect_v1")
    rng = np.random.default_rng(3)
    pos = rng.normal(size=(1, sk.n_joints, 3)) * 0.3 + rng.normal(scale=0.003, size=(n, sk.n_joints, 3))
    cut = np.zeros((n, sk.n_joints), dtype=bool)
    for a in range(40, 360, 40):
        cut[a:a + 6, 7] = True
    hidden = pos.copy()
    hidden[cut] = np.nan
    parts = expected_error_parts(Motion(positions=hidden, time=t, skeleton=sk), cut,
                                 get_method("linear"), constrain=False)
    ratios = np.array([r for p in parts for _pa, _pb, _e, r in p["pseudo"]])
    assert ratios.size >= 16
    assert np.all((ratios > 0.6) & (ratios < 1.6))
    least = np.array([np.sqrt((p["measures"]["chord"][0] + 1e-4) / (c + 1e-4)
                              * (p["measures"]["speed"][0] + 1e-2) / (v + 1e-2))
                      for p in parts for c, v in zip(p["measures"]["chord"][1:],
                                                     p["measures"]["speed"][1:], strict=True)])
    assert np.abs(np.log(least)).max() > 1.5 * np.abs(np.log(ratios)).max()


def test_average_with_two_rings_hands_over_both():
    """``Average(pseudo_rings=2)`` also fills the pseudo-gaps two lengths away with each gap's own
    weights; with one candidate those are the candidate's fills, so its expected errors are the
    candidate's own with two a side (and its real fill is the same as with one ring)."""
    sk, t, truth = _take(300, seed=4)
    cut = np.zeros(truth.shape[:2], dtype=bool)
    cut[140:152, 7] = True
    cut[100:106, 11] = True
    cut[200:215, 3] = True
    pos = truth.copy()
    pos[cut] = np.nan
    m = Motion(positions=pos, time=t, skeleton=sk)
    avg2 = get_method("average", candidates=("pchip",), pseudo_rings=2)
    est2 = avg2.fill_array(pos.copy(), t, fillable=cut, skeleton=sk)
    avg1 = get_method("average", candidates=("pchip",))
    est1 = avg1.fill_array(pos.copy(), t, fillable=cut, skeleton=sk)
    assert np.array_equal(est1, est2)
    got = expected_errors(m, cut, avg2, constrain=False)
    ref = expected_errors(m, cut, get_method("pchip"), constrain=False, per_side=2)   # two a side
    assert [e["n_pseudo_gaps"] for e in got] == [e["n_pseudo_gaps"] for e in ref] == [4, 4, 4]
    for g, r in zip(got, ref, strict=True):
        assert g["expected_error_mm"] == pytest.approx(r["expected_error_mm"], rel=1e-9)
    # with one ring it measures the nearer two only
    assert [e["n_pseudo_gaps"] for e in expected_errors(m, cut, avg1, constrain=False)] == [2, 2, 2]
