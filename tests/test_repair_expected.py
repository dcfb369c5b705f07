"""The repair report's per-gap ``expected_error_mm`` (pseudo-gaps beside each gap)."""

from __future__ import annotations

import numpy as np
import pytest

import skelfix
from conftest import shared
from skelfix import Motion, ParameterError, skeletons
from skelfix.filling import get_method
from skelfix.flags import runs
from skelfix.pipeline import expected_errors, repair


def _moving(n: int = 60) -> Motion:
    sk = skeletons.get("kinect_v1")
    t = np.arange(n) / 30
    rng = np.random.default_rng(0)
    base = rng.normal(size=(1, sk.n_joints, 3)) * 0.3
    pos = base + np.sin(2 * np.pi * 0.7 * t)[:, None, None] * np.array([0.2, 0.1, 0.05])
    return Motion(positions=pos, time=t, skeleton=sk)


def test_every_filled_span_gets_an_expected_error_and_it_can_be_switched_off():
    m = _moving()
    pos = np.array(m.positions)
    pos[20:26, 7] = np.nan
    pos[40:43, 3] = np.nan
    m = m.replace(positions=pos, op="cut", params={})
    _, rep = repair(m, method="spline")
    filled = rep.to_dict()["filled"]
    assert [(f["joint"], f["start"], f["stop"]) for f in filled] == [
        (m.joints[7], 20, 26), (m.joints[3], 40, 43)]
    for f in filled:
        assert f["expected_error_from"] == "pseudo-gaps beside it"
        assert 0 <= f["expected_error_mm"] < 50
    _, rep2 = repair(m, method="spline", expected_error=False)
    assert all("expected_error_mm" not in f for f in rep2.to_dict()["filled"])


@pytest.mark.parametrize(("joint", "span", "source", "n_pseudo"), [
    (7, (5, 10), "pseudo-gaps beside it", 1),   # no room before (start of recording): only after
    (8, (3, 8), "similar gaps", 0),             # no room either side: joint 7's pseudo-gap is used
    (9, (30, 35), "pseudo-gaps beside it", 2),  # one a side (expected_error.PER_SIDE)
])
def test_expected_error_sources(joint, span, source, n_pseudo):
    m = _moving()
    pos = np.array(m.positions)
    pos[5:10, 7] = np.nan
    pos[3:8, 8] = np.nan
    pos[12:30, 8] = np.nan          # longer than max_gap_s below: stays missing, blocks pseudo-gaps
    pos[30:35, 9] = np.nan
    masked = m.replace(positions=pos, op="cut", params={})
    out = skelfix.fill(masked, method="linear", max_gap_s=0.3)
    wrote = np.asarray(out.filled)
    got = {(e["joint"], e["start"], e["stop"]): e
           for e in expected_errors(masked, wrote, get_method("linear"), constrain=False)}
    e = got[(joint, *span)]
    assert e["expected_error_from"] == source
    assert e["n_pseudo_gaps"] == n_pseudo
    assert e["expected_error_mm"] is not None and e["expected_error_mm"] >= 0


def test_expected_error_parameter_is_checked():
    with pytest.raises(ParameterError, match="expected_error"):
        repair(_moving(), expected_error="yes")


def test_expected_error_is_honest_on_a_real_recording():
    """Gaps cut into observed data: actual error against the report's expected error."""
    m = skelfix.read(shared("azure_kinect", "sevivi", "squatting.csv.gz"))
    m = m[0] if isinstance(m, list) else m
    obs = skelfix.observed_mask(m)
    truth = np.where(obs[..., None], m.positions, np.nan)
    rng = np.random.default_rng(1)
    pos = truth.copy()
    cut = np.zeros(obs.shape, dtype=bool)
    wrist = [m.joints.index(n) for n in m.joints if "WRIST" in n.upper() or "ELBOW" in n.upper()
             or "KNEE" in n.upper() or "ANKLE" in n.upper()]
    for j in wrist:
        for length in (6, 20):
            for _ in range(3):
                a = int(rng.integers(80, m.n_frames - 80))
                if obs[a - 40:a + length + 40, j].all() and not cut[a - 40:a + length + 40, j].any():
                    cut[a:a + length, j] = True
    pos[cut] = np.nan
    masked = Motion(positions=pos, time=m.time, skeleton=m.skeleton)
    fm = get_method("dsra")
    est = fm.fill_array(pos.copy(), m.time, fillable=cut, skeleton=m.skeleton)
    exp = {(e["joint"], e["start"]): e["expected_error_mm"]
           for e in expected_errors(masked, cut, fm, constrain=False)}
    ratios = []
    for j in range(m.n_joints):
        for a, b in runs(cut[:, j]):
            act = 1000 * np.linalg.norm(est[a:b, j] - truth[a:b, j], axis=1).mean()
            ratios.append(act / max(exp[(j, a)], 1e-3))
    r = np.array(ratios)
    assert r.size >= 10
    assert 0.3 < np.median(r) < 2.0          # neither wildly optimistic nor pessimistic
    assert np.mean(r < 2.0) >= 0.75          # most gaps within twice the expected error
