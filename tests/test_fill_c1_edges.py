"""The C1 edge correction of the fill (fill(c1_edges=True), filling._curves.c1_edges)."""

from __future__ import annotations

import numpy as np
import pytest

from skelfix import Motion, fill, skeletons
from skelfix.filling._curves import c1_edges

SK = skeletons.get("kinect_v1")  # 20 joints
N = 120
T = np.arange(N) / 30.0


def _edge_vel(x: np.ndarray, j: int, a: int, b: int) -> tuple[float, float]:
    """Velocity change (m/s) where the span [a, b) of joint j meets the observed data: at frame a-1
    (last observed before) and at frame b (first observed after)."""
    va = np.linalg.norm((x[a, j] - x[a - 1, j]) - (x[a - 1, j] - x[a - 2, j])) * 30.0
    vb = np.linalg.norm((x[b + 1, j] - x[b, j]) - (x[b, j] - x[b - 1, j])) * 30.0
    return float(va), float(vb)


def test_step_removed_observed_kept_and_bounded() -> None:
    # observed: 1 m/s along x; the "fill" holds still (a velocity step of 1 m/s at both edges)
    x = np.zeros((N, SK.n_joints, 3))
    x[..., 0] = T[:, None]
    a, b, j = 40, 70, 3
    est = x.copy()
    est[a:b, j] = x[a - 1, j] + np.linspace(0, 1, b - a)[:, None] * (x[b, j] - x[a - 1, j])
    est[a:b, j] += np.array([0.0, 0.05, 0.0])          # and off by 5 cm in y
    est[a:b, j, 0] = x[a - 1, j, 0]                    # frozen in x
    observed = np.ones((N, SK.n_joints), bool)
    observed[a:b, j] = False
    wrote = ~observed
    before = est.copy()
    out = c1_edges(est, observed, wrote, T, deadband=1.0)
    assert out is est
    # observed samples bit-identical, other joints untouched
    np.testing.assert_array_equal(out[observed], before[observed])
    # the first filled step has the observed velocity (1 m/s in x): no step left at the start edge
    v_first = (out[a, j] - out[a - 1, j]) * 30.0
    v_obs = (x[a - 1, j] - x[a - 2, j]) * 30.0
    assert np.linalg.norm(v_first - v_obs) < 1e-9
    v_last = (out[b, j] - out[b - 1, j]) * 30.0
    assert np.linalg.norm(v_last - v_obs) < 1e-9
    # the fade ends within 0.15 s (5 frames at 30 Hz): the middle of the span is the method's
    np.testing.assert_array_equal(out[a + 5:b - 5, j], before[a + 5:b - 5, j])
    # moved no more than the mismatch implies: |m| max(h, 0.3 T) (m the velocity mismatch, h one frame,
    # T the fade, 5 frames at 30 Hz)
    m_start = np.linalg.norm(v_obs - (before[a, j] - before[a - 1, j]) * 30.0)
    moved = np.linalg.norm(out[a:a + 5, j] - before[a:a + 5, j], axis=1).max()
    assert moved <= m_start * max(1 / 30.0, 0.3 * 5 / 30.0) + 1e-12
    assert moved > 0


def test_within_noise_left_alone() -> None:
    # noisy observed data; a fill that continues with the observed mean velocity: no correction
    rng = np.random.default_rng(0)
    x = np.zeros((N, SK.n_joints, 3))
    x[..., 0] = 0.5 * T[:, None]
    x += rng.normal(0, 0.003, x.shape)
    a, b, j = 40, 60, 2
    est = x.copy()
    est[a:b, j] = 0.5 * T[a:b, None] * np.array([1.0, 0, 0])
    observed = np.ones((N, SK.n_joints), bool)
    observed[a:b, j] = False
    before = est.copy()
    c1_edges(est, observed, ~observed, T, deadband=1.0)
    moved_db = np.abs(est - before).max()
    est0 = before.copy()
    c1_edges(est0, observed, ~observed, T, deadband=0.0)
    moved_all = np.abs(est0 - before).max()
    assert moved_db < 0.5 * moved_all


def test_fill_option_lowers_a_kinked_fill() -> None:
    # a parabola through a gap: linear interpolation kinks at both edges; c1_edges bends it back
    pos = np.zeros((N, SK.n_joints, 3))
    pos[..., 0] = (T[:, None] - 2.0) ** 2 * 0.5
    pos[..., 1] = 1.0
    j, a, b = 5, 50, 68
    inp = pos.copy()
    inp[a:b, j] = np.nan
    motion = Motion(positions=inp, time=T, skeleton=SK)
    plain = fill(motion, method="linear")
    c1 = fill(motion, method="linear", c1_edges=True)
    assert c1.history[-1]["params"]["c1_edges"] is True
    assert "c1_edges" not in plain.history[-1]["params"]
    np.testing.assert_array_equal(c1.positions[~c1.filled], inp[~c1.filled])
    np.testing.assert_array_equal(c1.filled, plain.filled)
    err_plain = np.linalg.norm(plain.positions[a:b, j] - pos[a:b, j], axis=1).mean()
    err_c1 = np.linalg.norm(c1.positions[a:b, j] - pos[a:b, j], axis=1).mean()
    assert err_c1 < 0.9 * err_plain
    start_plain, end_plain = _edge_vel(plain.positions, j, a, b)
    start_c1, end_c1 = _edge_vel(c1.positions, j, a, b)
    step_truth = max(_edge_vel(pos, j, a, b))
    assert min(start_plain, end_plain) > 5 * step_truth
    # the filled steps next to the data continue the observed motion (the slope of 5 observed frames:
    # it lags the parabola by 2 frames, so the step left is about 2-3 frames of acceleration)
    assert max(start_c1, end_c1) <= 3.5 * step_truth


def test_average_c1_candidates_reaches_the_candidates() -> None:
    # Average(c1_candidates=...) corrects those candidates' estimates (off by default)
    pos = np.zeros((N, SK.n_joints, 3))
    pos[..., 0] = (T[:, None] - 2.0) ** 2 * 0.5 + 0.01 * np.arange(SK.n_joints)
    pos[..., 1] = 1.0 + 0.2 * np.sin(2 * T)[:, None]
    j, a, b = 5, 50, 68
    inp = pos.copy()
    inp[a:b, j] = np.nan
    motion = Motion(positions=inp, time=T, skeleton=SK)
    plain = fill(motion, method="average", candidates=("linear",))
    c1 = fill(motion, method="average", candidates=("linear",), c1_candidates=("linear",))
    np.testing.assert_array_equal(c1.positions[~c1.filled], inp[~c1.filled])
    assert c1.filled[a:b, j].all()
    err_plain = np.linalg.norm(plain.positions[a:b, j] - pos[a:b, j], axis=1).mean()
    err_c1 = np.linalg.norm(c1.positions[a:b, j] - pos[a:b, j], axis=1).mean()
    assert err_c1 < 0.9 * err_plain



def test_c1_edges_takes_a_bool_only() -> None:
    from skelfix._errors import ParameterError
    pos = np.zeros((N, SK.n_joints, 3))
    pos[40:50, 3] = np.nan
    m = Motion(positions=pos, time=T, skeleton=SK)
    with pytest.raises(ParameterError, match="c1_edges"):
        fill(m, method="linear", c1_edges="yes")
