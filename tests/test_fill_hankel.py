"""The ``hankel`` fill (time-delay embedded low-rank completion): it does what it is for.

Each test fails when the part it names is broken: the temporal part (a joint whose motion no other
joint shares at the same instant, but which repeats in time: only the time-delay embedding can
carry it across a long gap), the pose part (a limb chain that moves with the rest of the body), the
helpers of the embedding, observed samples, NaN and gaps at the take's edges.
"""

from __future__ import annotations

import numpy as np
import pytest

from skelfix import Motion, fill, skeletons
from skelfix.filling import get_method
from skelfix.filling.hankel import diagonal_average, embed, windows

FPS = 30.0


def _periodic_take(n: int = 300, seed: int = 0, own: int | None = 7) -> Motion:
    """32 Azure joints driven by three oscillators (a low-rank periodic take) plus 1 mm noise; the
    joint ``own`` moves on an oscillator of its own that no other joint shares."""
    sk = skeletons.get("azure_kinect")
    rng = np.random.default_rng(seed)
    t = np.arange(n) / FPS
    freqs = np.array([0.5, 0.8, 1.3])
    phase = rng.uniform(0, 2 * np.pi, 3)
    z = np.hstack([np.sin(2 * np.pi * freqs * t[:, None] + phase),
                   np.cos(2 * np.pi * freqs * t[:, None] + phase)])
    C = rng.normal(0, 0.05, (6, sk.n_joints * 3))
    base = rng.normal(0, 0.3, sk.n_joints * 3)
    pos = (base + z @ C).reshape(n, sk.n_joints, 3)
    if own is not None:
        w = 2 * np.pi * 1.05 * t
        pos[:, own] = base.reshape(-1, 3)[own] + 0.1 * np.stack([np.sin(w), np.cos(w), np.sin(w + 1.0)], axis=1)
    pos = pos + rng.normal(0, 0.001, pos.shape)
    return Motion(positions=pos, time=t, skeleton=sk, meta={"fps": FPS})


def _with_gap(m: Motion, joints: list[int], a: int, b: int) -> Motion:
    p = np.array(m.positions)
    p[a:b, joints] = np.nan
    return Motion(positions=p, time=m.time, skeleton=m.skeleton, meta=m.meta)


def _err_mm(out: Motion, truth: Motion, joints: list[int], a: int, b: int) -> float:
    d = out.positions[a:b, joints] - truth.positions[a:b, joints]
    return float(np.linalg.norm(d, axis=-1).mean() * 1000)


def test_temporal_context_carries_a_joint_no_pose_model_can_predict():
    truth = _periodic_take()
    joints, a, b = [7], 120, 180                      # a 2-s gap of the joint with its own rhythm
    m = _with_gap(truth, joints, a, b)
    e_h = _err_mm(fill(m, method="hankel", max_gap_s=None), truth, joints, a, b)
    e_pca = _err_mm(fill(m, method="pca", max_gap_s=None), truth, joints, a, b)
    e_lin = _err_mm(fill(m, method="linear", max_gap_s=None), truth, joints, a, b)
    assert e_h < 0.25 * e_pca, (e_h, e_pca)
    assert e_h < 0.25 * e_lin, (e_h, e_lin)
    # the same method without temporal context (one frame per row) cannot do it
    e_flat = _err_mm(fill(m, method=get_method("hankel", max_lags=1), max_gap_s=None), truth, joints, a, b)
    assert e_h < 0.25 * e_flat, (e_h, e_flat)


def test_limb_chain_recovered_from_the_rest_of_the_body():
    truth = _periodic_take(seed=1, own=None)
    joints, a, b = [5, 6, 7, 8], 100, 160
    m = _with_gap(truth, joints, a, b)
    e_h = _err_mm(fill(m, method="hankel", max_gap_s=None), truth, joints, a, b)
    e_lin = _err_mm(fill(m, method="linear", max_gap_s=None), truth, joints, a, b)
    assert e_h < 0.1 * e_lin, (e_h, e_lin)
    assert e_h < 8.0


def test_observed_samples_unchanged_no_nan_and_deterministic():
    truth = _periodic_take(n=200, seed=2)
    m = _with_gap(_with_gap(truth, [3], 40, 55), [20, 21], 120, 140)
    out = fill(m, method="hankel", max_gap_s=None)
    obs = ~np.isnan(m.positions[..., 0])
    assert np.array_equal(out.positions[obs], m.positions[obs])
    assert np.isfinite(out.positions).all()
    assert out.filled.sum() == (~obs).sum()
    again = fill(m, method="hankel", max_gap_s=None)
    assert np.array_equal(out.positions, again.positions)


def test_gaps_at_the_edges_of_the_take_stay_missing_and_the_rest_is_filled():
    truth = _periodic_take(seed=3)
    p = np.array(truth.positions)
    p[:25, 4] = np.nan          # at the start: no observed sample before it
    p[-30:, 9] = np.nan         # at the end
    p[2:40, 12] = np.nan        # near the start: its window is cut by the take's edge
    m = Motion(positions=p, time=truth.time, skeleton=truth.skeleton, meta=truth.meta)
    out = fill(m, method="hankel", max_gap_s=None)
    assert np.isnan(out.positions[:25, 4]).all() and np.isnan(out.positions[-30:, 9]).all()
    assert np.isfinite(out.positions[2:40, 12]).all()
    assert _err_mm(out, truth, [12], 2, 40) < 0.5 * _err_mm(fill(m, method="linear", max_gap_s=None),
                                                            truth, [12], 2, 40)


def test_short_take_and_few_joints():
    sk = skeletons.get("kinect_v1")
    truth = _periodic_take(n=40, seed=4, own=None)
    pos = np.array(truth.positions[:, :sk.n_joints])
    pos[15:20, 2] = np.nan
    m = Motion(positions=pos, time=truth.time, skeleton=sk, meta={"fps": FPS})
    out = fill(m, method="hankel", max_gap_s=None)
    assert np.isfinite(out.positions[15:20, 2]).all()


def test_embedding_and_diagonal_average_are_inverse_on_a_series():
    rng = np.random.default_rng(0)
    y = rng.normal(size=(50, 4))
    for lags, stride in ((1, 1), (5, 1), (4, 3)):
        x = embed(y, lags, stride)
        assert x.shape == (50 - (lags - 1) * stride, lags * 4)
        assert np.array_equal(x[2, 4:8] if lags > 1 else x[2], y[2 + stride] if lags > 1 else y[2])
        assert np.allclose(diagonal_average(x, 50, lags, stride), y)


def test_windows_cover_each_gap_with_context_and_merge():
    rows = np.zeros(200, dtype=bool)
    rows[50:60] = rows[70:75] = rows[180:190] = True
    assert windows(rows, 20) == [(30, 95), (160, 200)]


@pytest.mark.parametrize("bad", [{"window_s": 0}, {"ranks": ()}, {"ridges": (0.0,)}, {"max_lags": 0},
                                 {"frame": "camera"}, {"warm": "dsra"}])
def test_bad_parameters_rejected(bad):
    with pytest.raises(ValueError, match="parameter of hankel"):
        get_method("hankel", **bad)
