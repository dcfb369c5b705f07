"""``average`` on a take with many gaps per class: every candidate weighs on every gap (issue 10, avg-gate).

A candidate scored on a class's probes only must weigh on the class's other gaps by its class score,
in the same currency as the local candidates' scores there, never count as failing for want of
evidence beside the gap.
"""

from __future__ import annotations

import numpy as np

from skelfix import Motion, skeletons
from skelfix.expected_error import expected_errors
from skelfix.filling import get_method
from skelfix.filling.average import Average, _pool_logs, class_of, gap_log_scores, probe_gaps


def _low_rank(n: int = 1200, seed: int = 0, noise: float = 0.002):
    """Every coordinate a mix of three slow latent sines plus 2 mm noise: PCA from the other joints
    is about 2.5x better than PCHIP on 10-frame gaps, within ``prune`` (so the class keeps both)."""
    sk = skeletons.get("azure_kinect")
    rng = np.random.default_rng(seed)
    t = np.arange(n) / 30
    lat = np.stack([np.sin(2 * np.pi * f * t + p)
                    for f, p in zip(rng.uniform(0.3, 0.5, 3), rng.uniform(0, 6, 3), strict=True)], 1)
    mix = rng.normal(0, 0.1, (3, sk.n_joints, 3))
    base = rng.normal(0, 0.3, (sk.n_joints, 3))
    pos = base + np.einsum("nl,ljc->njc", lat, mix) + rng.normal(0, noise, (n, sk.n_joints, 3))
    return sk, t, pos


def _cut(truth, spans):
    fill = np.zeros(truth.shape[:2], dtype=bool)
    for j, a, b in spans:
        fill[a:b, j] = True
    pos = truth.copy()
    pos[fill] = np.nan
    return pos, fill


SPANS = [(7, a, a + 10) for a in range(40, 1150, 40)]      # 28 gaps of one joint and length band


def _per_gap(est, truth):
    return np.array([np.linalg.norm(est[a:b, j] - truth[a:b, j], axis=1).mean() for j, a, b in SPANS])


def test_the_non_probe_gaps_follow_a_pose_space_candidate_that_wins_the_class():
    sk, t, truth = _low_rank()
    pos, fill = _cut(truth, SPANS)
    est = {c: get_method(c).fill_array(pos.copy(), t, fillable=fill, skeleton=sk) for c in ("pchip", "pca")}
    pchip, pca = _per_gap(est["pchip"], truth), _per_gap(est["pca"], truth)
    assert pca.mean() < 0.5 * pchip.mean()                   # pca wins the class clearly ...
    cls = class_of(np.array([j for j, _a, _b in SPANS]), np.array([b - a for _j, a, b in SPANS]))
    assert np.unique(cls).size == 1
    avg = get_method("average", candidates=("pchip", "pca"))
    probe = probe_gaps(cls, np.ones(len(SPANS), dtype=bool), avg.probe)
    assert 0 < probe.sum() < len(SPANS)                      # ... scored on 8 probes of 28 gaps
    got = avg.fill_array(pos.copy(), t, fillable=fill, skeleton=sk)
    # pca, nearly alone: the edge blend shifts it toward pchip (the edge-continuous candidate) only
    # by pchip's few per cent of the weight (avg-edge; it was shifted all the way before)
    off, dev = [], []
    for j, a, b in SPANS:
        d = est["pchip"][a:b, j] - est["pca"][a:b, j]
        off.append(np.linalg.norm(got[a:b, j] - est["pca"][a:b, j], axis=1).mean())
        dev.append(np.linalg.norm(d, axis=1).mean())
    off_, dev_ = np.array(off), np.array(dev)
    err = _per_gap(got, truth)
    # every gap, the probes and the others alike, follows pca: within a few per cent of the
    # distance between the two candidates, and far better than pchip
    for sel in (probe, ~probe):
        assert off_[sel].mean() < 0.1 * dev_[sel].mean()
        assert err[sel].mean() < 0.75 * pchip[sel].mean()


def test_the_expected_error_follows_the_same_rule():
    # the leave-one-out pseudo-gap fills weigh pca on the non-probe gaps too: the expected error
    # drops below pchip's (at 89dcdc7 it was pchip's: the pseudo-gaps were filled by pchip alone)
    # and stays near the average's actual error
    sk, t, truth = _low_rank()
    pos, fill = _cut(truth, SPANS)
    m = Motion(positions=pos, time=t, skeleton=sk)
    avg = get_method("average", candidates=("pchip", "pca"))
    actual = _per_gap(avg.fill_array(pos.copy(), t, fillable=fill, skeleton=sk), truth) * 1e3
    assert avg.pseudo_fills(pos, fill) is not None
    exp_avg = np.array([e["expected_error_mm"] for e in expected_errors(m, fill, avg, constrain=False)])
    exp_pchip = np.array([e["expected_error_mm"]
                          for e in expected_errors(m, fill, get_method("pchip"), constrain=False)])
    assert exp_avg.size == exp_pchip.size == len(SPANS)
    assert np.median(exp_avg) < 0.85 * np.median(exp_pchip)
    assert 0.7 < np.median(exp_avg) / np.median(actual) < 1.4


def test_missing_evidence_is_not_a_failure_and_shares_the_class_currency():
    # one class, candidates 0 (local) and 1 (not local); gap 0 a probe (both scored: 1 is 2x
    # better), gap 1 not (only 0 scored). Gap 1's score for 1 is its class score, 1; candidate 0
    # there is worth what the class says relative to the best overall: 2x, not 1x (best local)
    err = np.array([[2.0, 1.0], [3.0, np.nan]])
    tried = np.array([[True, True], [True, False]])
    local = np.array([True, False])
    cls = np.zeros(2, dtype=np.int64)
    L, clog = gap_log_scores(err, tried, cls, np.ones(2, dtype=bool), local, tried.all(axis=1))
    np.testing.assert_allclose(L, [[np.log(2.0), 0.0], [np.log(2.0), np.nan]])
    np.testing.assert_allclose(clog, [[np.log(2.0), 0.0]])
    sc = np.exp(_pool_logs(L, clog[cls], np.array([2, 2]), 2.0))
    np.testing.assert_allclose(sc, [[2.0, 1.0], [2.0, 1.0]])
    # a candidate that was run and failed still counts as failing
    err_f = np.array([[2.0, np.nan], [3.0, np.nan]])
    L_f, _ = gap_log_scores(err_f, tried, cls, np.ones(2, dtype=bool), local, tried.all(axis=1))
    assert L_f[0, 1] > np.log(100.0) and np.isnan(L_f[1, 1])



def test_a_candidate_with_a_negligible_share_on_the_probes_is_not_run_on_the_class(monkeypatch):
    # linear and pchip 10 mm off, kalman 29 mm off (inside prune=3): kalman's weight is
    # (10/29)^4 / (2 + (10/29)^4) = 0.7 % of the class's; with min_share=0.01 it is scored on the
    # probes and never run on the real gaps, with min_share=0 it is run and weighs
    sk, t, truth = _low_rank(n=600)
    spans = [(7, a, a + 10) for a in range(40, 560, 40)]
    pos, fill = _cut(truth, spans)
    off = {"linear": 0.010, "pchip": 0.010, "kalman": 0.029}
    calls: list[tuple[str, int]] = []

    def fake(self, name, p, tm, want, skel):
        calls.append((name, int(want.sum())))
        out = np.full(p.shape, np.nan)
        out[want] = truth[want] + np.array([off[name], 0.0, 0.0])
        return out

    monkeypatch.setattr(Average, "_call", fake)
    cands = ("linear", "pchip", "kalman")
    for share, runs_real in ((0.01, False), (0.0, True)):
        calls.clear()
        got = get_method("average", candidates=cands, min_share=share).fill_array(
            pos.copy(), t, fillable=fill, skeleton=sk)
        kal = [w for nm, w in calls if nm == "kalman"]
        assert kal[0] == 8 * 2 * 10                      # scored on the 8 probes' pseudo-gaps
        assert (int(fill.sum()) in kal) is runs_real     # the real gaps
        w_k = (got[fill][:, 0] - truth[fill][:, 0] - 0.010) / 0.019
        np.testing.assert_allclose(w_k, 0.0 if not runs_real else w_k[0], atol=1e-12)
        assert bool(w_k[0] > 0.001) is runs_real
