"""Issue 10 (causal2): the live extrapolation trusts each motion as far as it predicted the joint.

When a gap starts, ``model="pose"`` back-tests the joint's own velocity and the pose model on the
buffered frames (pretend gaps) and scales each by how well it predicted the joint there
(``backtest="shrink"``, the default), so a still joint whose last velocity is tracker jitter
stays still, and a joint that really moves keeps its velocity.
"""

from __future__ import annotations

import numpy as np
import pytest

from skelfix import Motion, skeletons
from skelfix._errors import ParameterError
from skelfix.stream import Compensator, run_causal

SK = skeletons.get("kinect_v2")
J, A, N_LOST = 7, 80, 60


def still_body(seed: int = 5, n: int = 150, fps: float = 30.0) -> tuple[Motion, np.ndarray]:
    """Every joint still with 3 mm of tracker noise; joint J lost for 60 frames from frame A,
    its last three samples before the loss jittering 10 mm a frame in one direction (0.3 m/s)."""
    rng = np.random.default_rng(seed)
    nj = SK.n_joints
    base = np.zeros((nj, 3))
    base[:, 0] = np.arange(nj) * 0.05
    base[:, 1] = np.sin(np.arange(nj))
    base[:, 2] = 2.0
    pos = base + rng.normal(0.0, 0.003, (n, nj, 3))
    pos[A - 3:A, J, 0] = base[J, 0] + np.array([0.01, 0.02, 0.03])
    pos[A:A + N_LOST, J] = np.nan
    return Motion(positions=pos, time=np.arange(n) / fps, skeleton=SK, meta={"fps": fps}), pos


@pytest.mark.parametrize("backtest, limit_mm", [("shrink", 3.0), ("blend", 5.0)])
def test_a_still_joint_with_a_noisy_last_velocity_stays_where_it_was_last_seen(backtest, limit_mm):
    m, pos = still_body()
    out = run_causal(m, lookahead=3, method="pchip", max_gap_s=None, backtest=backtest)
    # the frames extrapolated (the last K frames of the gap ramp into the two-sided fill)
    dev = np.linalg.norm(out.positions[A:A + N_LOST - 3, J] - pos[A - 1, J], axis=-1)
    assert np.isfinite(dev).all()
    assert dev.max() < limit_mm / 1000
    # without the back-test the jitter's velocity carries the joint away (the damped velocity
    # moves it 0.3 m/s x 0.1 s, and the pose model's hand-over keeps that offset)
    off = run_causal(m, lookahead=3, method="pchip", max_gap_s=None, backtest=None)
    dev0 = np.linalg.norm(off.positions[A:A + N_LOST - 3, J] - pos[A - 1, J], axis=-1)
    assert dev0.max() > 0.010


def test_a_joint_that_really_moves_keeps_its_velocity():
    m, pos = still_body()
    pos = np.array(m.positions, copy=True)
    n = pos.shape[0]
    # joint J moves steadily at 0.3 m/s along x (1 cm a frame) the whole take, with 1 mm noise
    rng = np.random.default_rng(1)
    truth = pos[0, J] + np.outer(np.arange(n) / 30.0, [0.3, 0.0, 0.0]) + rng.normal(0, 0.001, (n, 3))
    pos[:, J] = truth
    pos[A:A + N_LOST, J] = np.nan
    cut = m.replace(positions=pos)
    on = run_causal(cut, lookahead=3, method="pchip", max_gap_s=None)
    off = run_causal(cut, lookahead=3, method="pchip", max_gap_s=None, backtest=None)
    # the first extrapolated frames: the velocity was judged useful, so the joint moves on as
    # without the back-test (the still pose model cannot move it)
    err_on = np.linalg.norm(on.positions[A:A + 3, J] - truth[A:A + 3], axis=-1)
    err_off = np.linalg.norm(off.positions[A:A + 3, J] - truth[A:A + 3], axis=-1)
    assert (err_on <= err_off + 0.001).all()
    moved = np.linalg.norm(on.positions[A + 2, J] - pos[A - 1, J])
    assert moved > 0.005                                   # it did not just hold (> 5 mm on)


def test_backtest_must_be_a_known_mode():
    with pytest.raises(ParameterError, match="backtest"):
        Compensator(SK, backtest="sometimes")
