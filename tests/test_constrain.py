"""The bone-length constraint stage."""

from __future__ import annotations

import numpy as np
import pytest

from skelfix import Motion, ParameterError, Skeleton
from skelfix.constrain import _SLACK, bone_lengths, length_targets, project_bone_lengths

ARM = Skeleton.generic("arm", ["shoulder", "elbow", "wrist", "hand"], [-1, 0, 1, 2])
L = np.array([np.nan, 0.30, 0.25, 0.08])


def _arm(n: int = 5) -> np.ndarray:
    pos = np.zeros((n, 4, 3))
    pos[:, 1] = [0.30, 0, 0]
    pos[:, 2] = [0.30, -0.25, 0]
    pos[:, 3] = [0.30, -0.33, 0]
    return pos


def _lengths(pos: np.ndarray) -> np.ndarray:
    return np.linalg.norm(pos[:, 1:] - pos[:, [0, 1, 2]], axis=2)


@pytest.mark.parametrize(
    ("moved", "offset"),
    [
        ([3], [0.0, -0.05, 0.02]),          # leaf: projected onto its sphere
        ([1], [0.03, 0.02, 0.01]),          # elbow between an observed shoulder and wrist
        ([2, 3], [0.02, 0.04, -0.03]),      # a chain end: root outward
        ([1, 2, 3], [0.05, -0.02, 0.03]),   # the whole arm
    ],
)
def test_projection_restores_lengths_and_keeps_fixed_samples(moved, offset):
    pos = _arm()
    bad = pos.copy()
    bad[2, moved] += offset
    movable = np.zeros((5, 4), bool)
    movable[2, moved] = True
    out = project_bone_lengths(bad, movable, ARM, L)
    np.testing.assert_allclose(_lengths(out[2:3])[0], L[1:], atol=2e-9)  # an iterative solve
    np.testing.assert_array_equal(out[~movable], bad[~movable])
    # the nearest point: the truth meets every length, so the solve moves the fill no further
    # (squared displacement summed over the moved joints, equal weights here)
    assert ((out[2] - bad[2]) ** 2).sum() <= ((pos[2] - bad[2]) ** 2).sum() + 1e-12


def test_spheres_that_do_not_meet_share_the_error():
    pos = _arm(1)
    pos[0, 2] = [0.30, -0.80, 0]  # wrist observed too far away for the two bones
    pos[0, 3] = [0.30, -0.88, 0]
    bad = pos.copy()
    bad[0, 1] += [0.1, 0, 0]
    movable = np.zeros((1, 4), bool)
    movable[0, 1] = True
    out = project_bone_lengths(bad, movable, ARM, L)
    d1 = np.linalg.norm(out[0, 1] - out[0, 0])
    d2 = np.linalg.norm(out[0, 2] - out[0, 1])
    # the nearest feasible pose: a straight limb (the elbow on the shoulder-wrist line, both
    # bones too long and neither fixed joint moved) that shares the error between the bones
    assert d1 + d2 == pytest.approx(np.linalg.norm(pos[0, 2] - pos[0, 0]), abs=2e-3)
    assert d1 > 0.30 + 0.05 and d2 > 0.25 + 0.05
    np.testing.assert_array_equal(out[0, [0, 2, 3]], bad[0, [0, 2, 3]])
    assert np.isfinite(out).all()


def test_motion_stage_only_moves_filled_samples():
    pos = _arm(6)
    pos[:, 2, 0] += np.linspace(0, 0.02, 6)  # observed lengths drift a little (kept as they are)
    filled = np.zeros((6, 4), bool)
    filled[3, 3] = True
    pos[3, 3] += [0.0, -0.04, 0.0]
    m = Motion(positions=pos, time=np.arange(6) / 30, skeleton=ARM, filled=filled)
    out = bone_lengths(m, targets="calibrated")
    np.testing.assert_array_equal(out.positions[~filled], m.positions[~filled])
    observed = np.delete(np.linalg.norm(pos[:, 3] - pos[:, 2], axis=1), 3)
    want = float(np.median(observed))  # the calibrated length: median over unfilled frames
    assert np.linalg.norm(out.positions[3, 3] - out.positions[3, 2]) == pytest.approx(want, abs=1e-9)
    assert out.history[-1]["op"] == "constrain" and out.history[-1]["params"]["n_moved"] == 1
    # by default the hand follows the lengths at the span's edges (frames 2 and 4)
    edge = bone_lengths(m)
    np.testing.assert_array_equal(edge.positions[~filled], m.positions[~filled])
    target = 0.5 * (observed[2] + observed[3])
    # (to within the stage's slack beside its interval)
    assert np.linalg.norm(edge.positions[3, 3] - edge.positions[3, 2]) == pytest.approx(target, abs=_SLACK + 1e-9)
    assert edge.history[-1]["params"]["targets"] == "edges"


def _drifting_arm(n: int = 60) -> tuple[np.ndarray, np.ndarray]:
    """A swinging arm whose forearm length drifts from 0.24 to 0.28 m (a tracker's drift)."""
    t = np.arange(n) / 30
    ang = 0.8 * np.sin(2 * np.pi * 0.5 * t)
    fore = np.linspace(0.24, 0.28, n)
    pos = np.zeros((n, 4, 3))
    pos[:, 1] = [0.30, 0, 0]
    d = np.stack([np.sin(ang), -np.cos(ang), np.zeros(n)], axis=1)
    pos[:, 2] = pos[:, 1] + fore[:, None] * d
    pos[:, 3] = pos[:, 2] + 0.08 * d
    return pos, t


def _vel_steps(x: np.ndarray, a: int, b: int) -> list[float]:
    """|change of velocity| (m per frame) across each edge of the span a..b-1."""
    return [float(np.linalg.norm((x[e] - x[e - 1]) - (x[e - 1] - x[e - 2]))) for e in (a, b)]


def test_filled_span_follows_its_edges_without_a_step():
    pos, t = _drifting_arm()
    a, b = 48, 54                      # late in the take: the forearm is ~1.5 cm longer than its median
    filled = np.zeros(pos.shape[:2], bool)
    filled[a:b, 2] = True
    bad = pos.copy()
    bad[a:b, 2] += np.array([0.0, 0.02, 0.0])   # a fill that shortened the forearm
    m = Motion(positions=bad, time=t, skeleton=ARM, filled=filled)
    edge = np.asarray(bone_lengths(m).positions)
    cal = np.asarray(bone_lengths(m, targets="calibrated").positions)
    fore = lambda x: np.linalg.norm(x[a:b, 2] - x[a:b, 1], axis=1)  # noqa: E731
    truth_len = fore(pos)
    # the edges' lengths, interpolated: inside the plausible interval the stage computed
    goal, band = length_targets(bad, filled, ARM, L, t)
    assert (np.abs(fore(edge) - goal[a:b, 2]) <= band[a:b, 2] + _SLACK + 1e-9).all()
    # the calibrated length (the median) is more than 3 mm short here: the old stage's step
    assert np.abs(fore(cal) - truth_len).min() > 3e-3
    # no velocity step at the edges beyond the truth's own
    assert max(_vel_steps(edge[:, 2], a, b)) < max(_vel_steps(pos[:, 2], a, b)) + 1e-3
    assert max(_vel_steps(cal[:, 2], a, b)) > max(_vel_steps(pos[:, 2], a, b)) + 2e-3
    # the nearest such point: no further from the fill than the truth (which meets the lengths)
    moved = np.linalg.norm(edge[a:b, 2] - bad[a:b, 2], axis=1)
    assert (moved <= np.linalg.norm(pos[a:b, 2] - bad[a:b, 2], axis=1) + 1e-5).all()  # to ~5 um


def test_long_gap_relaxes_toward_the_calibrated_length():
    rng = np.random.default_rng(3)
    n = 400
    ln = np.empty(n)
    ln[0] = 0.0
    for i in range(1, n):              # AR(1) length wobble: correlation time ~3 frames, sd ~5 mm
        ln[i] = 0.7 * ln[i - 1] + rng.normal(0, 0.0035)
    ln += 0.30
    a, b = 200, 260
    ln[a - 1], ln[b] = 0.315, 0.312    # both edges 1.5 cm long
    sk = Skeleton.generic("bone", ["a", "b"], [-1, 0])
    pos = np.zeros((n, 2, 3))
    pos[:, 1, 0] = ln
    movable = np.zeros((n, 2), bool)
    movable[a:b, 1] = True
    goal, band = length_targets(pos, movable, sk, np.array([np.nan, 0.30]))
    assert abs(goal[a, 1] - 0.315) < 0.006                 # next to the edge: near the edge value
    assert abs(goal[(a + b) // 2, 1] - 0.30) < 1e-3        # mid-gap, 10 tau away: the calibrated
    assert band[(a + b) // 2, 1] > band[a, 1]              # and less sure there than at the edge
    np.testing.assert_array_equal(goal[~movable[:, 1], 1], 0.30)


def test_short_gap_between_steady_edges_interpolates_them():
    sk = Skeleton.generic("bone", ["a", "b"], [-1, 0])
    n = 100
    ln = np.linspace(0.30, 0.32, n)     # a slow drift: correlation does not decay
    pos = np.zeros((n, 2, 3))
    pos[:, 1, 1] = ln
    movable = np.zeros((n, 2), bool)
    movable[50:55, 1] = True
    goal, band = length_targets(pos, movable, sk, np.array([np.nan, 0.31]))
    np.testing.assert_allclose(goal[50:55, 1], ln[50:55], atol=1e-5)
    assert band[50:55, 1].max() < 2e-3


def test_straight_leg_knee_is_not_pushed_sideways():
    """Two pins almost in line: millimetres of length would move the knee by centimetres."""
    sk = Skeleton.generic("leg", ["hip", "knee", "ankle"], [-1, 0, 1])
    pos = np.zeros((1, 3, 3))
    pos[0, 1] = [0, -0.43, 0.0]
    pos[0, 2] = [0, -0.855, 0.0]        # hip-ankle 0.855 against bones 0.43 + 0.43
    movable = np.zeros((1, 3), bool)
    movable[0, 1] = True
    out = project_bone_lengths(pos, movable, sk, np.array([np.nan, 0.43, 0.43]))
    # exact lengths would put the knee 6 cm forward; it moves at most as far as the lengths are off
    assert np.linalg.norm(out[0, 1] - pos[0, 1]) <= 0.005 + 1e-9


def test_nan_and_root_stay_put():
    pos = _arm(3)
    pos[1, 2] = np.nan
    filled = np.zeros((3, 4), bool)
    filled[:, 0] = True  # a filled root has no parent: unchanged
    filled[1, 3] = True  # parent NaN: unchanged
    m = Motion(positions=pos, time=np.arange(3) / 30, skeleton=ARM, filled=filled)
    out = bone_lengths(m, lengths=L)
    np.testing.assert_array_equal(np.isnan(out.positions), np.isnan(pos))
    np.testing.assert_array_equal(out.positions[np.isfinite(pos)], pos[np.isfinite(pos)])


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [({"only_filled": "yes"}, "'only_filled' parameter of bone_lengths"),
     ({"lengths": np.ones(3)}, "'lengths' parameter of bone_lengths"),
     ({"targets": "middle"}, "'targets' parameter of bone_lengths")],
)
def test_bad_parameters(kwargs, match):
    m = Motion(positions=_arm(2), time=[0, 1 / 30], skeleton=ARM)
    with pytest.raises(ParameterError, match=match):
        bone_lengths(m, **kwargs)


def test_several_observed_children_share_the_correction():
    """A head-like joint with three observed children: all four lengths are met where possible."""
    sk = Skeleton.generic("star", ["neck", "head", "nose", "ear_l", "ear_r"], [-1, 0, 1, 1, 1])
    head = np.array([0.0, 0.2, 0.0])
    kids = np.array([[0.0, 0.25, 0.08], [0.07, 0.25, 0.0], [-0.07, 0.25, 0.0]])
    pos = np.zeros((1, 5, 3))
    pos[0, 1] = head
    pos[0, 2:] = kids
    lengths = np.r_[np.nan, np.linalg.norm(pos[0, 1:] - pos[0, [0, 1, 1, 1]], axis=1)]
    bad = pos.copy()
    bad[0, 1] += [0.02, -0.03, 0.01]
    movable = np.zeros((1, 5), bool)
    movable[0, 1] = True
    out = project_bone_lengths(bad, movable, sk, lengths)
    got = np.linalg.norm(out[0, 1:] - out[0, [0, 1, 1, 1]], axis=1)
    np.testing.assert_allclose(got, lengths[1:], atol=1e-4)
    np.testing.assert_allclose(out[0, 1], head, atol=1e-3)
