"""``average``'s extra evidence (issue 10, avg-rows): more pseudo-gaps a side (``per_side``) and the
gap's own frames on a neighbouring joint (``proxy``).

The expected error's pseudo-gap fills (:meth:`Average.pseudo_fills`) must stay on the pseudo-gaps
the expected error hides (one a side, :func:`skelfix.filling.auto.pseudo_spans`), whatever extra
pseudo-gaps the weights were scored on, and each must be weighed without its own error.
"""

from __future__ import annotations

import numpy as np
import pytest

from skelfix import skeletons
from skelfix.filling import get_method
from skelfix.filling.auto import pseudo_spans
from skelfix.filling.average import Average


def _take(n: int = 400, seed: int = 0):
    sk = skeletons.get("azure_kinect")
    t = np.arange(n) / 30
    rng = np.random.default_rng(seed)
    base = rng.normal(size=(1, sk.n_joints, 3)) * 0.3
    amp = rng.uniform(0.05, 0.2, (1, sk.n_joints, 3))
    ph = rng.uniform(0, 6.3, (1, sk.n_joints, 3))
    pos = base + amp * np.sin(2 * np.pi * 0.6 * t[:, None, None] + ph) + 0.02 * np.sin(
        2 * np.pi * 2.1 * t[:, None, None] + 2 * ph) + rng.normal(0, 0.001, (n, sk.n_joints, 3))
    return sk, t, pos


SPANS = [(7, 100, 106), (13, 200, 210), (20, 300, 304)]   # wrist, elbow, ankle


def _cut(pos, spans):
    fill = np.zeros(pos.shape[:2], dtype=bool)
    for j, a, b in spans:
        fill[a:b, j] = True
    out = pos.copy()
    out[fill] = np.nan
    return out, fill


def _run(**kw):
    sk, t, truth = _take()
    pos, fill = _cut(truth, SPANS)
    avg = Average(candidates=("pchip", "linear", "spline"), **kw)
    avg.__dict__["_want_trace"] = True
    est = avg.fill_array(pos.copy(), t, fillable=fill, skeleton=sk)
    return sk, pos, fill, truth, avg, est


@pytest.mark.parametrize("kw", [{"per_side": 3}, {"proxy": True}, {"per_side": 2, "proxy": True}])
def test_extra_pseudo_gaps_are_scored_but_the_pseudo_fills_stay_on_the_expected_errors_own(kw):
    sk, pos, fill, truth, avg, est = _run(**kw)
    tr = avg.__dict__["_trace"]
    n_sp = np.bincount(tr["sp_gap"], minlength=len(SPANS))
    assert (n_sp > 2).all()                       # more than one a side was scored
    if kw.get("proxy"):
        px = tr["sp_px"]
        assert px.sum() == len(SPANS)             # one proxy per gap: the gap's frames, its mirror
        mirror = {int(x): int(y) for p in sk.symmetric_pairs for x, y in (p, p[::-1])}
        for r in np.flatnonzero(px):
            j, a, b = tr["gaps"][tr["sp_gap"][r]]
            assert (tr["sp_a"][r], tr["sp_b"][r]) == (a, b)
            assert set(tr["s_cols"][tr["s_span"] == r].tolist()) == {mirror[j]}
    pf = avg.pseudo_fills(pos, fill)
    assert pf is not None and pf.rows.size
    _, _, mask1 = pseudo_spans(~np.isnan(pos[..., 0]), fill, 1)
    assert mask1[pf.rows, pf.cols].all()          # only the expected error's pseudo-gaps ...
    assert pf.rows.size == mask1.sum()            # ... and all of them
    # the real fill is finite and close to the truth (a smooth take)
    assert np.isfinite(est[fill]).all()
    assert np.linalg.norm(est[fill] - truth[fill], axis=1).mean() < 0.01


def test_one_a_side_without_proxy_is_the_default_rule():
    _, _, _, _, avg, est = _run()
    _, _, _, _, avg1, est1 = _run(per_side=1, proxy=False)
    np.testing.assert_array_equal(est, est1)
    assert np.bincount(avg.__dict__["_trace"]["sp_gap"]).max() <= 2


def test_the_pseudo_fills_leave_their_own_error_out_with_more_pseudo_gaps(monkeypatch):
    # "linear" made exact on every pseudo-gap but one, 5 cm off on that one: that pseudo-gap's own
    # fill must be weighed by the others (linear, exact there: it takes linear's 5 cm error), not
    # by its own error too (which would hand it to pchip)
    sk, t, truth = _take()
    pos, fill = _cut(truth, SPANS[:1])
    j, a, b = SPANS[0]
    _, spans, _ = pseudo_spans(~np.isnan(pos[..., 0]), fill, 1)
    pa, pb = spans[0][0]                          # the pseudo-gap just before the gap
    avg = Average(candidates=("pchip", "linear"), per_side=3)
    real = Average._call

    def fake(self, name, p, tt, want, skeleton):
        out = real(self, name, p, tt, want, skeleton)
        if name == "linear":
            out[want] = truth[want]
            bad = np.zeros_like(want)
            bad[pa:pb, j] = want[pa:pb, j]
            out[bad] = truth[bad] + 0.05
        return out

    monkeypatch.setattr(Average, "_call", fake)
    avg.fill_array(pos.copy(), t, fillable=fill, skeleton=sk)
    pf = avg.pseudo_fills(pos, fill)
    assert pf is not None
    got = pf.array(pos.shape)[pa:pb, j]
    assert np.isfinite(got).all()
    np.testing.assert_allclose(got, truth[pa:pb, j] + 0.05, atol=1e-9)


def test_a_candidate_that_fails_on_the_neighbour_at_the_gaps_frames_loses_the_gap(monkeypatch):
    # "linear" made 1 mm off everywhere but the gap's frames, 5 cm off there (on every joint): its
    # own pseudo-gaps make it the best candidate; the neighbour hidden at the gap's frames shows
    # that it fails there
    sk, t, truth = _take()
    spans = SPANS[:1]
    pos, fill = _cut(truth, spans)
    j, a, b = spans[0]
    real = Average._call

    def fake(self, name, p, tt, want, skeleton):
        out = real(self, name, p, tt, want, skeleton)
        if name == "linear":
            out[want] = truth[want] + 0.001
            at = np.zeros_like(want)
            at[a:b] = want[a:b]
            out[at] = truth[at] + 0.05
        return out

    monkeypatch.setattr(Average, "_call", fake)
    err = {}
    for proxy in (False, True):
        est = Average(candidates=("pchip", "linear"), proxy=proxy).fill_array(
            pos.copy(), t, fillable=fill, skeleton=sk)
        err[proxy] = np.linalg.norm(est[fill] - truth[fill], axis=1).mean()
    pchip = get_method("pchip").fill_array(pos.copy(), t, fillable=fill, skeleton=sk)
    e_pchip = np.linalg.norm(pchip[fill] - truth[fill], axis=1).mean()
    assert err[False] > 0.05                      # without the neighbour: linear's 5 cm
    assert err[True] < 2 * e_pchip < 0.2 * err[False]   # with it: about pchip


def test_a_proxy_a_candidate_cannot_fill_is_no_evidence_against_it(monkeypatch):
    # "linear" made exact on the gap's joint (pseudo-gaps and gap) and unable to fill the proxy:
    # the gap is then scored on its own pseudo-gaps (linear wins), not as a failure of linear
    sk, t, truth = _take()
    spans = SPANS[:1]
    pos, fill = _cut(truth, spans)
    j, a, b = spans[0]
    mirror = {int(x): int(y) for p in sk.symmetric_pairs for x, y in (p, p[::-1])}
    real = Average._call

    def fake(self, name, p, tt, want, skeleton):
        out = real(self, name, p, tt, want, skeleton)
        if name == "linear":
            out[want] = truth[want]
            out[a:b, mirror[j]] = np.nan
        return out

    monkeypatch.setattr(Average, "_call", fake)
    avg = Average(candidates=("pchip", "linear"), proxy=True)
    avg.__dict__["_want_trace"] = True
    est = avg.fill_array(pos.copy(), t, fillable=fill, skeleton=sk)
    assert avg.__dict__["_trace"]["sp_px"].sum() == 1
    np.testing.assert_allclose(est[fill], truth[fill], atol=1e-4)
