"""Detectors on real recordings: real low-confidence runs, injected errors found at the right frames,
and few false positives on clean real frames."""

from __future__ import annotations

import numpy as np
import pytest

import skelfix
from conftest import shared
from skelfix import Motion, ParameterError, skeletons
from skelfix.calibrate import calibrate
from skelfix.detect import (
    bone_length,
    collision,
    find_problems,
    joint_limit,
    jump,
    left_right_swap,
    low_confidence,
    mask,
)
from skelfix.detect._geometry import joint_angles, segment_distance
from skelfix.flags import runs


def _read(*parts: str) -> Motion:
    m = skelfix.read(shared(*parts))
    return m[0] if isinstance(m, list) else m


@pytest.fixture(scope="module")
def squat() -> Motion:
    """Azure Kinect squats, 99 % observed: the clean real recording the injections go into."""
    return _read("azure_kinect", "sevivi", "squatting.csv.gz")


def _with(m: Motion, pos: np.ndarray) -> Motion:
    return m.replace(positions=pos)


def _new_flags(before: np.ndarray, after: np.ndarray) -> set[tuple[int, int]]:
    return {(int(f), int(j)) for f, j in np.argwhere(after & ~before)}


# -- low confidence: real occlusion runs ----------------------------------------------------------

@pytest.mark.parametrize("parts, joint, min_share", [
    (("azure_kinect", "sevivi", "walking.csv.gz"), "HAND_LEFT", 1.0),  # hands NONE throughout
    (("azure_kinect", "sevivi", "walking.csv.gz"), "THUMB_RIGHT", 1.0),
    (("azure_kinect", "pymocapviewer", "azure_positions.csv"), None, 0.0),
])
def test_low_confidence_matches_real_tracker_levels(parts, joint, min_share) -> None:
    m = _read(*parts)
    f = low_confidence(m)["low_confidence"]
    present = ~np.isnan(m.positions[..., 0])
    np.testing.assert_array_equal(f, present & (m.confidence < 0.75))
    assert f.any()
    if joint is not None:
        j = m.skeleton.index(joint)
        assert f[:, j].mean() >= min_share
    spans = low_confidence(m).spans()
    assert all(s["stop"] > s["start"] for s in spans)
    # the real occlusion runs have varied lengths, not just single frames
    lengths = {s["stop"] - s["start"] for s in spans}
    assert len(lengths) > 3


# -- bone length -----------------------------------------------------------------------------------

def test_injected_bone_stretch_flags_the_wrong_end(squat: Motion) -> None:
    sk = squat.skeleton
    cal = calibrate(squat)
    base = bone_length(squat, calibration=cal)["bone_length"]
    pos = np.array(squat.positions)
    e, w = sk.index("ELBOW_LEFT"), sk.index("WRIST_LEFT")
    hand = [w, *sk.descendants(w)]
    # frames 100-109: the wrist and everything on it slides 8 cm down the forearm (forearm +30 %)
    d = pos[100:110, w] - pos[100:110, e]
    shift = 0.08 * d / np.linalg.norm(d, axis=1, keepdims=True)
    for j in hand:
        pos[100:110, j] += shift
    # frames 200-209: the elbow alone is thrown 12 cm outward, away from shoulder and wrist alike
    s = sk.index("SHOULDER_LEFT")
    out = pos[200:210, e] - 0.5 * (pos[200:210, s] + pos[200:210, w])
    pos[200:210, e] += 0.12 * out / np.linalg.norm(out, axis=1, keepdims=True)
    for c, p in ((e, s), (w, e)):  # precondition: both arm bones really are 25 % off
        before = np.linalg.norm(squat.positions[200:210, c] - squat.positions[200:210, p], axis=1)
        after = np.linalg.norm(pos[200:210, c] - pos[200:210, p], axis=1)
        assert (after > 1.25 * before).all()
    got = _new_flags(base, bone_length(_with(squat, pos), calibration=cal)["bone_length"])
    expected = {(f, w) for f in range(100, 110)} | {(f, e) for f in range(200, 210)}
    assert got == expected


def test_bone_length_false_positives_on_clean_frames(squat: Motion) -> None:
    f = bone_length(squat)["bone_length"]
    assert f.mean() < 0.005


# -- joint limits ----------------------------------------------------------------------------------

def _rotate(v: np.ndarray, axis: np.ndarray, deg: float) -> np.ndarray:
    """Rodrigues rotation of rows ``v`` about unit rows ``axis``."""
    th = np.radians(deg)
    k = axis / np.linalg.norm(axis, axis=1, keepdims=True)
    return (v * np.cos(th) + np.cross(k, v) * np.sin(th)
            + k * (k * v).sum(1, keepdims=True) * (1 - np.cos(th)))


def test_injected_elbow_hyperextension_is_caught(squat: Motion) -> None:
    sk = squat.skeleton
    s, e, w = (sk.index(j) for j in ("SHOULDER_LEFT", "ELBOW_LEFT", "WRIST_LEFT"))
    pos = np.array(squat.positions)
    ang = joint_angles(sk, pos, np.asarray(squat.time))[:, e]
    # pick 10 frames where the real elbow is clearly bent (flexion 30-100 deg)
    cand = np.flatnonzero((ang > 80) & (ang < 150))
    start = int(cand[len(cand) // 2])
    rows = np.arange(start, start + 10)
    assert ((ang[rows] > 60) & (ang[rows] < 170)).all()
    u_in = pos[rows, e] - pos[rows, s]
    u_out = pos[rows, w] - pos[rows, e]
    flex_axis = np.cross(u_in, u_out)
    length = np.linalg.norm(u_out, axis=1, keepdims=True)
    # bend the forearm 30 deg *backwards* (about the opposite of the flexion axis); the hand turns
    # with it, rigidly about the elbow
    new_dir = _rotate(u_in / np.linalg.norm(u_in, axis=1, keepdims=True), -flex_axis, 30.0)
    old_dir = u_out / length
    axis = np.cross(old_dir, new_dir)
    turn = np.degrees(np.arccos(np.clip((old_dir * new_dir).sum(1), -1, 1)))
    for j in (w, *sk.descendants(w)):
        rel = pos[rows, j] - pos[rows, e]
        pos[rows, j] = pos[rows, e] + np.stack([_rotate(rel[i:i + 1], axis[i:i + 1], turn[i])[0]
                                                for i in range(len(rows))])
    hyper = _with(squat, pos)
    got_ang = joint_angles(sk, pos, np.asarray(squat.time))[rows, e]
    np.testing.assert_allclose(got_ang, 210.0, atol=0.5)  # read as 30 deg of hyperextension
    base = joint_limit(squat)["joint_limit"]
    got = _new_flags(base, joint_limit(hyper)["joint_limit"])
    assert got == {(int(f), j) for f in rows for j in (e, w)}


@pytest.mark.parametrize("skeleton", ["azure_kinect", "kinect_v2", "kinect_v1"])
def test_every_inner_joint_has_a_documented_limit(skeleton: str) -> None:
    sk = skeletons.get(skeleton)
    for name, (lo, hi) in sk.angle_limits.items():
        j = sk.index(name)
        assert sk.parents[j] >= 0 and sk.children[j], name
        assert 0 <= lo < hi <= 200
    for side in ("LEFT", "RIGHT") if skeleton == "azure_kinect" else ("Left", "Right"):
        elbow = f"ELBOW_{side}" if skeleton == "azure_kinect" else f"Elbow{side}"
        knee = f"KNEE_{side}" if skeleton == "azure_kinect" else f"Knee{side}"
        assert sk.angle_limits[elbow][1] > 180 and sk.angle_limits[knee][1] > 180  # hyperextension
    doc = (skelfix_root() / "docs" / "joint_limits.md").read_text(encoding="utf-8")
    assert f"## {skeleton}" in doc
    for name in sk.angle_limits:
        assert f"`{name}`" in doc


def skelfix_root():
    from pathlib import Path

    return Path(__file__).resolve().parent.parent


# -- collision -------------------------------------------------------------------------------------

def test_segment_distance_table() -> None:
    P = np.array
    cases = [  # p1, q1, p2, q2, distance
        (P([0, 0, 0]), P([1, 0, 0]), P([0, 1, 0]), P([1, 1, 0]), 1.0),  # parallel
        (P([0, 0, 0]), P([1, 0, 0]), P([0.5, -1, 1]), P([0.5, 1, 1]), 1.0),  # crossing, offset in z
        (P([0, 0, 0]), P([1, 0, 0]), P([2, 0, 0]), P([3, 0, 0]), 1.0),  # collinear, apart
        (P([0, 0, 0]), P([0, 0, 0]), P([3, 4, 0]), P([3, 4, 0]), 5.0),  # two points
        (P([0, 0, 0]), P([1, 0, 0]), P([0.5, 0, 0]), P([0.5, 2, 0]), 0.0),  # touching
    ]
    got = segment_distance(*(np.stack([c[i] for c in cases]).astype(float) for i in range(4)))
    np.testing.assert_allclose(got, [c[4] for c in cases], atol=1e-12)


def test_injected_hand_through_torso(squat: Motion) -> None:
    sk = squat.skeleton
    pos = np.array(squat.positions)
    h, tip, w = sk.index("HAND_LEFT"), sk.index("HANDTIP_LEFT"), sk.index("WRIST_LEFT")
    pelvis, chest = sk.index("PELVIS"), sk.index("SPINE_CHEST")
    rows = np.arange(300, 308)
    inside = 0.5 * (pos[rows, pelvis] + pos[rows, chest])
    shift = inside - pos[rows, h]
    pos[rows, h] += shift
    pos[rows, tip] += shift
    base = collision(squat)["collision"]
    got = _new_flags(base, collision(_with(squat, pos))["collision"])
    assert {(int(f), j) for f in rows for j in (h, tip)} <= got
    assert {f for f, _ in got} == set(rows.tolist())  # nowhere else
    assert {j for _, j in got} <= {h, tip, w, sk.index("THUMB_LEFT")}  # only the intruding hand


# -- jumps and swaps -------------------------------------------------------------------------------

def test_injected_spike_and_excursion_are_jumps(squat: Motion) -> None:
    sk = squat.skeleton
    pos = np.array(squat.positions)
    k = sk.index("KNEE_RIGHT")
    a = sk.index("ANKLE_LEFT")
    pos[150, k] += [0.0, 0.5, 0.0]  # one-frame spike of 50 cm
    pos[250:255, a] += [0.6, 0.0, 0.0]  # tracker jumps away for 5 frames, then back
    base = jump(squat)["jump"]
    got = _new_flags(base, jump(_with(squat, pos))["jump"])
    assert got == {(150, k)} | {(f, a) for f in range(250, 255)}


def test_jump_uses_real_timestamps() -> None:
    sk = skeletons.get("kinect_v1")
    n = 10
    pos = np.zeros((n, 20, 3))
    pos[5:, 3, 0] = 0.5  # the head moves 0.5 m between frames 4 and 5
    fast = Motion(positions=pos, time=np.arange(n) / 30, skeleton=sk)  # 15 m/s: impossible
    slow = Motion(positions=pos, time=np.r_[np.arange(5) / 30, 5 / 30 + 1 + np.arange(5) / 30],
                  skeleton=sk)  # a 1 s drop-out: 0.5 m/s, fine
    assert jump(fast)["jump"][5, 3] and jump(fast)["jump"].sum() == 1
    assert not jump(slow)["jump"].any()


def test_injected_leg_swap(squat: Motion) -> None:
    sk = squat.skeleton
    pos = np.array(squat.positions)
    pairs = [(sk.index(f"{j}_LEFT"), sk.index(f"{j}_RIGHT")) for j in ("KNEE", "ANKLE", "FOOT")]
    rows = slice(120, 150)
    for left, right in pairs:
        pos[rows, [left, right]] = pos[rows, [right, left]]
    base = left_right_swap(squat)["left_right_swap"]
    assert not base.any()
    got = _new_flags(base, left_right_swap(_with(squat, pos))["left_right_swap"])
    assert got == {(f, j) for f in range(120, 150) for p in pairs for j in p}


# -- false positives on real recordings ------------------------------------------------------------

FP = [  # recording, upper bound on the share of observed samples each detector flags (docs/detection.md)
    (("azure_kinect", "sevivi", "squatting.csv.gz"), 0.005),
    (("azure_kinect", "sevivi", "walking.csv.gz"), 0.005),
    (("azure_kinect", "sevivi", "3d_hand_movement.csv.gz"), 0.005),
    (("azure_kinect", "pymocapviewer", "azure_positions.csv"), 0.005),
    (("kinect_v2", "labanotation", "Ges03_drawlines.csv"), 0.05),
    (("kinect_v1", "precog", "Seq3_1.csv"), 0.07),
]


@pytest.mark.parametrize("parts, bound", FP)
def test_false_positive_rate_on_real_recordings(parts, bound) -> None:
    m = _read(*parts)
    flags = find_problems(m)
    obs = skelfix.observed_mask(m)
    for reason in ("bone_length", "joint_limit", "collision", "jump", "left_right_swap"):
        rate = (flags[reason] & obs).sum() / obs.sum()
        assert rate < bound, (reason, rate)


# -- the aggregator --------------------------------------------------------------------------------

def test_find_problems_runs_all_and_routes_options(squat: Motion) -> None:
    all_flags = find_problems(squat)
    assert set(all_flags.masks) == {"missing", "low_confidence", "bone_length", "joint_limit",
                                    "collision", "jump", "left_right_swap"}
    assert all_flags.details["calibration"]["skeleton"] == "azure_kinect"
    strict = find_problems(squat, reasons=["jump"], max_speed_mps=0.5)
    assert set(strict.masks) == {"jump"}
    assert strict["jump"].sum() > all_flags["jump"].sum()
    np.testing.assert_array_equal(find_problems(squat, reasons=["low_confidence"])["low_confidence"],
                                  low_confidence(squat)["low_confidence"])
    masked = mask(squat, all_flags)
    assert np.isnan(masked.positions[all_flags.any()]).all()


@pytest.mark.parametrize("kwargs, match", [
    ({"reasons": ["teleport"]}, "'reasons' parameter of find_problems"),
    ({"max_speed": 3}, "none of the detectors"),
    ({"reasons": ["missing"], "tolerance": 0.2}, "none of the detectors \\['missing'\\]"),
    ({"tolerance": -1}, "'tolerance' parameter of bone_length must be a float > 0"),
    ({"radius_scale": 0}, "'radius_scale' parameter of collision"),
    ({"max_speed_mps": "fast"}, "'max_speed_mps' parameter of jump"),
    ({"ratio": 0}, "'ratio' parameter of left_right_swap"),
    ({"margin_deg": -5}, "'margin_deg' parameter of joint_limit"),
])
def test_bad_options(kwargs, match) -> None:
    m = Motion(positions=np.zeros((3, 20, 3)), time=[0, 0.1, 0.2], skeleton=skeletons.get("kinect_v1"))
    with pytest.raises(ParameterError, match=match):
        find_problems(m, **kwargs)


def test_detectors_on_empty_and_all_missing() -> None:
    sk = skeletons.get("azure_kinect")
    for n in (0, 1, 5):
        m = Motion(positions=np.full((n, 32, 3), np.nan), time=np.arange(n) / 30, skeleton=sk)
        f = find_problems(m)
        assert f.shape == (n, 32)
        assert f["missing"].sum() == n * 32
        assert sum(int(f[r].sum()) for r in f.masks if r != "missing") == 0
        assert runs(f["jump"][:, 0]) == []


# -- properties ------------------------------------------------------------------------------------

from hypothesis import given  # noqa: E402
from hypothesis import strategies as st  # noqa: E402
from hypothesis.extra.numpy import arrays  # noqa: E402

_pts = arrays(np.float64, (4, 3), elements=st.floats(-2, 2, allow_nan=False, width=32))


@given(_pts)
def test_segment_distance_matches_dense_sampling(p: np.ndarray) -> None:
    d = float(segment_distance(p[0], p[1], p[2], p[3]))
    s = np.linspace(0, 1, 201)
    a = p[0] + s[:, None] * (p[1] - p[0])
    b = p[2] + s[:, None] * (p[3] - p[2])
    brute = np.linalg.norm(a[:, None] - b[None], axis=2).min()
    assert d <= brute + 1e-9  # never more than any sampled pair
    step = max(np.linalg.norm(p[1] - p[0]), np.linalg.norm(p[3] - p[2])) / 200
    assert brute - d <= step + 1e-9  # and within the sampling step of the best one


def test_detectors_do_not_depend_on_the_camera_pose(squat: Motion) -> None:
    """Rotating and moving the whole recording changes no flag (all tests use the body's own axes)."""
    th = np.radians(70.0)
    rot = np.array([[np.cos(th), 0, np.sin(th)], [0, 1, 0], [-np.sin(th), 0, np.cos(th)]])
    moved = _with(squat, np.asarray(squat.positions) @ rot.T + [1.0, -0.5, 2.0])
    a, b = find_problems(squat), find_problems(moved)
    for reason in a.masks:
        np.testing.assert_array_equal(a[reason], b[reason], err_msg=reason)


def test_injected_arm_swap_with_hands_together_follows_the_wrists() -> None:
    # the bundled squat clip: the hands are held together in front, the thumbs too close (< 10 cm)
    # to tell left from right by themselves; they must swap with the wrists they hang from, and the
    # clavicles (not swapped, also close together) must not follow the shoulders
    m = skelfix.read(skelfix.io.example_path())
    m = m[0] if isinstance(m, list) else m
    sk = m.skeleton
    pos = np.array(m.positions)
    arm = [(sk.index(f"{j}_LEFT"), sk.index(f"{j}_RIGHT"))
           for j in ("SHOULDER", "ELBOW", "WRIST", "HAND", "HANDTIP", "THUMB")]
    for a, b in arm:
        pos[100:140, [a, b]] = pos[100:140, [b, a]]
    thumbs = [sk.index("THUMB_LEFT"), sk.index("THUMB_RIGHT")]
    apart = np.linalg.norm(m.positions[:, thumbs[0]] - m.positions[:, thumbs[1]], axis=-1)
    assert (apart[[99, 100, 139, 140]] < 0.1).all()   # at both swap steps: too close to tell
    base = left_right_swap(m)["left_right_swap"]
    assert not base.any()
    got = _new_flags(base, left_right_swap(_with(m, pos))["left_right_swap"])
    assert got == {(f, j) for f in range(100, 140) for p in arm for j in p}
