"""The bone-length constraint stage."""

from __future__ import annotations

import numpy as np
import pytest

from skelfix import Motion, ParameterError, Skeleton
from skelfix.constrain import bone_lengths, project_bone_lengths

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
    np.testing.assert_allclose(_lengths(out[2:3])[0], L[1:], atol=1e-12)
    np.testing.assert_array_equal(out[~movable], bad[~movable])
    # nothing moves further than it has to: the projection lands near the truth
    assert np.linalg.norm(out[2] - pos[2], axis=1).max() <= np.linalg.norm(offset) + 1e-12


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
    assert d1 / d2 == pytest.approx(0.30 / 0.25)
    assert np.isfinite(out).all()


def test_motion_stage_only_moves_filled_samples():
    pos = _arm(6)
    pos[:, 2, 0] += np.linspace(0, 0.02, 6)  # observed lengths drift a little (kept as they are)
    filled = np.zeros((6, 4), bool)
    filled[3, 3] = True
    pos[3, 3] += [0.0, -0.04, 0.0]
    m = Motion(positions=pos, time=np.arange(6) / 30, skeleton=ARM, filled=filled)
    out = bone_lengths(m)
    np.testing.assert_array_equal(out.positions[~filled], m.positions[~filled])
    observed = np.delete(np.linalg.norm(pos[:, 3] - pos[:, 2], axis=1), 3)
    want = float(np.median(observed))  # the calibrated length: median over unfilled frames
    assert np.linalg.norm(out.positions[3, 3] - out.positions[3, 2]) == pytest.approx(want, abs=1e-12)
    assert out.history[-1]["op"] == "constrain" and out.history[-1]["params"]["n_moved"] == 1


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
     ({"lengths": np.ones(3)}, "'lengths' parameter of bone_lengths")],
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
