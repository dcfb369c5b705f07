"""The established baselines against analytic signals, and against their peer implementations."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from conftest import shared
from skelfix import Motion, fill, skeletons
from skelfix.filling import methods
from skelfix.filling._base import Gap
from skelfix.filling.pattern import kabsch, rank_donors

SK = skeletons.get("kinect_v1")  # 20 joints
N = 150
T = np.arange(N) / 30.0


def _motion(pos: np.ndarray, gap: tuple[int, int, int] = (5, 60, 75)) -> tuple[Motion, np.ndarray]:
    j, a, b = gap
    inp = pos.copy()
    inp[a:b, j] = np.nan
    return Motion(positions=inp, time=T, skeleton=SK), pos


def _err_mm(out: Motion, truth: np.ndarray, gap: tuple[int, int, int] = (5, 60, 75)) -> float:
    j, a, b = gap
    return float(np.linalg.norm(out.positions[a:b, j] - truth[a:b, j], axis=1).max() * 1000)


def _rigid_body_motion(seed: int = 0) -> np.ndarray:
    """Every joint fixed in one rigid body that rotates and translates."""
    rng = np.random.default_rng(seed)
    local = rng.normal(0, 0.3, (SK.n_joints, 3))
    rot = Rotation.from_rotvec(np.outer(np.sin(T), [0.3, 1.0, 0.2])).as_matrix()
    trans = np.stack([0.5 * T, 0.1 * np.sin(3 * T), 2 + 0 * T], axis=1)
    return np.einsum("nij,kj->nki", rot, local) + trans[:, None]


def _low_rank_motion(seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    latent = np.stack([np.sin(2 * np.pi * 0.5 * T), np.cos(2 * np.pi * 0.3 * T), T], axis=1)
    mix = rng.normal(0, 0.04, (3, SK.n_joints * 3))
    # joints a body's width apart: PCA's distance weights (sigma 200 mm) see their neighbours
    return (latent @ mix).reshape(N, SK.n_joints, 3) + rng.normal(0, 0.1, (1, SK.n_joints, 3))


def _poly(deg: int) -> np.ndarray:
    rng = np.random.default_rng(deg)
    c = rng.normal(0, 0.3, (deg + 1, SK.n_joints, 3))
    return sum(c[k] * (T[:, None, None] ** k) for k in range(deg + 1))


# method, signal, largest error (mm) in the gap
CASES = [
    ("linear", "poly1", 1e-9),
    ("pchip", "poly1", 1e-9),
    ("spline", "poly1", 1e-9),
    ("spline", "poly3", 1e-6),
    ("pattern", "translate", 1e-9),
    ("rigid", "rigid_body", 1e-6),
    ("pca", "low_rank", 0.1),
    ("kalman", "low_rank", 1.0),
]


def _signal(name: str) -> np.ndarray:
    if name == "poly1":
        return _poly(1)
    if name == "poly3":
        return _poly(3)
    if name == "translate":  # every joint = a common trajectory + its own constant offset
        rng = np.random.default_rng(1)
        common = np.stack([np.sin(T), np.cos(2 * T), 0.3 * T], axis=1)
        return common[:, None] + rng.normal(0, 0.3, (1, SK.n_joints, 3))
    if name == "rigid_body":
        return _rigid_body_motion()
    return _low_rank_motion()


@pytest.mark.parametrize(("method", "signal", "max_err_mm"), CASES)
def test_exact_on_the_signal_it_models(method, signal, max_err_mm):
    m, truth = _motion(_signal(signal))
    out = fill(m, method=method, max_gap_s=None)
    assert out.filled[60:75, 5].all()
    assert _err_mm(out, truth) <= max_err_mm


@pytest.mark.parametrize(("method", "signal", "min_err_mm"), [
    ("linear", "poly3", 1.0),       # a straight line cannot follow a cubic
    ("pattern", "rigid_body", 1.0),  # a translating donor cannot follow a rotation
])
def test_wrong_model_is_not_exact(method, signal, min_err_mm):
    m, truth = _motion(_signal(signal))
    assert _err_mm(fill(m, method=method, max_gap_s=None), truth) >= min_err_mm


def test_kabsch_recovers_rotation_and_translation():
    rng = np.random.default_rng(3)
    src = rng.normal(size=(5, 3))
    rot = Rotation.from_rotvec([0.3, -1.2, 0.5]).as_matrix()
    r, t = kabsch(src, src @ rot.T + [1.0, -2.0, 0.5])
    np.testing.assert_allclose(r, rot, atol=1e-12)
    np.testing.assert_allclose(t, [1.0, -2.0, 0.5], atol=1e-12)
    assert np.linalg.det(r) == pytest.approx(1.0)


def test_donors_ranked_by_rigidity():
    pos = _low_rank_motion()
    pos[:, 7] = pos[:, 3] + [0.1, 0.0, 0.0]  # joint 7 rides rigidly on joint 3
    pos[60:75, 7] = np.nan
    ranked = rank_donors(pos, T, Gap(7, 60, 75), context_s=2.0)
    assert ranked[0] == 3


def test_kalman_edge_correction_meets_the_edges():
    pos = _low_rank_motion() + 0.01 * np.sin(7 * T)[:, None, None]  # some off-model motion
    m, truth = _motion(pos)
    plain = fill(m, method="kalman", max_gap_s=None, edge_correction=False)
    corr = fill(m, method="kalman", max_gap_s=None, edge_correction=True)
    assert _err_mm(corr, truth) < _err_mm(plain, truth) + 1e-9


PEERS = [("spline", "gapfill_spline"), ("pattern", "gapfill_pattern"), ("rigid", "gapfill_rigid")]


@pytest.mark.parametrize(("ours", "peer"), PEERS)
def test_peer_agrees_on_analytic_signal(ours, peer):
    if peer not in methods():
        pytest.skip("gapfill is not installed")
    sig = {"spline": "poly3", "pattern": "translate", "rigid": "rigid_body"}[ours]
    m, truth = _motion(_signal(sig))
    a = fill(m, method=ours, max_gap_s=None)
    b = fill(m, method=peer, max_gap_s=None)
    assert b.filled[60:75, 5].all()
    assert _err_mm(b, truth) <= max(_err_mm(a, truth) * 1.05, 1e-3)


@pytest.mark.parametrize(("ours", "peer"), PEERS)
def test_peer_med_within_5_percent_on_a_real_recording(ours, peer):
    if peer not in methods():
        pytest.skip("gapfill is not installed")
    from skelfix.bench import run_benchmark
    from skelfix.bench.data import load

    seqs, _ = load([shared("azure_kinect", "sevivi", "squatting.csv.gz")])
    res = run_benchmark(sequences=seqs, methods=[ours, peer], gap_frames=(6, 15), patterns=("joint",),
                        modes=("two-sided",), reps=6, seed=1)
    by = {(r["method"], r["gap_frames"]): r["med_mm"] for r in res}
    for g in (6, 15):
        assert by[(peer, g)] == pytest.approx(by[(ours, g)], rel=0.05)


def test_kalman_update_equals_the_textbook_update():
    from skelfix.filling.kalman import _update

    rng = np.random.default_rng(3)
    for k, n_obs in ((1, 3), (4, 12), (12, 96), (6, 3)):
        d2 = 2 * k
        L = rng.normal(size=(d2, d2))
        P = L @ L.T + 0.1 * np.eye(d2)
        m = rng.normal(size=d2)
        Wo = rng.normal(size=(n_obs, k))
        xo = rng.normal(size=n_obs)
        r = 0.05
        H = np.zeros((n_obs, d2))
        H[:, :k] = Wo
        S = H @ P @ H.T + r * np.eye(n_obs)
        K = np.linalg.solve(S, H @ P).T
        m_ref, P_ref = m + K @ (xo - H @ m), P - K @ H @ P
        m_new, P_new = _update(m, P, Wo, xo, r)
        np.testing.assert_allclose(m_new, m_ref, rtol=1e-9, atol=1e-10)
        np.testing.assert_allclose(P_new, P_ref, rtol=1e-9, atol=1e-10)
