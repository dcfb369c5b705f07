"""The online compensator: equality with the offline fill on the same window, bounded latency,
bodies, dropped frames, extrapolation and blending, run_causal, sources."""

from __future__ import annotations

import numpy as np
import pytest

import skelfix
from skelfix import Motion, skeletons, take_frames
from skelfix.filling import methods
from skelfix.stream import Compensator, run_causal

SK = skeletons.get("azure_kinect")

# online-suitable methods that exist in the registry now (others land in parallel)
_CANDIDATES = ("linear", "pchip", "spline", "static", "dynamic", "dsra", "kalman", "rigid", "pattern")
METHODS = [m for m in _CANDIDATES if m in methods()]


def synthetic(n: int = 120, fps: float = 30.0, seed: int = 0, sk=SK) -> Motion:
    """A smooth, plausible skeleton: fixed bone lengths, each bone swinging about its parent."""
    rng = np.random.default_rng(seed)
    t = np.arange(n) / fps
    nj = sk.n_joints
    length = rng.uniform(0.05, 0.3, nj)
    base = rng.normal(size=(nj, 3))
    base /= np.linalg.norm(base, axis=1, keepdims=True)
    freq = rng.uniform(0.3, 1.2, nj)
    amp = rng.uniform(0.2, 0.8, nj)
    pos = np.zeros((n, nj, 3))
    root = np.stack([0.3 * np.sin(0.5 * t), 0.05 * np.cos(t), 2.0 + 0.2 * np.sin(0.3 * t)], axis=1)
    for j in sk.order:
        p = sk.parents[j]
        if p < 0:
            pos[:, j] = root
            continue
        ang = amp[j] * np.sin(2 * np.pi * freq[j] * t)
        axis = np.cross(base[j], [0.0, 0.0, 1.0])
        axis /= np.linalg.norm(axis)
        d = (base[j][None] * np.cos(ang)[:, None] + np.cross(axis, base[j])[None] * np.sin(ang)[:, None])
        pos[:, j] = pos[:, p] + length[j] * d
    return Motion(positions=pos, time=t, skeleton=sk, meta={"fps": fps})


def cut(m: Motion, spans: list[tuple[int, int, int]]) -> Motion:
    """NaN gaps ``(joint, start, stop)``."""
    pos = np.array(m.positions, copy=True)
    for j, a, b in spans:
        pos[a:b, j] = np.nan
    return m.replace(positions=pos)


def replay(comp: Compensator, m: Motion, body=0) -> list:
    out = []
    conf = m.confidence
    for f in range(m.n_frames):
        out += comp.push(m.positions[f], None if conf is None else conf[f], t=float(m.time[f]), body=body)
    return out


# -- latency: exactly K frames -------------------------------------------------------------------
@pytest.mark.parametrize("k", [0, 1, 3, 7])
def test_each_frame_emitted_exactly_k_frames_later(k):
    m = cut(synthetic(40), [(7, 10, 14)])
    comp = Compensator(SK, lookahead=k, method="linear")
    for f in range(m.n_frames):
        ready = comp.push(m.positions[f], t=float(m.time[f]))
        assert [r.index for r in ready] == ([f - k] if f >= k else [])
    tail = comp.flush()
    assert [r.index for r in tail] == list(range(max(0, m.n_frames - k), m.n_frames))


# -- equality with the offline fill on the same window ------------------------------------------
@pytest.mark.parametrize("method", METHODS)
@pytest.mark.parametrize(("k", "history", "gaps"), [
    (3, 20, [(7, 30, 33)]),                            # gap shorter than K: wholly windowed fill
    (5, 30, [(7, 30, 34), (8, 30, 34), (9, 30, 34)]),  # a hand chain
    (6, 15, [(20, 40, 43), (1, 50, 52), (26, 60, 65)]),
])
def test_online_equals_offline_fill_of_the_window(method, k, history, gaps):
    m = cut(synthetic(90), gaps)
    comp = Compensator(SK, lookahead=k, method=method, history=history, max_gap_s=1.0)
    out = {fr.index: fr for fr in replay(comp, m) + comp.flush()}
    n_checked = 0
    for j, a, b in gaps:
        ramping = False
        for e in range(a, b):
            fr = out[e]
            lo, hi = max(0, e - history), min(m.n_frames - 1, e + k)
            offline = skelfix.fill(take_frames(m, slice(lo, hi + 1)), method=method, max_gap_s=1.0)
            if fr.extrapolated[j]:
                # only when the window could not fill it, or while ramping out of an extrapolation
                assert ramping or not offline.filled[e - lo, j]
                ramping = True
                continue
            np.testing.assert_allclose(fr.positions, offline.positions[e - lo], atol=1e-9, rtol=0)
            assert fr.filled[j] == offline.filled[e - lo, j]
            n_checked += 1
    assert n_checked >= 1     # (a method may leave a windowed gap unfilled; then both are NaN)


def test_observed_frames_pass_through_untouched():
    m = cut(synthetic(60), [(5, 20, 30)])
    out = run_causal(m, lookahead=3, method="linear", blend_frames=0)
    obs = ~np.isnan(m.positions[..., 0])
    assert np.array_equal(out.positions[obs], m.positions[obs])
    assert not out.filled[obs].any()
    assert out.filled[20:30, 5].all()


# -- extrapolation and blending -----------------------------------------------------------------
@pytest.mark.parametrize("model", ["bone", "mixed", "pose"])
@pytest.mark.parametrize("k", [0, 3])
def test_long_gap_is_extrapolated_then_blended_without_jump(k, model):
    truth = synthetic(120, seed=3)
    m = cut(truth, [(7, 40, 70)])                           # 1 s gap of WRIST_LEFT
    out = run_causal(m, lookahead=k, method="linear", max_gap_s=2.0, blend_frames=4, model=model)
    assert out.filled[40:70, 7].all()
    assert np.isfinite(out.positions[40:70, 7]).all()
    if model == "bone":
        # extrapolated at the learned bone length from the (observed) parent
        bone = np.linalg.norm(out.positions[40:70 - k, 7] - out.positions[40:70 - k, 6], axis=1)
        true_len = np.linalg.norm(truth.positions[0, 7] - truth.positions[0, 6])
        np.testing.assert_allclose(bone, true_len, rtol=1e-6)
    # no jump: the largest step across the whole stretch is like the motion's own steps
    steps = np.linalg.norm(np.diff(out.positions[35:80, 7], axis=0), axis=1)
    true_steps = np.linalg.norm(np.diff(truth.positions[35:80, 7], axis=0), axis=1)
    assert steps.max() < 3 * true_steps.max()


@pytest.mark.parametrize(("k", "blend", "n_blended"), [
    (0, 3, 3),     # purely causal: the offset left at the return fades over 3 observed frames
    (0, 0, 0),     # blending off: the output jumps to the observation
    (3, 3, 0),     # look-ahead: the ramp inside the gap already arrives at the observation
])
def test_return_from_extrapolation(k, blend, n_blended):
    truth = synthetic(120, seed=8)
    m = cut(truth, [(7, 40, 60)])
    out = run_causal(m, lookahead=k, method="linear", max_gap_s=2.0, blend_frames=blend)
    after = slice(60, 70)
    changed = ~np.all(out.positions[after, 7] == m.positions[after, 7], axis=1)
    assert changed.tolist() == [True] * n_blended + [False] * (10 - n_blended)
    assert out.filled[after, 7].tolist() == changed.tolist()
    if n_blended:
        off = np.linalg.norm(out.positions[60:60 + n_blended, 7] - m.positions[60:60 + n_blended, 7], axis=1)
        assert (np.diff(off) < 0).all()            # the offset shrinks frame by frame


@pytest.mark.parametrize("model", ["bone", "mixed", "pose"])
def test_extrapolated_joint_moves_with_the_body(model):
    """A whole body walking at 1 m/s: a lost wrist must come along, not stay behind."""
    m = synthetic(120, seed=6)
    walk = np.zeros((120, 1, 3))
    walk[:, 0, 0] = m.time * 1.0
    m = cut(m.replace(positions=m.positions + walk), [(7, 40, 70)])
    out = run_causal(m, lookahead=0, method="linear", max_gap_s=2.0, model=model)
    lag = out.positions[69, 7, 0] - out.positions[69, 6, 0]       # wrist relative to elbow, in x
    assert abs(lag) < 0.35                                        # a held wrist would be 1 m behind


def rigid_body(n: int = 150, seed: int = 2) -> Motion:
    """One fixed pose turning about the vertical (±0.8 rad at 0.4 Hz) while it walks on at 0.5 m/s."""
    m = synthetic(n, seed=seed)
    t = m.time
    pose = m.positions[0] - m.positions[0, 0]
    ang = 0.8 * np.sin(2 * np.pi * 0.4 * t)
    c, s = np.cos(ang), np.sin(ang)
    rot = np.zeros((n, 3, 3))
    rot[:, 0, 0], rot[:, 0, 2], rot[:, 1, 1], rot[:, 2, 0], rot[:, 2, 2] = c, s, 1.0, -s, c
    trans = np.stack([0.5 * t, 0.1 * np.sin(3 * t), 2.0 + 0.2 * np.sin(t)], axis=1)
    return m.replace(positions=np.einsum("nab,jb->nja", rot, pose) + trans[:, None])


ARM = [6, 7, 8, 9, 10]     # ELBOW_LEFT and everything below it (the bench's "chain")


def test_pose_model_carries_a_lost_chain_with_a_rigidly_moving_body():
    truth = rigid_body()
    m = cut(truth, [(j, 80, 110) for j in ARM])          # 1 s, the whole arm below the shoulder

    def err(**kw):
        out = run_causal(m, lookahead=0, method="linear", max_gap_s=2.0, **kw)
        assert out.filled[80:110][:, ARM].all()
        return np.linalg.norm(out.positions[80:110, ARM] - truth.positions[80:110, ARM], axis=2)

    # the pose model alone (hand-over at once): rigid motion is linear in the observed joints'
    # offsets, so it is reproduced up to the ridge penalty's bias
    alone = err(model="pose", handover_s=1e-3)
    assert alone.max() < 0.005
    # with the default hand-over from the joint's own velocity, and against the older models
    pose, mixed, bone = err(model="pose"), err(model="mixed"), err(model="bone")
    assert pose.mean() < 0.5 * min(mixed.mean(), bone.mean())
    assert pose[-10:].max() < 0.2 * mixed[-10:].max()


@pytest.mark.parametrize("k", [0, 3])
def test_extrapolated_chain_keeps_its_bone_lengths(k):
    """The joints of a lost arm are estimated one by one; each is kept, from its parent as
    repaired (the shoulder observed, the elbow and the rest extrapolated), within the lengths its
    bone took in the buffered window: here every bone is rigid, so at exactly that length."""
    truth = synthetic(150, seed=4)
    m = cut(truth, [(j, 80, 110) for j in ARM])
    par = np.array(SK.parents)[ARM]
    n_ex = 30 - k                                       # frames before the ramp into the fill

    def lengths(**kw):
        out = run_causal(m, lookahead=k, method="linear", max_gap_s=2.0, **kw)
        assert out.filled[80:110][:, ARM].all()
        bone = np.linalg.norm(out.positions[:, ARM] - out.positions[:, par], axis=2)
        return bone[80:80 + n_ex], bone[79]

    kept, start = lengths()
    np.testing.assert_allclose(kept, np.broadcast_to(start, kept.shape), rtol=0, atol=1e-9)
    free, start = lengths(keep_lengths=False)
    assert np.abs(free - start).max() > 1e-3             # without it the model's bones stretch


def test_pose_model_keeps_going_when_one_of_its_joints_is_lost_during_the_gap():
    """A joint the lost arm's pose model reads (WRIST_RIGHT, later in the repair order than the
    arm) is lost for four frames during the arm's gap: the model takes its value from the last
    emitted frame instead of switching the arm to the fallback model for those frames."""
    truth = rigid_body()
    m = cut(truth, [(j, 80, 110) for j in ARM] + [(14, 90, 94)])
    out = run_causal(m, lookahead=0, method="linear", max_gap_s=2.0, model="pose", handover_s=1e-3)
    err = np.linalg.norm(out.positions[80:110, ARM] - truth.positions[80:110, ARM], axis=2)
    assert err.max() < 0.005          # as without the second loss (the fallback was 70-80 mm off)


def test_pose_model_falls_back_to_mixed_with_too_few_frames_to_learn_from():
    truth = synthetic(80, seed=7)
    m = cut(truth, [(7, 12, 40)])         # the gap starts 12 frames into the session (< 20)
    a = run_causal(m, lookahead=3, method="linear", max_gap_s=2.0, model="pose")
    b = run_causal(m, lookahead=3, method="linear", max_gap_s=2.0, model="mixed")
    np.testing.assert_array_equal(a.positions, b.positions)
    m2 = cut(truth, [(7, 45, 70)])         # 45 frames in: the pose model is used
    a2 = run_causal(m2, lookahead=3, method="linear", max_gap_s=2.0, model="pose")
    b2 = run_causal(m2, lookahead=3, method="linear", max_gap_s=2.0, model="mixed")
    assert not np.allclose(a2.positions[45:70, 7], b2.positions[45:70, 7])


def test_pose_model_does_not_swing_a_limb_that_was_still_while_it_learned():
    """A still body with jitter; the arms start to wave (poses never seen) as a leg is lost."""
    n = 150
    m = synthetic(n, seed=3)
    rng = np.random.default_rng(3)
    pos = np.repeat(m.positions[:1], n, axis=0)
    amp = np.where(np.arange(n) < 80, 0.02, 0.6)
    for k, j in enumerate(range(4, 18)):                  # both arms
        pos[:, j, 1] += amp * np.sin(2 * np.pi * (0.7 + 0.1 * k) * m.time + k)
        pos[:, j, 0] += amp * np.cos(2 * np.pi * (0.5 + 0.07 * k) * m.time)
    truth = m.replace(positions=pos + rng.normal(scale=0.002, size=pos.shape))
    leg = [19, 20, 21]                                    # KNEE_LEFT and below
    out = run_causal(cut(truth, [(j, 85, 115) for j in leg]), lookahead=3, method="linear",
                     max_gap_s=2.0)
    err = np.linalg.norm(out.positions[85:115, leg] - truth.positions[85:115, leg], axis=2)
    # the regression's weights on the arms come from the jitter only; without the range clamp
    # the waving arms swing the leg by 35 mm here
    assert err.max() < 0.025


def test_pose_model_state_is_bounded_over_many_chain_gaps():
    truth = rigid_body(120)
    m = cut(truth, [(j, 60, 90) for j in ARM])
    comp = Compensator(SK, lookahead=3, method="linear", history=40)
    comp.push(m.positions[0], t=0.0)
    s = comp._bodies[0]

    def nbytes() -> int:
        return sum(v.nbytes for v in vars(s).values() if isinstance(v, np.ndarray))

    size = nbytes()
    used = 0
    for f in range(1, 1200):                # ten sessions' worth of arm gaps in one body
        comp.push(m.positions[f % 120], t=f / 30)
        used += int(s.px_on.any())
        assert comp._bodies[0] is s
    assert used > 100                       # the pose model ran
    assert nbytes() == size


def test_first_extrapolated_frames_follow_the_motion():
    truth = synthetic(120, seed=4)
    m = cut(truth, [(13, 50, 80)])
    out = run_causal(m, lookahead=0, method="linear", max_gap_s=2.0, model="bone")
    err = np.linalg.norm(out.positions[50:53, 13] - truth.positions[50:53, 13], axis=1)
    hold = np.linalg.norm(truth.positions[49, 13] - truth.positions[50:53, 13], axis=1)
    assert (err <= hold + 1e-12).all()     # better than holding the last value


def test_gap_longer_than_max_gap_s_stays_missing_after_the_limit():
    m = cut(synthetic(120), [(7, 30, 90)])
    out = run_causal(m, lookahead=0, method="linear", max_gap_s=0.5, blend_frames=0)
    assert out.filled[30:45, 7].all()            # 0.5 s of extrapolation
    assert np.isnan(out.positions[47:90, 7]).all()


# -- bodies, dropped frames, leaving -------------------------------------------------------------
def test_several_bodies_are_independent():
    a = cut(synthetic(60, seed=1), [(7, 20, 23)])
    b = cut(synthetic(60, seed=2), [(20, 30, 32)])
    comp = Compensator(SK, lookahead=3, method="linear")
    out = []
    for f in range(60):
        out += comp.push(a.positions[f], t=float(a.time[f]), body="a")
        out += comp.push(b.positions[f], t=float(b.time[f]), body=7)
    out += comp.flush()
    ra = run_causal(a, lookahead=3, method="linear", max_gap_s=1.0)
    rb = run_causal(b, lookahead=3, method="linear", max_gap_s=1.0)
    pa = np.stack([f.positions for f in out if f.body == "a"])
    pb = np.stack([f.positions for f in out if f.body == 7])
    np.testing.assert_array_equal(pa, ra.positions)
    np.testing.assert_array_equal(pb, rb.positions)


def test_dropped_frames_use_real_time():
    m = synthetic(60)
    keep = np.ones(60, bool)
    keep[[21, 22, 23]] = False                 # the tracker dropped three frames
    d = cut(take_frames(m, keep), [(7, 20, 21)])   # frame 24 of the original is row 21
    out = run_causal(d, lookahead=2, method="linear")
    t = d.time
    w = (t[20] - t[19]) / (t[21] - t[19])
    expect = (1 - w) * d.positions[19, 7] + w * d.positions[21, 7]
    np.testing.assert_allclose(out.positions[20, 7], expect, atol=1e-12)


def test_body_that_leaves_is_flushed_and_comes_back_fresh():
    m = synthetic(30)
    comp = Compensator(SK, lookahead=3, method="linear", leave_after_s=0.5)
    out = []
    for f in range(10):
        out += comp.push(m.positions[f], t=float(m.time[f]), body=1)
        out += comp.push(m.positions[f], t=float(m.time[f]), body=2)
    for f in range(10, 30):                      # body 2 leaves
        out += comp.push(m.positions[f], t=float(m.time[f]), body=1)
    b2 = [fr.index for fr in out if fr.body == 2]
    assert b2 == list(range(10))                 # its held frames came out when it left
    assert comp.bodies == (1,)
    assert np.isfinite(comp.bone_lengths(2)[1:]).all()   # calibration kept for a return
    back = comp.push(m.positions[0], t=5.0, body=2)     # 4 s later: now body 1 has left
    assert [(fr.body, fr.index) for fr in back] == [(1, 27), (1, 28), (1, 29)]
    assert comp.bodies == (2,)


def test_confidence_below_threshold_is_repaired():
    m = synthetic(40)
    conf = np.ones((40, SK.n_joints))
    conf[15:17, 7] = 0.5                          # LOW: a guess, treated as missing
    m = m.replace(confidence=conf)
    comp = Compensator(SK, lookahead=3, method="linear")
    out = {f.index: f for f in replay(comp, m) + comp.flush()}
    assert out[15].filled[7] and out[16].filled[7] and not out[14].filled[7]
    lin = m.positions[14, 7] + (m.positions[17, 7] - m.positions[14, 7]) / 3
    np.testing.assert_allclose(out[15].positions[7], lin, atol=1e-12)


def test_bounded_state_does_not_grow_with_session_length():
    m = synthetic(50)
    comp = Compensator(SK, lookahead=3, method="linear", history=20)
    for f in range(50):
        comp.push(m.positions[f], t=float(m.time[f]))
    s = comp._bodies[0]
    sizes = (s.pos.nbytes, s.obs.nbytes, s.bl_ring.nbytes)
    for f in range(2000):
        comp.push(m.positions[f % 50], t=2.0 + f / 30)
    assert (s.pos.nbytes, s.obs.nbytes, s.bl_ring.nbytes) == sizes
    assert s.pos.shape[0] == 20 + 3 + 1


def test_bone_lengths_are_learned_online():
    m = synthetic(60, seed=5)
    comp = Compensator(SK, lookahead=0, method="linear")
    replay(comp, m)
    true = np.linalg.norm(m.positions[0, 1:] - m.positions[0, np.array(SK.parents[1:])], axis=1)
    np.testing.assert_allclose(comp.bone_lengths()[1:], true, rtol=1e-9)
    assert np.isnan(comp.bone_lengths()[0])


# -- run_causal -----------------------------------------------------------------------------------
def test_run_causal_keeps_frames_and_records_history():
    m = cut(synthetic(50), [(7, 20, 26)])
    out = run_causal(m, lookahead=3, method="linear", max_gap_s=1.0)
    assert out.n_frames == m.n_frames and np.array_equal(out.time, m.time)
    assert out.history[-1]["op"] == "stream"
    assert out.history[-1]["params"]["lookahead"] == 3
    assert out.filled[20:26, 7].all() and out.filled.sum() == 6
    assert m.filled.sum() == 0                  # input untouched


# -- bad input ---------------------------------------------------------------------------------
@pytest.mark.parametrize(("kwargs", "match"), [
    ({"lookahead": -1}, "'lookahead' parameter of Compensator must be an int >= 0"),
    ({"lookahead": 1.5}, "'lookahead' parameter"),
    ({"history": 1}, "'history' parameter of Compensator must be an int >= 2"),
    ({"max_gap_s": 0}, "'max_gap_s' parameter"),
    ({"min_confidence": 2}, "'min_confidence' parameter"),
    ({"model": "kalman"}, "'model' parameter of Compensator must be 'bone', 'position', 'mixed', 'prior'"),
    ({"fit_frames": 1}, "'fit_frames' parameter"),
    ({"handover_s": 0}, "'handover_s' parameter"),
    ({"keep_lengths": 1}, "'keep_lengths' parameter of Compensator must be a bool"),
    ({"method": "nope"}, "'method' parameter of fill must be one of"),
    ({"method": "linear", "bogus": 1}, "has no parameter"),
])
def test_bad_parameters(kwargs, match):
    with pytest.raises(skelfix.ParameterError, match=match):
        Compensator(SK, **kwargs)


def test_bad_frames():
    comp = Compensator(SK, lookahead=1, method="linear")
    with pytest.raises(skelfix.DataError, match=r"expected \(32, 3\)"):
        comp.push(np.zeros((20, 3)), t=0.0)
    with pytest.raises(skelfix.DataError, match=r"confidence .* expected \(32,\)"):
        comp.push(np.zeros((32, 3)), np.ones(3), t=0.0)
    comp.push(np.zeros((32, 3)), t=1.0)
    with pytest.raises(skelfix.DataError, match="timestamps must increase per body"):
        comp.push(np.zeros((32, 3)), t=1.0)


@pytest.mark.parametrize("method", [m for m in ("linear", "pchip", "kalman") if m in METHODS])
def test_online_equals_offline_window_on_a_real_recording(method):
    """The bundled Azure Kinect clip: its own LOW-confidence stretches are the gaps."""
    from skelfix.io import example_path

    m = take_frames(skelfix.read(example_path()), slice(0, 150))
    k, history = 3, 30
    comp = Compensator(m.skeleton, lookahead=k, method=method, history=history)
    out = replay(comp, m) + comp.flush()
    pos = np.array(m.positions, copy=True)
    pos[~skelfix.observed_mask(m)] = np.nan
    masked = m.replace(positions=pos, confidence=None)
    n_checked = 0
    for fr in out:
        todo = fr.filled & ~fr.extrapolated
        if not todo.any():
            continue
        e = fr.index
        lo, hi = max(0, e - history), min(m.n_frames - 1, e + k)
        offline = skelfix.fill(take_frames(masked, slice(lo, hi + 1)), method=method, max_gap_s=1.0)
        np.testing.assert_allclose(fr.positions[todo], offline.positions[e - lo][todo], atol=1e-9, rtol=0)
        assert offline.filled[e - lo][todo].all()
        n_checked += int(todo.sum())
    assert n_checked > 20


# -- online jump test (max_speed_mps) ---------------------------------------------------------

def _replay(m, glitch, **kw):
    c = Compensator(m.skeleton, **kw)
    out = []
    for f in range(m.n_frames):
        out += c.push(glitch[f], m.confidence[f], t=float(m.time[f]))
    out += c.flush()
    return np.array([o.positions for o in out]), c.stats


@pytest.mark.parametrize("length", [1, 2, 3])
def test_glitches_within_the_lookahead_are_rejected_and_filled(length):
    m = skelfix.read(skelfix.io.example_path())
    m = m[0] if isinstance(m, list) else m
    k = m.skeleton.index("KNEE_RIGHT")
    clean = np.asarray(m.positions)
    glitch = clean.copy()
    glitch[100:100 + length, k] += [0.6, 0.0, 0.0]       # the tracker throws the knee 60 cm away
    plain, st0 = _replay(m, glitch, lookahead=3)
    fixed, st1 = _replay(m, glitch, lookahead=3, max_speed_mps=10.0)
    err_plain = np.linalg.norm(plain[100:100 + length, k] - clean[100:100 + length, k], axis=1)
    err_fixed = np.linalg.norm(fixed[100:100 + length, k] - clean[100:100 + length, k], axis=1)
    assert st0["rejected"] == 0 and np.allclose(err_plain, 0.6)
    assert st1["rejected"] == length
    assert err_fixed.max() < 0.02                         # filled from the real samples around it
    # every other observed sample goes out as it came (estimates of other lost joints may use
    # the knee, so those can differ)
    seen = np.asarray(m.confidence) >= 0.75
    seen[:, k] = False
    np.testing.assert_array_equal(fixed[seen], plain[seen])
    np.testing.assert_array_equal(fixed[seen], clean[seen])


def test_jump_test_keeps_longer_glitches_and_clean_data():
    m = skelfix.read(skelfix.io.example_path())
    m = m[0] if isinstance(m, list) else m
    k = m.skeleton.index("KNEE_RIGHT")
    clean = np.asarray(m.positions)
    a, _ = _replay(m, clean, lookahead=3)
    b, st = _replay(m, clean, lookahead=3, max_speed_mps=10.0)
    assert st["rejected"] == 0
    np.testing.assert_array_equal(a, b)                   # nothing rejected on the real clip
    long = clean.copy()
    long[100:104, k] += [0.6, 0.0, 0.0]                   # 4 frames: longer than the look-ahead
    _, st = _replay(m, long, lookahead=3, max_speed_mps=10.0)
    assert st["rejected"] == 0                            # cannot be told from a real move: kept
    with pytest.raises(skelfix.ParameterError, match="max_speed_mps"):
        Compensator(m.skeleton, lookahead=0, max_speed_mps=10.0)
    with pytest.raises(skelfix.ParameterError, match="max_speed_mps"):
        Compensator(m.skeleton, lookahead=3, max_speed_mps=-1.0)
