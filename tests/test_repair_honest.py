"""What ``repair`` writes: the constraint sees the final values, and the expected error describes it."""

from __future__ import annotations

import numpy as np
import pytest

import skelfix.constrain as constrain_mod
from skelfix import Motion, ParameterError, Skeleton
from skelfix.constrain import bone_lengths, length_stats, length_targets, unfilled_lengths
from skelfix.expected_error import pseudo_gap_errors, span_difficulty
from skelfix.filling import get_method
from skelfix.pipeline import expected_errors, repair

ARM = Skeleton.generic("arm", ["shoulder", "elbow", "wrist"], [-1, 0, 1])
FPS = 30.0


def _rotating_arm(n: int = 150, turn_hz: float = 0.8) -> Motion:
    """A static shoulder and elbow; the wrist turns about the elbow at a constant 0.25 m."""
    t = np.arange(n) / FPS
    pos = np.zeros((n, 3, 3))
    pos[:, 1] = [0.30, 0.0, 0.0]
    ang = 2 * np.pi * turn_hz * t
    pos[:, 2] = pos[:, 1] + 0.25 * np.stack([np.cos(ang), np.sin(ang), np.zeros(n)], axis=1)
    return Motion(positions=pos, time=t, skeleton=ARM, confidence=np.ones((n, 3)))


def test_the_constraint_sees_kept_tracker_values():
    """A filled wrist beside an elbow kept unrepaired (its low-confidence gap is too long to fill)
    is constrained against the elbow value the output holds, not left at the fill's chord."""
    m = _rotating_arm()
    conf = np.array(m.confidence)
    conf[10:70, 1] = 0.0            # 2 s of guessed elbow: longer than max_gap_s, kept
    pos = np.array(m.positions)
    pos[36:42, 2] = np.nan           # 6 frames of wrist lost: filled (a chord of the circle)
    m = m.replace(positions=pos, confidence=conf, op="cut", params={})
    out, _ = repair(m, method="linear", max_gap_s=1.0, expected_error=False)
    assert np.asarray(out.unrepaired)[10:70, 1].all() and not np.asarray(out.filled)[10:70, 1].any()
    x = np.asarray(out.positions)
    np.testing.assert_array_equal(x[10:70, 1], np.asarray(m.positions)[10:70, 1])  # kept as is
    length = np.linalg.norm(x[36:42, 2] - x[36:42, 1], axis=1)
    np.testing.assert_allclose(length, 0.25, atol=1e-3)
    # without the constraint the chord is centimetres short: the check above is not trivially met
    raw, _ = repair(m, method="linear", max_gap_s=1.0, expected_error=False, constrain=False)
    raw_len = np.linalg.norm(np.asarray(raw.positions)[36:42, 2] - np.asarray(raw.positions)[36:42, 1],
                             axis=1)
    assert raw_len.min() < 0.24


def test_length_statistics_are_measured_once_per_repair(monkeypatch):
    calls = []
    real = constrain_mod._timescales

    def counting(*a, **k):
        calls.append(1)
        return real(*a, **k)

    monkeypatch.setattr(constrain_mod, "_timescales", counting)
    m = _rotating_arm()
    pos = np.array(m.positions)
    pos[36:42, 2] = np.nan
    pos[90:95, 2] = np.nan
    repair(m.replace(positions=pos, op="cut", params={}), method="linear")
    assert len(calls) == 1   # the real fill's constraint; the pseudo-gap pass reuses them


def test_given_statistics_give_the_same_targets():
    m = _rotating_arm()
    rng = np.random.default_rng(0)
    pos = np.array(m.positions) + rng.normal(scale=0.003, size=m.positions.shape)
    mov = np.zeros(pos.shape[:2], dtype=bool)
    mov[40:50, 2] = True
    L = np.array([np.nan, 0.30, 0.25])
    st = length_stats(pos, mov, ARM, L, m.time)
    a = length_targets(pos, mov, ARM, L, m.time)
    b = length_targets(pos, mov, ARM, L, m.time, stats=st)
    np.testing.assert_array_equal(a[0], b[0])
    np.testing.assert_array_equal(a[1], b[1])
    other = length_stats(pos, mov, ARM, np.array([np.nan, np.nan, 0.25]), m.time)
    with pytest.raises(ParameterError, match="other bones"):
        length_targets(pos, mov, ARM, L, m.time, stats=other)


def _circle(n: int = 200, radius: float = 0.3, hz: float = 0.7) -> Motion:
    """One joint at constant speed on a circle: every span of a length errs the same by its chord."""
    t = np.arange(n) / FPS
    sk = Skeleton.generic("pts", ["a", "b"], [-1, -1])
    ang = 2 * np.pi * hz * t
    pos = np.zeros((n, 2, 3))
    pos[:, 0] = radius * np.stack([np.cos(ang), np.sin(ang), np.zeros(n)], axis=1)
    pos[:, 1] = [0.0, 0.0, 1.0]
    return Motion(positions=pos, time=t, skeleton=sk)


@pytest.mark.parametrize("m_frames", [3, 8, 20])
def test_expected_error_equals_a_known_error(m_frames):
    m = _circle()
    pos = np.array(m.positions)
    cut = np.zeros(pos.shape[:2], dtype=bool)
    cut[100:100 + m_frames, 0] = True
    pos[cut] = np.nan
    masked = m.replace(positions=pos, op="cut", params={})
    fm = get_method("linear")
    est = fm.fill_array(pos.copy(), m.time, fillable=cut, skeleton=m.skeleton)
    actual = 1000 * np.linalg.norm(est[cut] - np.asarray(m.positions)[cut], axis=1).mean()
    # the error of the chord, computed on the circle (edge angles -h, h; frame k at angle phi_k,
    # the chord point at s_k = k / (m + 1)): the same at every position on the circle
    w = 2 * np.pi * 0.7 / FPS
    half = w * (m_frames + 1) / 2
    k = np.arange(1, m_frames + 1)
    phi, s_k = w * k - half, k / (m_frames + 1)
    arc = np.stack([np.cos(phi), np.sin(phi)], axis=1)
    chord = np.stack([np.full(m_frames, np.cos(half)), (2 * s_k - 1) * np.sin(half)], axis=1)
    assert actual == pytest.approx(1000 * 0.3 * np.linalg.norm(arc - chord, axis=1).mean(), rel=1e-6)
    (e,) = expected_errors(masked, cut, fm, constrain=False)
    assert e["n_pseudo_gaps"] == 2          # one a side (PER_SIDE)
    (e2,) = expected_errors(masked, cut, fm, constrain=False, per_side=2)
    assert e2["n_pseudo_gaps"] == 4
    assert e["expected_error_mm"] == pytest.approx(actual, rel=1e-3, abs=0.01)


def test_pseudo_gaps_in_slower_motion_are_scaled_to_the_gap():
    """A hand fixed to its wrist on a widening spiral: the only pseudo-gap (after the gap) moves
    faster and curves more; its error, rescaled by the wrist's chord and the hand's edge speed,
    predicts the gap's error, where the raw pseudo-gap error is more than 1.5x too high."""
    n = 200
    t = np.arange(n) / FPS
    sk = Skeleton.generic("arm", ["wrist", "hand"], [-1, 0])
    ang = 2 * np.pi * 1.0 * t
    radius = 0.05 + 1.0 * t
    pos = np.zeros((n, 2, 3))
    pos[:, 0] = radius[:, None] * np.stack([np.cos(ang), np.sin(ang), np.zeros(n)], axis=1)
    pos[:, 1] = pos[:, 0] + [0.0, 0.0, 0.08]
    truth = pos.copy()
    cut = np.zeros((n, 2), dtype=bool)
    cut[3:11, 1] = True             # no room for a pseudo-gap before it
    pos[cut] = np.nan
    masked = Motion(positions=pos, time=t, skeleton=sk)
    fm = get_method("linear")
    est = fm.fill_array(pos.copy(), t, fillable=cut, skeleton=sk)
    actual = 1000 * np.linalg.norm(est[cut] - truth[cut], axis=1).mean()
    (e,) = expected_errors(masked, cut, fm, constrain=False, per_side=1)
    assert e["n_pseudo_gaps"] == 1
    ((pa, pb, raw),) = pseudo_gap_errors(masked, cut, fm, constrain=False, per_side=1)[1][0]
    assert 1000 * raw > 1.5 * actual
    assert e["expected_error_mm"] == pytest.approx(actual, rel=0.15)
    ps, chord, speed = span_difficulty(pos, t, sk.parents, 1, 3, 11)
    assert ps == [0] and chord > 0 and speed > 0


def test_expected_error_describes_the_constrained_output():
    """The pseudo-gap fills go through the same constraint: the estimate follows what is written
    (a linear fill of a turning wrist is a short chord; the constraint puts it back on the circle)."""
    m = _rotating_arm(n=240, turn_hz=0.5)
    pos = np.array(m.positions)
    cut = np.zeros(pos.shape[:2], dtype=bool)
    cut[110:120, 2] = True
    pos[cut] = np.nan
    masked = Motion(positions=pos, time=m.time, skeleton=ARM)
    fm = get_method("linear")
    est = fm.fill_array(pos.copy(), m.time, fillable=cut, skeleton=ARM)
    filled = masked.replace(positions=np.where(cut[..., None], est, pos), filled=cut, op="fill",
                            params={})
    L = unfilled_lengths(filled)
    st = length_stats(filled.positions, cut, ARM, L, m.time)
    written = np.asarray(bone_lengths(filled, lengths=L, stats=st).positions)
    truth = np.asarray(m.positions)
    act_c = 1000 * np.linalg.norm(written[cut] - truth[cut], axis=1).mean()
    act_raw = 1000 * np.linalg.norm(est[cut] - truth[cut], axis=1).mean()
    assert act_c < 0.7 * act_raw     # the constraint matters here
    (e_c,) = expected_errors(masked, cut, fm, constrain=True, lengths=L, stats=st)
    (e_raw,) = expected_errors(masked, cut, fm, constrain=False)
    assert e_c["expected_error_mm"] == pytest.approx(act_c, rel=0.05)
    assert e_raw["expected_error_mm"] == pytest.approx(act_raw, rel=0.05)


def test_pseudo_gap_errors_per_side_is_checked():
    m = _circle()
    cut = np.zeros(m.positions.shape[:2], dtype=bool)
    with pytest.raises(ParameterError, match="per_side"):
        pseudo_gap_errors(m, cut, get_method("linear"), per_side=0)
