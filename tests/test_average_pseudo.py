"""``average`` hands its own pseudo-gap fills to the expected-error pass (issue 10, avg-default)."""

from __future__ import annotations

import numpy as np

from skelfix import Motion, skeletons
from skelfix.expected_error import expected_errors, own_pseudo_fills, pseudo_gap_errors
from skelfix.filling import get_method
from skelfix.filling.average import Average
from skelfix.pipeline import repair


def _take(n: int = 200, seed: int = 0):
    sk = skeletons.get("kinect_v1")
    t = np.arange(n) / 30
    rng = np.random.default_rng(seed)
    base = rng.normal(size=(1, sk.n_joints, 3)) * 0.3
    amp = rng.uniform(0.05, 0.2, (1, sk.n_joints, 3))
    ph = rng.uniform(0, 6.3, (1, sk.n_joints, 3))
    pos = base + amp * np.sin(2 * np.pi * 0.6 * t[:, None, None] + ph) + 0.02 * np.sin(
        2 * np.pi * 2.1 * t[:, None, None] + 2 * ph)
    return sk, t, pos


def _cut(pos, spans):
    fill = np.zeros(pos.shape[:2], dtype=bool)
    for j, a, b in spans:
        fill[a:b, j] = True
    out = pos.copy()
    out[fill] = np.nan
    return out, fill


SPANS = [(3, 60, 70), (7, 100, 106), (11, 40, 55), (15, 150, 158)]


def _by_gap(es):
    return {(e["joint"], e["start"]): e["expected_error_mm"] for e in es}


def test_one_candidate_average_gives_the_candidates_own_expected_errors():
    # an average of pchip alone is pchip; its pseudo-gap fills (from the scoring it already did)
    # must give the expected errors that running pchip on the pseudo-gaps gives
    sk, t, truth = _take()
    pos, fill = _cut(truth, SPANS)
    m = Motion(positions=pos, time=t, skeleton=sk)
    avg = get_method("average", candidates=("pchip",))
    est = avg.fill_array(pos.copy(), t, fillable=fill, skeleton=sk)
    wrote = fill & np.isfinite(est).all(axis=2)
    assert own_pseudo_fills(avg, pos, wrote) is not None
    got = _by_gap(expected_errors(m, wrote, avg, constrain=False))
    # (average's own fills are one pseudo-gap a side: OWN_PER_SIDE)
    ref = _by_gap(expected_errors(m, wrote, get_method("pchip"), constrain=False, per_side=1))
    assert got.keys() == ref.keys() and len(got) == len(SPANS)
    for k in ref:
        assert ref[k] > 0.5
        np.testing.assert_allclose(got[k], ref[k], rtol=1e-9)
    # with the constraint too
    got_c = _by_gap(expected_errors(m, wrote, avg))
    ref_c = _by_gap(expected_errors(m, wrote, get_method("pchip"), per_side=1))
    for k in ref_c:
        np.testing.assert_allclose(got_c[k], ref_c[k], rtol=1e-9)


def test_the_hook_is_only_used_for_the_fill_that_made_it():
    sk, t, truth = _take()
    pos, fill = _cut(truth, SPANS)
    avg = get_method("average", candidates=("pchip", "linear"))
    avg.fill_array(pos.copy(), t, fillable=fill, skeleton=sk)
    assert avg.pseudo_fills(pos, fill) is not None
    other = pos.copy()
    other[5, 2] += 1e-6                       # another take
    assert avg.pseudo_fills(other, fill) is None
    less = fill.copy()
    less[60:70, 3] = False                    # another mask
    assert avg.pseudo_fills(pos, less) is None
    assert own_pseudo_fills(get_method("pchip"), pos, fill) is None   # other methods: rerun


def test_each_pseudo_gap_is_weighed_without_its_own_error(monkeypatch):
    # two candidates, each exact on one side of the gap and 50 mm off on the other: the real gap
    # weighs them equally, but a pseudo-gap weighed with its own error would pick the candidate
    # that is exact there (expected error ~0). Left out, it is weighed by the other side's, where
    # the other candidate wins: its fill is 50 mm off.
    sk, t, truth = _take()
    j, a, b = 7, 100, 110
    pos, fill = _cut(truth, [(j, a, b)])
    off = np.array([0.05, 0.0, 0.0])

    def fake(self, name, p, tm, want, skel):
        out = np.full(p.shape, np.nan)
        rows = np.arange(p.shape[0])
        before = (rows < a)[:, None, None]
        good_here = before if name == "linear" else ~before
        est = np.where(good_here, truth, truth + off)
        out[want] = est[want]
        return out

    monkeypatch.setattr(Average, "_call", fake)
    avg = get_method("average", candidates=("linear", "pchip"))
    est = avg.fill_array(pos.copy(), t, fillable=fill, skeleton=sk)
    # the real gap: equal scores, equal weights (half the offset on the gap, faded onto the
    # edge-matched combination: both are edge-matched, so no fade)
    np.testing.assert_allclose(est[a:b, j], truth[a:b, j] + off / 2, atol=1e-12)
    pf = avg.pseudo_fills(pos, fill)
    assert pf is not None
    arr = pf.array(pos.shape)
    got = arr[pf.rows, pf.cols] - truth[pf.rows, pf.cols]
    assert pf.rows.size == 2 * (b - a)
    np.testing.assert_allclose(got, np.broadcast_to(off, got.shape), atol=1e-12)
    m = Motion(positions=pos, time=t, skeleton=sk)
    gaps_, errs = pseudo_gap_errors(m, fill, avg, constrain=False)
    assert gaps_ == [(j, a, b)] and len(errs[0]) == 2
    np.testing.assert_allclose([e for _pa, _pb, e in errs[0]], [0.05, 0.05], atol=1e-12)


def test_repair_with_average_fills_once(monkeypatch):
    # the expected-error pass takes the average's own pseudo-gap fills: the average runs once
    sk, t, truth = _take()
    pos, _ = _cut(truth, SPANS)
    calls = []
    orig = Average._fill

    def spy(self, *args):
        calls.append(1)
        return orig(self, *args)

    monkeypatch.setattr(Average, "_fill", spy)
    m = Motion(positions=pos, time=t, skeleton=sk)
    _, rep = repair(m, method="average", method_params={"candidates": ("pchip", "linear", "spline")})
    assert len(calls) == 1
    filled = rep.to_dict()["filled"]
    assert len(filled) == len(SPANS)
    assert all(f["expected_error_from"] == "pseudo-gaps beside it" and f["expected_error_mm"] > 0
               for f in filled)


def test_an_exact_candidate_gives_an_expected_error_of_about_zero():
    # every joint fixed in a turning, walking body frame: rigid fill is exact on every gap and
    # pseudo-gap, the interpolants are not; the average's own pseudo-gap fills say so
    sk = skeletons.get("azure_kinect")
    rng = np.random.default_rng(0)
    local = rng.normal(0, 0.3, (sk.n_joints, 3))
    n = 150
    t = np.arange(n) / 30.0
    ang = 1.5 * t + 0.6 * np.sin(2.3 * t)
    c, s = np.cos(ang), np.sin(ang)
    rot = np.zeros((n, 3, 3))
    rot[:, 0, 0], rot[:, 0, 2], rot[:, 2, 0], rot[:, 2, 2] = c, s, -s, c
    rot[:, 1, 1] = 1.0
    truth = np.einsum("nij,kj->nki", rot, local) + np.stack([0.4 * t, 0 * t, 0.1 * t**2], 1)[:, None]
    pos, fill = _cut(truth, [(7, 60, 75), (14, 40, 46), (22, 100, 112)])
    avg = get_method("average", candidates=("linear", "pchip", "rigid"))
    avg.fill_array(pos.copy(), t, fillable=fill, skeleton=sk)
    m = Motion(positions=pos, time=t, skeleton=sk)
    got = expected_errors(m, fill, avg, constrain=False)
    assert avg.pseudo_fills(pos, fill) is not None and len(got) == 3
    assert all(e["n_pseudo_gaps"] == 2 and e["expected_error_mm"] < 1e-6 for e in got)
    lin = expected_errors(m, fill, get_method("linear"), constrain=False)
    assert min(e["expected_error_mm"] for e in lin) > 1.0
