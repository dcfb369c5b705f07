"""Issue 10 (causal): the look-ahead as a two-sided fill, the live model choice, the bench's
causal options, and the shortcut for joints never seen in the buffer."""

from __future__ import annotations

import numpy as np
import pytest

import skelfix
from skelfix import Motion, skeletons, take_frames
from skelfix.filling import get_method
from skelfix.stream import Compensator, run_causal
from skelfix.stream._window_model import mirrored_fill_row

SK = skeletons.get("kinect_v1")


def moving(n: int = 90, fps: float = 30.0) -> Motion:
    """Every joint on its own fast circle (30-60 cm/s): extrapolation errs, interpolation does not."""
    t = np.arange(n) / fps
    nj = SK.n_joints
    ph = np.linspace(0, np.pi, nj)
    r = np.linspace(0.05, 0.15, nj)
    w = np.linspace(3.0, 5.0, nj)
    pos = np.stack([r * np.cos(w * t[:, None] + ph), r * np.sin(w * t[:, None] + ph),
                    2.0 + 0.02 * np.sin(t)[:, None] + 0 * ph], axis=-1)
    pos[:, :, 0] += np.arange(nj) * 0.1
    return Motion(positions=pos, time=t, skeleton=SK, meta={"fps": fps})


@pytest.mark.parametrize("method", ["pchip", "linear"])
def test_a_gap_that_closes_inside_the_lookahead_is_filled_two_sided(method):
    m = moving()
    pos = np.array(m.positions, copy=True)
    j, a, b = 9, 40, 43                                  # 3 frames: closes inside K = 3
    pos[a:b, j] = np.nan
    cut = m.replace(positions=pos)
    k3 = run_causal(cut, lookahead=3, method=method, max_gap_s=1.0)
    # purely causal, with the joint's own velocity only (the pose model, which sees the other
    # joints' circles, would guess this regular motion well)
    k0 = run_causal(cut, lookahead=0, method=method, max_gap_s=1.0, model="position")
    err3 = np.linalg.norm(k3.positions[a:b, j] - m.positions[a:b, j], axis=-1).max()
    err0 = np.linalg.norm(k0.positions[a:b, j] - m.positions[a:b, j], axis=-1).max()
    offline = skelfix.fill(cut, method=method, max_gap_s=1.0)
    # the two-sided fill of the take, up to the window's end (at the gap's first frame the return
    # is the window's last sample, so pchip takes its end-point derivative there; equality with
    # the window's own fill is tests/test_stream.py's)
    np.testing.assert_allclose(k3.positions[a:b, j], offline.positions[a:b, j], atol=1e-3, rtol=0)
    assert err0 > 0.005                                  # extrapolating this motion errs (> 5 mm)
    # two-sided: far below the extrapolation (linear's own two-sided error on a circle is larger)
    assert err3 < (0.2 if method == "pchip" else 0.5) * err0


def test_a_longer_gap_ramps_into_the_two_sided_fill_and_lands_on_the_joint():
    m = moving()
    pos = np.array(m.positions, copy=True)
    j, a, b = 9, 40, 52
    pos[a:b, j] = np.nan
    out = run_causal(m.replace(positions=pos), lookahead=3, method="pchip", max_gap_s=1.0)
    offline = skelfix.fill(m.replace(positions=pos), method="pchip", max_gap_s=1.0)
    err = np.linalg.norm(out.positions[a:b, j] - m.positions[a:b, j], axis=-1)
    # the last frame before the return is (almost) the two-sided fill: the ramp weight is (1/4)^3
    last_off = np.linalg.norm(out.positions[b - 1, j] - offline.positions[b - 1, j])
    step = np.linalg.norm(out.positions[b - 1, j] - out.positions[b - 2, j])
    assert last_off < 0.05 * err[: b - a - 3].max()
    assert err[-1] < err[: b - a - 3].max()
    assert step < 0.05                                   # no jump on the way in


def test_the_live_default_model_is_the_pose_model():
    # chosen on the bench (docs/benchmarks.md, "Causal mode and live latency (causal)"): the pose
    # model had the fewest rows above 1.5x and the lowest worst ratio on masks A, B and a third draw
    assert Compensator(SK).model == "pose"
    assert Compensator(SK, model="prior").model == "prior"


@pytest.mark.slow   # the prior adapts its covariance (an eigendecomposition) at every lost frame
def test_the_prior_model_carries_a_lost_arm_with_the_learned_prior():
    from skelfix.io import example_path

    m = take_frames(skelfix.read(example_path()), slice(0, 300))
    truth = np.array(m.positions)
    pos = truth.copy()                    # (the clip's own low-confidence samples are kept)
    js = [m.skeleton.joints.index(n) for n in ("ELBOW_LEFT", "WRIST_LEFT", "HAND_LEFT")]
    spans = [(80, 100), (150, 170), (220, 240)]
    for a, b in spans:
        pos[a:b, js] = np.nan
    cut = m.replace(positions=pos, confidence=None)

    def err(model: str) -> tuple[float, np.ndarray]:
        out = run_causal(cut, lookahead=0, model=model)
        e = [np.linalg.norm(out.positions[a:b, js] - truth[a:b, js], axis=-1).mean() for a, b in spans]
        return float(np.mean(e)), out.positions

    e_prior, p_prior = err("prior")
    e_pos, _ = err("position")
    _, p_mixed = err("mixed")
    assert e_prior < 0.7 * e_pos          # the arm moves with what the prior says, not on its own
    assert np.nanmax(np.abs(p_prior - p_mixed)) > 0.02   # and it is not the fallback model


def test_mirrored_fill_row_closes_the_gap_with_the_last_observed_sample():
    rng = np.random.default_rng(1)
    pos = rng.normal(size=(12, SK.n_joints, 3))
    t = np.arange(12) / 30
    pos[7:, 4] = np.nan                                   # lost 5 frames ago, still lost
    pos[:, 5] = np.nan                                    # never seen: nothing to close it with
    want = np.zeros(SK.n_joints, dtype=bool)
    want[[4, 5]] = True
    row = mirrored_fill_row(get_method("linear"), pos, t, want, SK)
    np.testing.assert_allclose(row[4], pos[6, 4], atol=1e-12)   # linear between equal ends
    assert np.isnan(row[5]).all() and np.isnan(row[np.flatnonzero(~want)]).all()


def test_joints_never_seen_keep_the_tracker_value_and_the_rest_is_still_repaired():
    m = moving(60)
    conf = np.ones((60, SK.n_joints))
    conf[:, 11] = 0.0                                     # never tracked (a guessed hand)
    pos = np.array(m.positions, copy=True)
    pos[30:33, 4] = np.nan                                # a real gap elsewhere
    comp = Compensator(SK, lookahead=3, method="pchip")
    out = []
    for f in range(60):
        out += comp.push(pos[f], conf[f], t=float(m.time[f]))
    out += comp.flush()
    got = np.stack([fr.positions for fr in out])
    np.testing.assert_array_equal(got[:, 11], pos[:, 11])            # the tracker's value
    assert all(fr.unrepaired[11] and not fr.filled[11] for fr in out)
    assert all(out[f].filled[4] for f in range(30, 33))
    assert np.linalg.norm(got[30:33, 4] - m.positions[30:33, 4], axis=-1).max() < 0.01


def test_bench_passes_the_causal_options_to_the_compensator():
    from skelfix.bench import run_benchmark
    from skelfix.bench.data import from_motion

    seq = from_motion(moving(200), id="moving")
    res = {mdl: run_benchmark(sequences=[seq], methods=["pchip"], modes=["causal"], lookahead=3,
                              gap_frames=[15], patterns=["joint"], reps=4, seed=0,
                              causal_options={"model": mdl}, progress=None)
           for mdl in ("pose", "position")}
    assert res["position"].meta["settings"]["causal_options"] == {"model": "position"}
    meds = {mdl: [r["med_mm"] for r in r_ if r["mode"] == "causal"] for mdl, r_ in res.items()}
    assert meds["pose"] != meds["position"]
