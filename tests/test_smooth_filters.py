"""The smoothing filters (holt, one_euro, butterworth, savgol) against known analytic signals."""

from __future__ import annotations

import math

import numpy as np
import pytest

from skelfix import Motion, ParameterError, skeletons
from skelfix.smoothing import get_method, methods, smooth
from skelfix.smoothing.holt import PRESETS

FS = 30.0
FILTERS = ["holt", "one_euro", "butterworth", "savgol", "mean"]


def _t(n: int, fs: float = FS) -> np.ndarray:
    return np.arange(n) / fs


def _sig(x: np.ndarray) -> np.ndarray:
    """A 1-D signal as (n, 3) values, same on every axis."""
    return np.repeat(x[:, None], 3, axis=1)


def test_all_filters_registered() -> None:
    assert set(FILTERS) <= set(methods())


@pytest.mark.parametrize("name", FILTERS)
def test_constant_stays_constant(name: str) -> None:
    v = np.tile([0.3, -1.2, 2.5], (120, 1))
    out = get_method(name).smooth_run(v, _t(120))
    np.testing.assert_allclose(out, v, atol=1e-12)


@pytest.mark.parametrize("window, polyorder, degree", [(9, 3, 1), (9, 3, 3), (7, 2, 2), (11, 1, 1)])
def test_savgol_keeps_polynomials_of_its_order(window: int, polyorder: int, degree: int) -> None:
    t = _t(90)
    x = _sig(sum((0.5 + k) * t**k for k in range(degree + 1)))
    out = get_method("savgol", window=window, polyorder=polyorder).smooth_run(x, t)
    np.testing.assert_allclose(out, x, atol=1e-9)


def test_savgol_short_run_uses_smaller_window_or_stays() -> None:
    m = get_method("savgol", window=9, polyorder=3)
    x = _sig(np.array([0.0, 1.0, 0.0, 1.0, 0.0]))
    out = m.smooth_run(x, _t(5))  # window 5 > polyorder 3: filtered
    assert not np.allclose(out, x)
    x3 = _sig(np.array([0.0, 1.0, 0.0]))
    np.testing.assert_array_equal(m.smooth_run(x3, _t(3)), x3)  # window 3 <= polyorder: unchanged


def test_holt_plain_follows_a_line_without_steady_state_error() -> None:
    t = _t(200)
    x = _sig(0.2 + 1.5 * t)
    h = get_method("holt", smoothing=0.5, correction=0.5, prediction=0.0, jitter_radius_m=0.0,
                   max_deviation_radius_m=10.0)
    out = h.smooth_run(x, t)
    assert np.abs(out[150:] - x[150:]).max() < 1e-6
    assert np.abs(out[2:10] - x[2:10]).max() > 1e-3  # it did lag at the start: a real filter


@pytest.mark.parametrize("preset, expected", [
    ("default", (0.5, 0.5, 0.5, 0.05, 0.04)),
    ("smooth", (0.5, 0.1, 0.5, 0.1, 0.1)),
    ("very_smooth", (0.7, 0.3, 1.0, 1.0, 1.0)),
])
def test_holt_presets(preset: str, expected: tuple[float, ...]) -> None:
    assert get_method("holt", preset=preset).resolved() == expected
    assert PRESETS[preset] == expected


def test_holt_output_stays_within_max_deviation() -> None:
    rng = np.random.default_rng(1)
    t = _t(300)
    x = _sig(np.sin(2 * np.pi * 1.0 * t)) + rng.normal(0, 0.01, (300, 3))
    out = get_method("holt", preset="default").smooth_run(x, t)
    assert np.linalg.norm(out - x, axis=1).max() <= 0.04 + 1e-12
    assert np.std(np.diff(out, 2, axis=0)) < np.std(np.diff(x, 2, axis=0))  # less jitter


def _amplitude(out: np.ndarray, f: float, t: np.ndarray) -> float:
    """Amplitude of the f-Hz component (least squares on sin/cos) of axis 0."""
    a = np.column_stack([np.sin(2 * np.pi * f * t), np.cos(2 * np.pi * f * t), np.ones_like(t)])
    coef, *_ = np.linalg.lstsq(a, out[:, 0], rcond=None)
    return float(np.hypot(coef[0], coef[1]))


@pytest.mark.parametrize("order", [2, 4])
@pytest.mark.parametrize("f_ratio, expected_db, tol_db", [(1.0, -3.01, 0.3), (0.25, 0.0, 0.1)])
def test_butterworth_response(order: int, f_ratio: float, expected_db: float, tol_db: float) -> None:
    cutoff = 4.0
    t = _t(900)
    f = cutoff * f_ratio
    x = _sig(np.sin(2 * np.pi * f * t))
    out = get_method("butterworth", cutoff_hz=cutoff, order=order).smooth_run(x, t)
    mid = slice(150, 750)  # away from the edges
    db = 20 * math.log10(_amplitude(out[mid], f, t[mid]))
    assert db == pytest.approx(expected_db, abs=tol_db)


def test_butterworth_stops_high_frequencies_and_has_no_lag() -> None:
    t = _t(900)
    x = _sig(np.sin(2 * np.pi * 1.0 * t) + 0.5 * np.sin(2 * np.pi * 12.0 * t))
    out = get_method("butterworth", cutoff_hz=4.0, order=4).smooth_run(x, t)
    mid = slice(150, 750)
    assert _amplitude(out[mid], 12.0, t[mid]) < 0.005
    # zero phase: the 1 Hz component is not delayed
    np.testing.assert_allclose(out[mid, 0], np.sin(2 * np.pi * t[mid]), atol=0.01)


def test_butterworth_short_run_unfiltered_and_nyquist_error() -> None:
    bw = get_method("butterworth", cutoff_hz=4.0, order=2)
    x = _sig(np.array([0.0, 1.0, 0.0, 1.0, 0.0, 1.0]))
    np.testing.assert_array_equal(bw.smooth_run(x, _t(6)), x)  # 6 < 3*order+1
    with pytest.raises(ParameterError, match="'cutoff_hz' parameter of Butterworth must be below the Nyquist"):
        get_method("butterworth", cutoff_hz=16.0).smooth_run(_sig(np.zeros(50)), _t(50))


def test_one_euro_without_beta_is_first_order_lowpass_at_min_cutoff() -> None:
    fc = 2.0
    t = _t(3000, fs=300.0)  # fine sampling: the discrete filter is close to the analog one
    x = _sig(np.sin(2 * np.pi * fc * t))
    out = get_method("one_euro", min_cutoff=fc, beta=0.0).smooth_run(x, t)
    amp = _amplitude(out[1000:], fc, t[1000:])
    assert amp == pytest.approx(1 / math.sqrt(2), rel=0.02)


def test_one_euro_beta_reduces_lag_on_fast_motion() -> None:
    t = _t(150)
    x = _sig(2.0 * t)  # 2 m/s per axis
    lag = {}
    for beta in (0.0, 0.5, 5.0):
        out = get_method("one_euro", min_cutoff=1.0, beta=beta).smooth_run(x, t)
        lag[beta] = float(np.abs(out[100:] - x[100:]).mean())
    assert lag[0.0] > lag[0.5] > lag[5.0]


def test_one_euro_uses_real_timestamps() -> None:
    m = get_method("one_euro", min_cutoff=1.0, beta=0.0)
    x = _sig(np.array([0.0, 1.0, 1.0]))
    even = m.smooth_run(x, np.array([0.0, 1 / 30, 2 / 30]))
    gap = m.smooth_run(x, np.array([0.0, 1.0, 1 + 1 / 30]))  # a dropped second: the filter catches up
    assert gap[1, 0] > even[1, 0]


@pytest.mark.parametrize("name", FILTERS)
def test_driver_never_hands_nan_to_filters(name: str) -> None:
    sk = skeletons.get("kinect_v1")
    rng = np.random.default_rng(3)
    n = 80
    pos = np.cumsum(rng.normal(0, 0.005, (n, 20, 3)), axis=0)
    pos[20:30, 5] = np.nan
    pos[:3, 7] = np.nan
    pos[50, :] = np.nan
    m = Motion(positions=pos, time=_t(n), skeleton=sk)
    out = smooth(m, method=name)
    assert np.array_equal(np.isnan(out.positions), np.isnan(pos))
    assert not np.allclose(np.nan_to_num(out.positions), np.nan_to_num(pos))
    assert out.history[-1]["params"]["method"] == name


@pytest.mark.parametrize("name, params, match", [
    ("holt", {"preset": "fast"}, "'preset' parameter of Holt"),
    ("holt", {"smoothing": 1.0}, "'smoothing' parameter of Holt must be a float in \\[0, 1\\)"),
    ("holt", {"max_deviation_radius_m": 0}, "'max_deviation_radius_m' parameter of Holt"),
    ("one_euro", {"min_cutoff": 0}, "'min_cutoff' parameter of OneEuro must be a float > 0"),
    ("one_euro", {"beta": -1}, "'beta' parameter of OneEuro"),
    ("butterworth", {"order": 0}, "'order' parameter of Butterworth"),
    ("butterworth", {"cutoff_hz": -2.0}, "'cutoff_hz' parameter of Butterworth"),
    ("savgol", {"window": 8}, "'window' parameter of SavGol must be an odd int"),
    ("savgol", {"window": 5, "polyorder": 5}, "'polyorder' parameter of SavGol"),
])
def test_bad_parameters(name: str, params: dict, match: str) -> None:
    with pytest.raises(ParameterError, match=match):
        get_method(name, **params)
