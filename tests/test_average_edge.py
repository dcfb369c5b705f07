"""``average``'s edge blend must not pull a good pose-space fill off (issue 10, avg-edge).

The combination is shifted toward the edge-continuous candidates' own combination at a gap's first
and last frame only by their share of the weight: that combination is itself an estimate, and a
gap whose weight is mostly ``pca`` keeps ``pca``'s shape.
"""

from __future__ import annotations

import numpy as np
import pytest

from skelfix import skeletons
from skelfix.filling import get_method
from skelfix.filling.average import _blend


def _low_rank(n: int = 1200, seed: int = 0, noise: float = 0.002):
    """Every coordinate a mix of three slow latent sines plus 2 mm noise: on 10-frame gaps PCA from
    the other joints is about 2.5x better than PCHIP, within ``prune``, so PCHIP keeps a few per
    cent of the weight."""
    sk = skeletons.get("azure_kinect")
    rng = np.random.default_rng(seed)
    t = np.arange(n) / 30
    lat = np.stack([np.sin(2 * np.pi * f * t + p)
                    for f, p in zip(rng.uniform(0.3, 0.5, 3), rng.uniform(0, 6, 3), strict=True)], 1)
    mix = rng.normal(0, 0.1, (3, sk.n_joints, 3))
    base = rng.normal(0, 0.3, (sk.n_joints, 3))
    pos = base + np.einsum("nl,ljc->njc", lat, mix) + rng.normal(0, noise, (n, sk.n_joints, 3))
    return sk, t, pos


SPANS = [(7, a, a + 10) for a in range(60, 1150, 90)]


def _cut(truth):
    fill = np.zeros(truth.shape[:2], dtype=bool)
    for j, a, b in SPANS:
        fill[a:b, j] = True
    pos = truth.copy()
    pos[fill] = np.nan
    return pos, fill


def _err(est, truth):
    return float(np.mean([np.linalg.norm(est[a:b, j] - truth[a:b, j], axis=1).mean() for j, a, b in SPANS]))


@pytest.mark.parametrize("seed", [0, 1])
def test_the_average_keeps_a_near_exact_pose_space_fill(seed):
    # at 7ff08ee the average erred 7.1 / 8.6 mm here against pca's 4.0 / 5.0: its first and last
    # gap frames were pinned onto pchip's, which carries a few per cent of the weight
    sk, t, truth = _low_rank(seed=seed)
    pos, fill = _cut(truth)
    e = {c: _err(get_method(c).fill_array(pos.copy(), t, fillable=fill, skeleton=sk), truth)
         for c in ("pchip", "pca")}
    assert e["pca"] < 0.5 * e["pchip"] and e["pchip"] < 3.0 * e["pca"]     # pca wins, pchip in the running
    got = get_method("average", candidates=("pchip", "pca")).fill_array(pos.copy(), t, fillable=fill, skeleton=sk)
    assert _err(got, truth) < 1.2 * e["pca"]


def test_the_edge_shift_follows_the_edge_continuous_share():
    # one 5-frame gap; candidate 0 edge-continuous (matched), 1 not; estimates 0 and 1 m apart
    # (x): the combination 0.25 * 0 + 0.75 * 1 is shifted toward candidate 0's 0 at both ends by
    # 0.25 of the distance: 0.75 - 0.25 * 0.75 everywhere (equal shifts at both ends)
    est = np.zeros((2, 5, 3))
    est[1, :, 0] = 1.0
    g_a, g_b = np.array([10]), np.array([15])
    g_rows, g_id = np.arange(10, 15), np.zeros(5, dtype=np.int64)
    matched = np.array([True, False])
    done = np.array([True])
    for w0 in (0.25, 0.01, 1.0):
        w = np.array([[w0, 1.0 - w0]])
        comb = _blend(w, done, est, g_a, g_b, g_rows, g_id, matched)
        np.testing.assert_allclose(comb[:, 0], (1 - w0) - w0 * (1 - w0), atol=1e-12)
        np.testing.assert_allclose(comb[:, 1:], 0.0, atol=1e-12)
    # a shape inside the gap is kept: the shift is linear between the two ends
    est[1, :, 1] = [0.0, 1.0, 2.0, 1.0, 0.0]
    comb = _blend(np.array([[0.5, 0.5]]), done, est, g_a, g_b, g_rows, g_id, matched)
    np.testing.assert_allclose(comb[:, 1], 0.5 * est[1, :, 1], atol=1e-12)
