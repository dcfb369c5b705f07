"""The chain solve of the constraint stage: a broken limb is mended without moving observed joints,
with every length on target and no velocity step where a span meets observed data."""

from __future__ import annotations

import numpy as np

from skelfix import Motion, Skeleton
from skelfix.constrain import bone_lengths, length_targets, unfilled_lengths

ARM = Skeleton.generic("arm", ["shoulder", "elbow", "wrist", "hand"], [-1, 0, 1, 2])
FPS = 30.0


def _swing(n: int = 90) -> np.ndarray:
    """A shoulder that sways, an elbow and a wrist that swing: exact bone lengths 0.30/0.26/0.08."""
    t = np.arange(n) / FPS
    a1 = 0.6 * np.sin(2 * np.pi * 0.4 * t)
    a2 = 0.9 + 0.5 * np.sin(2 * np.pi * 0.3 * t + 1.0)
    pos = np.zeros((n, 4, 3))
    pos[:, 0] = np.stack([0.05 * np.sin(t), 1.4 + 0.02 * np.cos(t), np.zeros(n)], axis=1)
    u1 = np.stack([np.sin(a1), -np.cos(a1), 0.2 * np.ones(n)], axis=1)
    u1 /= np.linalg.norm(u1, axis=1, keepdims=True)
    u2 = np.stack([np.sin(a1 + a2), -np.cos(a1 + a2), 0.1 * np.ones(n)], axis=1)
    u2 /= np.linalg.norm(u2, axis=1, keepdims=True)
    pos[:, 1] = pos[:, 0] + 0.30 * u1
    pos[:, 2] = pos[:, 1] + 0.26 * u2
    pos[:, 3] = pos[:, 2] + 0.08 * u2
    return pos


def _steps(x: np.ndarray, j: int, a: int, b: int) -> list[float]:
    """Velocity change (mm/s) across each edge of the filled span a..b-1 of joint j."""
    out = []
    for e in (a, b):
        v = np.diff(x[e - 2:e + 1, j], axis=0) * FPS
        out.append(float(np.linalg.norm(v[1] - v[0]) * 1e3))
    return out


def _broken_arm() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The elbow filled over frames 20-69 by a fill that put it 20 cm off (a broken forearm, as
    dsra did on a real take), the wrist filled inside that span (frames 35-49) and broken with it."""
    truth = _swing()
    n = truth.shape[0]
    filled = np.zeros((n, 4), bool)
    filled[20:70, 1] = True
    filled[35:50, 2] = True
    bad = truth.copy()
    # a fill that is right at its edges and drifts away mid-span (up to 20 cm)
    ramp = np.sin(np.pi * (np.arange(20, 70) - 19) / 51.0) ** 2
    bad[20:70, 1] += ramp[:, None] * np.array([0.16, 0.12, 0.0])
    ramp2 = np.sin(np.pi * (np.arange(35, 50) - 34) / 16.0) ** 2
    bad[35:50, 2] += ramp2[:, None] * np.array([0.0, 0.08, 0.04])
    return truth, bad, filled


def test_broken_limb_is_mended_without_moving_observed_joints():
    truth, bad, filled = _broken_arm()
    n = truth.shape[0]
    m = Motion(positions=bad, time=np.arange(n) / FPS, skeleton=ARM, filled=filled)
    lengths = unfilled_lengths(m)
    out = np.asarray(bone_lengths(m, lengths=lengths).positions)
    # observed samples are bit-identical
    np.testing.assert_array_equal(out[~filled], bad[~filled])
    # every bone touching a filled joint is within 1 mm of the interval the stage aims at
    goal, band = length_targets(bad, filled, ARM, lengths, m.time)
    for c, p in ((1, 0), (2, 1), (3, 2)):
        rows = filled[:, c] | filled[:, p]
        ln = np.linalg.norm(out[rows, c] - out[rows, p], axis=1)
        off = np.abs(ln - goal[rows, c]) - band[rows, c]
        assert off.max() < 1e-3
    # the fill broke the forearm by up to ~20 cm: the nearest pose with the right lengths is nearer
    # the truth than the fill (not at it: the fill's error along the circle the lengths allow
    # stays)
    err_fill = np.linalg.norm(bad[20:70, 1] - truth[20:70, 1], axis=1)
    err_out = np.linalg.norm(out[20:70, 1] - truth[20:70, 1], axis=1)
    assert err_out.mean() < 0.9 * err_fill.mean()


def test_chain_solve_adds_no_velocity_step_at_span_edges():
    """Where the wrist's span starts and ends inside the elbow's, the wrist (next to its observed
    frames) is pinned hard and the elbow (mid-span) takes the correction: no step at the edges."""
    truth, bad, filled = _broken_arm()
    n = truth.shape[0]
    m = Motion(positions=bad, time=np.arange(n) / FPS, skeleton=ARM, filled=filled)
    out = np.asarray(bone_lengths(m).positions)
    for j, (a, b) in ((1, (20, 70)), (2, (35, 50))):
        got, fill, tru = _steps(out, j, a, b), _steps(bad, j, a, b), _steps(truth, j, a, b)
        for g, f, t in zip(got, fill, tru, strict=True):
            assert g <= max(f, t) + 60.0, (j, got, fill, tru)   # 60 mm/s: 2 mm at 30 Hz
