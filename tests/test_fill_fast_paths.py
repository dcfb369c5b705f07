"""The fast paths of the candidates ``average`` runs most (kalman's filter loop, pca's joint
distances, rigid's batched Kabsch) against the plain forms they replaced: the same fills."""

from __future__ import annotations

import numpy as np

from skelfix.filling import get_method
from skelfix.filling._base import gaps
from skelfix.filling.kalman import _update, rts_smooth
from skelfix.filling.pattern import kabsch, rank_donors
from skelfix.filling.pca import _mean_distances
from skelfix.skeletons import azure_kinect


def _textbook_rts(F, Q, W, yc, obs, m, P, r):
    """Kalman filter (one :func:`_update` per frame, no caching) + RTS means, the plain loop."""
    n, d2 = yc.shape[0], F.shape[0]
    ms, Ps, mp, Pp = np.zeros((n, d2)), np.zeros((n, d2, d2)), np.zeros((n, d2)), np.zeros((n, d2, d2))
    for t in range(n):
        if t > 0:
            m, P = F @ m, F @ P @ F.T + Q
        mp[t], Pp[t] = m, P
        o = obs[t]
        if o.any():
            m, P = _update(m, P, W[o], yc[t, o], r)
        ms[t], Ps[t] = m, P
    for t in range(n - 2, -1, -1):
        C = Ps[t] @ F.T @ np.linalg.inv(Pp[t + 1])
        ms[t] = ms[t] + C @ (ms[t + 1] - mp[t + 1])
    return ms


def _problem(seed: int, n: int = 300, d: int = 30, k: int = 4):
    rng = np.random.default_rng(seed)
    dt = 1 / 30
    W = np.linalg.qr(rng.normal(size=(d, k)))[0]
    F = np.eye(2 * k)
    F[:k, k:] = dt * np.eye(k)
    q = rng.uniform(0.5, 2.0, k)
    Q = np.zeros((2 * k, 2 * k))
    Q[:k, :k] = np.diag(q * dt**4 / 4)
    Q[:k, k:] = Q[k:, :k] = np.diag(q * dt**3 / 2)
    Q[k:, k:] = np.diag(q * dt**2)
    z = np.cumsum(np.cumsum(rng.normal(size=(n, k)), axis=0), axis=0) * 1e-3
    y = z @ W.T + rng.normal(scale=1e-3, size=(n, d))
    obs = np.ones((n, d), dtype=bool)
    # gaps of a few coordinate groups (the same pattern for many frames), random holes, and
    # frames with nothing observed
    for _ in range(12):
        a = int(rng.integers(0, n - 20))
        cols = rng.choice(d, size=int(rng.integers(1, 8)), replace=False)
        obs[a:a + int(rng.integers(2, 20)), cols] = False
    obs[rng.random((n, d)) < 0.02] = False
    obs[50:53] = False
    y = np.where(obs, y, np.nan)
    P0 = np.diag(np.concatenate([np.full(k, 0.1), np.full(k, 10.0)]))
    return F, Q, W, y, obs, np.zeros(2 * k), P0, 1e-6


def test_rts_smooth_equals_the_textbook_filter_and_smoother():
    for seed in range(3):
        args = _problem(seed)
        got = rts_smooth(*args)
        want = _textbook_rts(*args)
        assert np.isfinite(got).all()
        np.testing.assert_allclose(got, want, rtol=0, atol=1e-9 * max(1.0, np.abs(want).max()))
        # a wrong gain on the partly observed frames would move the estimate far more than that
        assert np.abs(want).max() > 1e-4


def test_rts_smooth_in_chunks_equals_the_plain_loop_on_a_long_take():
    # long enough for many chunks side by side (and a last chunk cut short), with gaps across
    # the chunk boundaries; the chunked filter must be the plain loop's up to rounding
    for seed, n in ((3, 2000), (4, 1733)):
        args = _problem(seed, n=n)
        want = _textbook_rts(*args)
        for chunk, warmup in ((256, 64), (97, 40), (50, 30)):
            got = rts_smooth(*args, chunk=chunk, warmup=warmup)
            np.testing.assert_allclose(got, want, rtol=0, atol=1e-9 * np.abs(want).max())


def test_rts_smooth_reruns_a_chunk_whose_warm_up_has_not_forgotten():
    # 150 frames with nothing observed from frame 300: a chunk whose warm-up lies in them cannot
    # forget its starting covariance; the check must catch it and run the chunk again
    F, Q, W, y, obs, m, P, r = _problem(5, n=1200)
    obs = obs.copy()
    obs[300:450] = False
    y = np.where(obs, y, np.nan)
    args = (F, Q, W, y, obs, m, P, r)
    want = _textbook_rts(*args)
    got = rts_smooth(*args, chunk=100, warmup=40)
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-9 * np.abs(want).max())
    # without the check (any warm-up accepted) the same chunks come out wrong
    bad = rts_smooth(*args, chunk=100, warmup=40, tol=np.inf)
    assert np.abs(bad - want).max() > 1e-6 * np.abs(want).max()


def test_pca_distances_equal_the_all_pairs_norm():
    rng = np.random.default_rng(1)
    x = rng.normal(size=(400, 12, 3))
    x[rng.random((400, 12)) < 0.1] = np.nan
    x[:, 5] = np.nan                                  # a joint never known: NaN distances
    diff = np.linalg.norm(x[:, :, None] - x[:, None, :], axis=3)
    ok = np.isfinite(diff)
    cnt = ok.sum(axis=0)
    want = np.where(cnt > 0, np.where(ok, diff, 0.0).sum(axis=0) / np.maximum(cnt, 1), np.nan)
    rows = np.array([0, 3, 5, 11])
    got = _mean_distances(x, rows)
    assert np.array_equal(got[rows], want[rows], equal_nan=True)
    assert np.isnan(got[[1, 2]]).all()


def _rigid_per_gap(fm, positions, time, fillable):
    """Rigid fill as one Kabsch call per gap and edge (the form before the batched one)."""
    src = np.array(positions, copy=True)
    out = np.array(positions, copy=True)
    for g in gaps(fillable):
        a, b = g.start - 1, g.stop
        donors = fm.pick_donors(src, rank_donors(src, time, g, context_s=fm.context_s), a)
        if len(donors) < fm.n_donors:
            continue
        cur = src[g.start:g.stop][:, donors]
        est = []
        for ref in (a, b):
            r, t = kabsch(np.broadcast_to(src[ref, donors], cur.shape), cur)
            est.append((r @ src[ref, g.joint][:, None])[..., 0] + t)
        w = ((time[g.start:g.stop] - time[a]) / (time[b] - time[a]))[:, None]
        out[g.start:g.stop, g.joint] = (1 - w) * est[0] + w * est[1]
    return out


def test_rigid_batched_equals_one_kabsch_per_gap():
    sk = azure_kinect.SKELETON
    rng = np.random.default_rng(2)
    n, nj = 240, sk.n_joints
    t = np.arange(n) / 30.0
    base = rng.normal(scale=0.3, size=(nj, 3))
    ang = 0.8 * np.sin(2 * np.pi * 0.4 * t)
    rot = np.stack([np.stack([np.cos(ang), -np.sin(ang), 0 * ang], 1),
                    np.stack([np.sin(ang), np.cos(ang), 0 * ang], 1),
                    np.stack([0 * ang, 0 * ang, 1 + 0 * ang], 1)], 1)     # (n, 3, 3)
    pos = np.einsum("tij,kj->tki", rot, base) + 0.01 * rng.normal(size=(n, nj, 3))
    pos += np.array([0.0, 0.0, 2.0]) + 0.2 * t[:, None, None]
    fill = np.zeros((n, nj), dtype=bool)
    for j, a, L in ((3, 20, 10), (3, 100, 25), (7, 40, 6), (12, 150, 30), (20, 60, 15), (7, 200, 3)):
        fill[a:a + L, j] = True
    pos[fill] = np.nan
    fm = get_method("rigid")
    want = _rigid_per_gap(fm, pos, t, fill)
    got = fm.fill_array(np.array(pos, copy=True), t, fillable=fill, skeleton=sk)
    assert np.isfinite(got[fill]).all()
    assert np.array_equal(got, want, equal_nan=True)
