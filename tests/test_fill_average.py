"""``average``: model averaging over registered methods, weighted by pseudo-gap error beside each gap."""

from __future__ import annotations

import numpy as np
import pytest

from skelfix import Motion, ParameterError, fill, skeletons
from skelfix.filling import get_method
from skelfix.filling.average import Average, _chunks, _fallback_spans
from skelfix.flags import runs


def _rigid_body(n: int = 150, seed: int = 0):
    """Every joint fixed in a body frame that turns (at a varying rate) and walks: rigid fill is exact."""
    sk = skeletons.get("azure_kinect")
    rng = np.random.default_rng(seed)
    local = rng.normal(0, 0.3, (sk.n_joints, 3))
    t = np.arange(n) / 30.0
    ang = 1.5 * t + 0.6 * np.sin(2.3 * t)
    c, s = np.cos(ang), np.sin(ang)
    rot = np.zeros((n, 3, 3))
    rot[:, 0, 0], rot[:, 0, 2], rot[:, 2, 0], rot[:, 2, 2] = c, s, -s, c
    rot[:, 1, 1] = 1.0
    pos = np.einsum("nij,kj->nki", rot, local) + np.stack([0.4 * t, 0 * t, 0.1 * t**2], 1)[:, None]
    return sk, t, pos


def _gappy(pos, spans):
    fill = np.zeros(pos.shape[:2], dtype=bool)
    for j, a, b in spans:
        fill[a:b, j] = True
    out = pos.copy()
    out[fill] = np.nan
    return out, fill


def test_an_exact_candidate_is_reproduced():
    sk, t, truth = _rigid_body()
    pos, fill = _gappy(truth, [(7, 60, 75), (14, 40, 46), (22, 100, 112)])
    cands = ("linear", "pchip", "rigid")
    errs = {c: np.abs(get_method(c).fill_array(pos.copy(), t, fillable=fill, skeleton=sk)[fill]
                      - truth[fill]).max() for c in cands}
    assert errs["rigid"] < 1e-9 and errs["linear"] > 1e-3 and errs["pchip"] > 1e-3
    got = get_method("average", candidates=cands).fill_array(pos.copy(), t, fillable=fill, skeleton=sk)
    np.testing.assert_allclose(got[fill], truth[fill], atol=1e-8)
    # the same with the exact candidate last in the run order
    got = get_method("average", candidates=cands[::-1]).fill_array(pos.copy(), t, fillable=fill,
                                                                   skeleton=sk)
    np.testing.assert_allclose(got[fill], truth[fill], atol=1e-8)


def test_weights_follow_the_pseudo_gap_error():
    # the smooth sine is followed much better by a spline than by a straight line: with a power of 1
    # and no pruning both take part, and the blend lies between them, nearer the spline
    sk = skeletons.get("kinect_v1")
    t = np.arange(120) / 30
    truth = np.random.default_rng(1).normal(size=(1, sk.n_joints, 3)) * 0.3 + (
        np.sin(2 * np.pi * 0.7 * t)[:, None, None] * np.array([0.2, 0.1, 0.05]))
    pos, fill = _gappy(truth, [(5, 50, 60)])
    lin, spl = (get_method(c).fill_array(pos.copy(), t, fillable=fill, skeleton=sk)[fill]
                for c in ("linear", "spline"))
    got = get_method("average", candidates=("linear", "spline"), power=1.0, prune=1e6).fill_array(
        pos.copy(), t, fillable=fill, skeleton=sk)[fill]
    # got = w_l * lin + w_s * spl with w_l + w_s = 1: recover w_s
    ws = float(np.sum((got - lin) * (spl - lin)) / np.sum((spl - lin) ** 2))
    np.testing.assert_allclose(got, lin + ws * (spl - lin), atol=1e-12)
    assert 0.5 < ws < 1.0
    hard = get_method("average", candidates=("linear", "spline"), power=8.0, prune=1e6).fill_array(
        pos.copy(), t, fillable=fill, skeleton=sk)[fill]
    wh = float(np.sum((hard - lin) * (spl - lin)) / np.sum((spl - lin) ** 2))
    assert ws < wh <= 1.0


def test_a_clear_loser_is_pruned_and_not_run_on_the_gap(monkeypatch):
    sk, t, truth = _rigid_body()
    pos, fill = _gappy(truth, [(7, 60, 75)])
    calls: list[tuple[str, int]] = []
    orig = Average._call

    def spy(self, name, p, tm, want, skel):
        calls.append((name, int(want.sum())))
        return orig(self, name, p, tm, want, skel)

    monkeypatch.setattr(Average, "_call", spy)
    got = get_method("average", candidates=("rigid", "linear"), prune=3.0).fill_array(
        pos.copy(), t, fillable=fill, skeleton=sk)
    np.testing.assert_allclose(got[fill], truth[fill], atol=1e-8)
    # each ran on the pseudo-gaps; only rigid then ran on the real gap
    assert [c for c in calls if c[0] == "linear"] == [("linear", 30)]
    assert [c for c in calls if c[0] == "rigid"][1] == ("rigid", 15)


def test_unregistered_candidates_are_skipped_and_bad_ones_rejected():
    sk, t, truth = _rigid_body()
    pos, fill = _gappy(truth, [(7, 60, 75)])
    m = get_method("average", candidates=("no_such_method", "rigid"))
    assert m.available() == ["rigid"]
    np.testing.assert_allclose(m.fill_array(pos.copy(), t, fillable=fill, skeleton=sk)[fill],
                               truth[fill], atol=1e-8)
    for bad in (("average",), ("auto", "linear"), (), ("linear", 3)):
        with pytest.raises(ParameterError, match="'candidates' parameter of average"):
            get_method("average", candidates=bad)


def test_fallback_pseudo_gaps_are_shorter_when_the_gap_leaves_no_room():
    obs = np.ones((180, 1), dtype=bool)
    obs[60:120, 0] = False
    csum = np.vstack([np.zeros((1, 1), dtype=np.int64), np.cumsum(obs, axis=0)])
    spans = _fallback_spans(obs, 0, 60, 120, csum)
    assert spans == [(11, 56), (124, 169)]          # 3/4 of 60 frames, 4 frames from the gap
    obs2 = obs.copy()
    obs2[:30] = False                              # before: no room even for 45 frames
    csum2 = np.vstack([np.zeros((1, 1), dtype=np.int64), np.cumsum(obs2, axis=0)])
    assert _fallback_spans(obs2, 0, 60, 120, csum2) == [(124, 169)]


def test_windows_cover_every_row_once_with_context():
    rows = np.zeros(1000, dtype=bool)
    for a, b in ((10, 20), (30, 35), (400, 410), (980, 990)):
        rows[a:b] = True
    w = _chunks(rows, ctx=60, chunk=100)
    assert w == [(0, 95, 10, 35), (340, 470, 400, 410), (920, 1000, 980, 990)]
    dense = np.zeros(3000, dtype=bool)
    dense[::7] = True
    ws = _chunks(dense, ctx=60, chunk=300)
    cover = np.zeros(3000, dtype=int)
    for lo, hi, c0, c1 in ws:
        assert lo == max(0, c0 - 60) and hi == min(3000, c1 + 60) and c1 - c0 <= 600
        cover[c0:c1] += 1
    assert (cover[dense] == 1).all()


def test_windowed_whole_take_candidate_equals_one_call():
    # rigid ranks donors within 2 s of a gap: windows of 2 s context give the same fill
    sk, t, truth = _rigid_body(n=1200)
    pos, fill = _gappy(truth, [(7, 100, 110), (9, 500, 520), (3, 1000, 1003), (9, 1010, 1030)])
    one = get_method("rigid").fill_array(pos.copy(), t, fillable=fill, skeleton=sk)
    avg = get_method("average", chunk_s=1.0)
    win = avg._call("rigid", pos, t, fill, sk)
    np.testing.assert_allclose(win[fill], one[fill], atol=1e-12)
    assert np.isnan(win[~fill]).all()


def test_default_candidates_through_the_driver():
    sk, t, truth = _rigid_body()
    pos, msk = _gappy(truth, [(7, 60, 75), (14, 40, 43), (8, 60, 75)])
    m = Motion(positions=pos, time=t, skeleton=sk)
    out = fill(m, method="average")
    assert out.filled.sum() == msk.sum()
    err = np.linalg.norm(out.positions[msk] - truth[msk], axis=1)
    lin = fill(m, method="linear")
    assert err.mean() < 0.2 * np.linalg.norm(lin.positions[msk] - truth[msk], axis=1).mean()


def test_probe_gaps_stop_a_loser_on_the_joints_later_gaps(monkeypatch):
    sk, t, truth = _rigid_body(n=900)
    pos, fill = _gappy(truth, [(7, a, a + 10) for a in range(40, 860, 60)])
    calls: list[tuple[str, int]] = []
    orig = Average._call

    def spy(self, name, p, tm, want, skel):
        calls.append((name, int(want.sum())))
        return orig(self, name, p, tm, want, skel)

    monkeypatch.setattr(Average, "_call", spy)
    got = get_method("average", candidates=("linear", "rigid"), probe=2).fill_array(
        pos.copy(), t, fillable=fill, skeleton=sk)
    np.testing.assert_allclose(got[fill], truth[fill], atol=1e-8)
    lin = [w for c, w in calls if c == "linear"]
    rig = [w for c, w in calls if c == "rigid"]
    # linear (a local candidate): scored on every gap's pseudo-gaps in one call (14 x 2 x 10
    # frames), then never run for real; rigid (a whole-take candidate): the two probes' pseudo-gaps,
    # then all 14 real gaps with the class's weights, then (for the expected error's pseudo-gap
    # fills, see tests/test_average_pseudo.py) the other 12 gaps' pseudo-gaps
    assert lin == [280]
    assert rig == [40, 140, 240]


def test_a_candidate_that_misses_the_edges_is_blended_into_them(monkeypatch):
    # "pca" (not edge-matched) is off by 1 cm everywhere; "linear" (edge-matched) is exact at the
    # edges and off by up to 2 cm inside: both get weight; the blend shifts the combination toward
    # linear at the gap's first and last frame by linear's share s of the weight (avg-edge), so the
    # ends lie between linear's and pca's, (1 - s)^2 of the way to pca, and pca's share pulls inside
    sk, t, truth = _rigid_body()
    pos, fill = _gappy(truth, [(7, 60, 80)])

    def fake(self, name, p, tm, want, skel):
        out = np.full(p.shape, np.nan)
        for j in np.flatnonzero(want.any(axis=0)):
            for a, b in runs(want[:, j]):
                u = np.sin(np.pi * (np.arange(b - a) + 1) / (b - a + 1))[:, None]
                out[a:b, j] = truth[a:b, j] + (0.01 if name == "pca" else 0.02 * u)
        return out

    monkeypatch.setattr(Average, "_call", fake)
    avg = get_method("average", candidates=("linear", "pca"), power=1.0, prune=1e6)
    got = avg.fill_array(pos.copy(), t, fillable=fill, skeleton=sk)[60:80, 7]
    lin = fake(avg, "linear", pos, t, fill, sk)[60:80, 7]
    pca = fake(avg, "pca", pos, t, fill, sk)[60:80, 7]
    f = [float(np.dot(got[i] - lin[i], pca[i] - lin[i]) / np.dot(pca[i] - lin[i], pca[i] - lin[i])) for i in (0, -1)]
    np.testing.assert_allclose(np.cross(got[[0, -1]] - lin[[0, -1]], pca[[0, -1]] - lin[[0, -1]]), 0.0, atol=1e-12)
    assert 0.01 < f[0] < 0.99 and abs(f[0] - f[1]) < 1e-9
    off = np.linalg.norm(got - truth[60:80, 7], axis=1)
    assert 0.002 < off[10] < np.linalg.norm(lin[10] - truth[70, 7])   # pca's share pulls it in


# -- the class-pooled scoring (avg-fast) -------------------------------------------------------

from skelfix.filling.average import class_of, class_scores, keep_best, pooled_scores, probe_gaps  # noqa: E402


def test_gap_classes_are_joint_and_length_band():
    j = np.array([0, 0, 0, 0, 1, 0, 0])
    m = np.array([1, 2, 3, 5, 3, 6, 60])
    c = class_of(j, m)
    assert c[0] == c[1] != c[2] == c[3]            # 1-2 and 3-5 frames are different bands
    assert c[2] != c[4]                            # same band, other joint
    assert len({c[5], c[6], c[2], c[0]}) == 4      # 6-11 and 48+ bands


def test_probes_are_spread_over_each_class():
    cls = np.array([0] * 10 + [1] * 2)
    has = np.ones(12, dtype=bool)
    has[0] = False                                  # no pseudo-gap: never a probe
    p = probe_gaps(cls, has, 3)
    assert np.flatnonzero(p).tolist() == [1, 5, 9, 10, 11]


def test_class_score_pools_the_gaps_and_keep_best_picks_the_pooled_winner():
    # candidate 0 wins two of three gaps of class 0 by 2x and loses one by 1.5x: pooled, it wins
    err = np.array([[1.0, 2.0], [1.0, 2.0], [3.0, 2.0], [5.0, 1.0]])
    cls = np.array([0, 0, 0, 1])
    sc = class_scores(err, cls, np.ones(4, dtype=bool))
    np.testing.assert_allclose(sc[0], [1.5 ** (1 / 3), 4 ** (1 / 3)])
    np.testing.assert_allclose(sc[1], [5.0, 1.0])
    alive = keep_best(sc, 1e6, 1)
    assert alive.tolist() == [[True, False], [False, True]]
    assert keep_best(sc, 1.2, 9).tolist() == [[True, False], [False, True]]   # pruned at 1.2x
    assert keep_best(np.full((1, 3), np.nan), 3.0, 1).all()                    # nothing scored: all stay
    # a candidate that could not fill a probe counts as far worse than the best there
    err2 = np.array([[1.0, np.nan], [1.0, 1.1]])
    assert keep_best(class_scores(err2, np.array([0, 0]), np.ones(2, dtype=bool)), 3.0, 9).tolist() == [
        [True, False]]


def test_pooled_score_mixes_the_gap_and_its_class_by_evidence():
    err = np.array([[2.0, 1.0]])                    # the gap alone prefers candidate 1 by 2x
    cs = np.array([[1.0, 4.0]])                     # its class prefers candidate 0 by 4x
    own = pooled_scores(err, cs, np.array([2]), 0.0)
    np.testing.assert_allclose(own, [[2.0, 1.0]])
    cls_only = pooled_scores(err, cs, np.array([2]), 1e6)
    np.testing.assert_allclose(cls_only, [[1.0, 4.0]], rtol=1e-5)
    mixed = pooled_scores(err, cs, np.array([2]), 2.0)   # geometric mean, equal weights
    np.testing.assert_allclose(mixed, [[np.sqrt(2.0), 2.0]])
    # no own pseudo-gap: the class score alone
    np.testing.assert_allclose(pooled_scores(np.full((1, 2), np.nan), cs, np.array([0]), 2.0), cs)


def test_a_class_keeps_only_its_pooled_winner_on_its_later_gaps(monkeypatch):
    # many gaps of one joint and length: after the probes only rigid (exact here) is run on them
    sk, t, truth = _rigid_body(n=900)
    spans = [(7, a, a + 5) for a in range(40, 860, 30)]
    pos, fill = _gappy(truth, spans)
    calls: list[tuple[str, int]] = []
    orig = Average._call

    def spy(self, name, p, tm, want, skel):
        calls.append((name, int(want.sum())))
        return orig(self, name, p, tm, want, skel)

    monkeypatch.setattr(Average, "_call", spy)
    got = get_method("average", candidates=("linear", "rigid"), keep=1, probe=3).fill_array(
        pos.copy(), t, fillable=fill, skeleton=sk)
    np.testing.assert_allclose(got[fill], truth[fill], atol=1e-8)
    lin = [c for c in calls if c[0] == "linear"]
    assert len(lin) == 1                             # scored once, never run on the real gaps
    # the 3 probes, then all, then the other gaps' pseudo-gaps (the expected error's fills)
    assert [w for c, w in calls if c == "rigid"] == [3 * 2 * 5, fill.sum(), 2 * fill.sum() - 3 * 2 * 5]


def test_gaps_of_a_frame_or_two_use_the_local_candidates_only(monkeypatch):
    sk, t, truth = _rigid_body()
    pos, fill = _gappy(truth, [(7, 60, 62), (9, 90, 100)])
    calls: list[tuple[str, int]] = []
    orig = Average._call

    def spy(self, name, p, tm, want, skel):
        calls.append((name, int(want[:, 7].sum())))
        return orig(self, name, p, tm, want, skel)

    monkeypatch.setattr(Average, "_call", spy)
    get_method("average", candidates=("linear", "rigid"), short_frames=2).fill_array(
        pos.copy(), t, fillable=fill, skeleton=sk)
    assert all(w == 0 for nm, w in calls if nm == "rigid")
    assert any(w > 0 for nm, w in calls if nm == "linear")
    calls.clear()
    get_method("average", candidates=("linear", "rigid"), short_frames=0).fill_array(
        pos.copy(), t, fillable=fill, skeleton=sk)
    assert any(w > 0 for nm, w in calls if nm == "rigid")


def test_pose_space_candidates_skip_gaps_shorter_than_pose_frames(monkeypatch):
    sk, t, truth = _rigid_body()
    pos, fill = _gappy(truth, [(7, 60, 64), (9, 90, 100)])
    seen: dict[str, set[int]] = {}
    orig = Average._call

    def spy(self, name, p, tm, want, skel):
        seen.setdefault(name, set()).update(np.flatnonzero(want.any(axis=0)).tolist())
        return orig(self, name, p, tm, want, skel)

    monkeypatch.setattr(Average, "_call", spy)
    get_method("average", candidates=("linear", "kalman"), pose_frames=6).fill_array(
        pos.copy(), t, fillable=fill, skeleton=sk)
    assert seen["kalman"] == {9} and seen["linear"] == {7, 9}
    seen.clear()
    get_method("average", candidates=("linear", "kalman"), pose_frames=3).fill_array(
        pos.copy(), t, fillable=fill, skeleton=sk)
    assert seen["kalman"] == {7, 9}
