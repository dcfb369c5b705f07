"""The constraint's correction fades in from a span's edges (issue 10: the constraint must not undo
the fill): no velocity step where a filled span meets its observed frames, while a broken fill is
still mended at once."""

from __future__ import annotations

import numpy as np
import pytest

from skelfix import Motion, Skeleton
from skelfix.constrain import _SLACK, FADE_S, bone_lengths, length_targets, project_bone_lengths

ARM = Skeleton.generic("arm", ["shoulder", "elbow", "wrist", "hand"], [-1, 0, 1, 2])
L = np.array([np.nan, 0.30, 0.25, 0.08])
A, B = 10, 21          # the elbow's filled span


def _still_arm(n: int = 32) -> np.ndarray:
    pos = np.zeros((n, 4, 3))
    pos[:, 1] = [0.30, 0, 0]
    pos[:, 2] = [0.30, -0.25, 0]
    pos[:, 3] = [0.30, -0.33, 0]
    return pos


def _pushed_elbow(off: float) -> tuple[np.ndarray, np.ndarray]:
    """The elbow filled over A..B-1, pushed ``off`` m out along the upper arm (both ends observed)."""
    bad = _still_arm()
    bad[A:B, 1, 0] += off
    movable = np.zeros(bad.shape[:2], bool)
    movable[A:B, 1] = True
    return bad, movable


def test_small_correction_fades_in_from_the_edges():
    tol = np.full((32, 4), 0.004)
    bad, movable = _pushed_elbow(0.007)          # 2.25 mm outside a 4 mm interval (+ slack)
    faded = project_bone_lengths(bad, movable, ARM, L, tol, fade_frames=3.0)
    sharp = project_bone_lengths(bad, movable, ARM, L, tol)
    move_f = np.linalg.norm(faded[:, 1] - bad[:, 1], axis=1)
    move_s = np.linalg.norm(sharp[:, 1] - bad[:, 1], axis=1)
    mid = (A + B) // 2
    assert move_s[mid] > 2e-3 and move_f[mid] == pytest.approx(move_s[mid], rel=1e-9)
    # the frames next to the observed ones keep (almost) the fill: smoothstep(1/4) = 0.156
    for e in (A, B - 1):
        assert move_s[e] == pytest.approx(move_s[mid], rel=1e-6)
        assert move_f[e] == pytest.approx(0.15625 * move_s[mid], rel=1e-6)
    # from fade_frames + 1 frames on, the lengths are met as before
    upper = np.linalg.norm(faded[A + 4:B - 4, 1] - faded[A + 4:B - 4, 0], axis=1)
    assert (np.abs(upper - 0.30) <= 0.004 + _SLACK + 1e-9).all()
    np.testing.assert_array_equal(faded[~movable], bad[~movable])


def test_broken_fill_is_mended_in_the_edge_frames_too():
    tol = np.full((32, 4), 0.004)
    bad, movable = _pushed_elbow(0.05)           # 5 cm: far beyond what a tracker's lengths stray
    faded = project_bone_lengths(bad, movable, ARM, L, tol, fade_frames=3.0)
    upper = np.linalg.norm(faded[A:B, 1] - faded[A:B, 0], axis=1)
    assert (np.abs(upper - 0.30) <= 0.004 + _SLACK + 1e-9).all()


def _noisy_arm(n: int = 90, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """A swinging arm whose observed wrist jitters by 3 mm along the forearm (a tracker's noise)."""
    rng = np.random.default_rng(seed)
    t = np.arange(n) / 30
    ang = 0.8 * np.sin(2 * np.pi * 0.5 * t)
    fore = 0.25 + rng.normal(0, 0.003, n)
    pos = np.zeros((n, 4, 3))
    pos[:, 0] = [0.0, 0.0, 0.0]
    pos[:, 1] = [0.30, 0, 0]
    d = np.stack([np.sin(ang), -np.cos(ang), np.zeros(n)], axis=1)
    pos[:, 2] = pos[:, 1] + fore[:, None] * d
    pos[:, 3] = pos[:, 2] + 0.08 * d
    return pos, t


def test_stage_does_not_follow_an_observed_neighbours_jitter_at_the_edges():
    """bone_lengths (what repair runs): an exact elbow fill whose observed wrist jitters out of the
    forearm's interval in the first and last filled frames keeps the fill's own edge velocity; the
    exact-length projection moves the elbow after the wrist there and puts a step into it."""
    pos, t = _noisy_arm()
    a, b = 40, 52
    filled = np.zeros(pos.shape[:2], bool)
    filled[a:b, 1] = True                         # the elbow: its fill is the truth itself
    goal, band = length_targets(pos, filled, ARM, L, t)
    assert (band[a:b, 2] > 2e-3).all()           # the jitter gives the interval a width
    bad = pos.copy()
    for e in (a, b - 1):                          # the wrist half a width outside the interval
        u = (pos[e, 2] - pos[e, 1]) / np.linalg.norm(pos[e, 2] - pos[e, 1])
        bad[e, 2] = pos[e, 1] + (goal[e, 2] + 1.5 * band[e, 2] + _SLACK) * u
    m = Motion(positions=bad, time=t, skeleton=ARM, filled=filled)
    out = np.asarray(bone_lengths(m, lengths=L).positions)
    goal, band = length_targets(bad, filled, ARM, L, t)
    sharp = project_bone_lengths(bad, filled, ARM, goal, band)

    def steps(x: np.ndarray) -> np.ndarray:     # velocity change of the elbow at both edges
        v = np.diff(x[:, 1], axis=0)
        return np.array([np.linalg.norm(v[e - 1] - v[e - 2]) for e in (a, a + 1, b, b + 1)])

    added_sharp = steps(sharp) - steps(bad)
    added = steps(out) - steps(bad)
    assert added_sharp.max() > 2e-3              # the unfaded stage: a step of 2 mm a frame
    assert added.max() < 0.3 * added_sharp.max()
    np.testing.assert_array_equal(out[~filled], bad[~filled])


def test_fade_is_measured_in_time():
    """At 60 Hz the fade spans twice as many frames as at 30 Hz (the same 0.1 s)."""
    from skelfix.constrain import _fade_frames
    assert _fade_frames(np.arange(10) / 30) == pytest.approx(FADE_S * 30)
    assert _fade_frames(np.arange(10) / 60) == pytest.approx(FADE_S * 60)
    assert _fade_frames(None) == pytest.approx(FADE_S * 30)


def test_a_filled_joint_with_no_known_bone_beside_a_violating_one():
    """A filled hand whose wrist is unknown (no bone to constrain) in the frames where the filled
    elbow is off: the elbow is mended, the hand kept (its set has no bone to measure)."""
    bad, movable = _pushed_elbow(0.05)
    bad[:, 2] = np.nan
    movable[A:B, 3] = True
    bad[A:B, 3] += 0.01
    out = project_bone_lengths(bad, movable, ARM, L, np.full((32, 4), 0.004), fade_frames=3.0)
    np.testing.assert_array_equal(out[:, 3], bad[:, 3])
    upper = np.linalg.norm(out[A:B, 1] - out[A:B, 0], axis=1)
    assert (np.abs(upper - 0.30) <= 0.004 + _SLACK + 1e-9).all()


def test_one_frame_correction_is_smoothed_into_its_neighbours():
    """A fill off its lengths in one frame mid-span: the stage's correction there is spread over
    the neighbouring frames (what is left kicks the motion less than a one-frame correction),
    and every frame still meets its interval."""
    n = 60
    rng = np.random.default_rng(1)
    t = np.arange(n) / 30
    pos = _still_arm(n)
    pos[:, 2, 1] -= rng.normal(0, 0.003, n)       # the observed forearm's length jitters by 3 mm
    filled = np.zeros((n, 4), bool)
    filled[20:40, 1] = True
    pos[20:40, 2] = [0.30, -0.25, 0]              # (steady where the elbow is filled)
    bad = pos.copy()
    bad[30, 1, 1] -= 0.015                        # the elbow 1.5 cm toward the wrist, frame 30
    m = Motion(positions=bad, time=t, skeleton=ARM, filled=filled)
    out = np.asarray(bone_lengths(m, lengths=L).positions)
    goal, band = length_targets(bad, filled, ARM, L, t)
    assert (band[20:40, 2] > 3e-3).all()
    one = project_bone_lengths(bad, filled, ARM, goal, band, fade_frames=FADE_S * 30)
    kick = lambda x: np.linalg.norm(np.diff(x[:, 1] - bad[:, 1], 2, axis=0), axis=1).max()  # noqa: E731
    assert kick(one) > 5e-3
    assert kick(out) < 0.8 * kick(one)
    moved = np.linalg.norm(out[:, 1] - bad[:, 1], axis=1)
    assert moved[29] > 5e-4 and moved[31] > 5e-4   # the neighbours take part of it
    for j in (1, 2):
        ln = np.linalg.norm(out[20:40, j] - out[20:40, j - 1], axis=1)
        assert (np.abs(ln - goal[20:40, j]) <= band[20:40, j] + _SLACK + 1e-9).all()
