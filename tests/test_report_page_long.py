"""The HTML report of a long take costs what the page of a short one does (issue 12, memory3).

The repair map is drawn at most ``_MAP_COLS`` columns wide, each column the most serious state of
its frames, and every trajectory curve goes through a min/max envelope of at most
``_CURVE_POINTS`` points; a short take's page is unchanged.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

import skelfix
from skelfix.views import report_page


def _long_take(tmp_path, n_frames: int):
    """The bundled example tiled to ``n_frames``, with a long gap, a one-frame gap and a
    one-frame spike put in."""
    from skelfix.cli import main

    p = tmp_path / "squats.csv.gz"
    assert main(["example", str(p)]) == 0
    m = skelfix.read(p)
    reps = -(-n_frames // m.n_frames)
    idx = np.tile(np.arange(m.n_frames), reps)[:n_frames]
    pos = np.array(m.positions)[idx]
    # one joint lost for 1500 frames, another for one frame far from it
    pos[10000:11500, 7] = np.nan
    pos[23456, 3] = np.nan
    conf = None if m.confidence is None else np.array(m.confidence)[idx]
    if conf is not None:
        conf[np.isnan(pos[..., 0])] = 0.0
    return skelfix.Motion(positions=pos, time=np.arange(n_frames) / 30.0, skeleton=m.skeleton,
                          confidence=conf, meta=dict(m.meta))


def _figures(monkeypatch):
    """Capture every figure the page saves (and still write the PNG)."""
    seen: list = []
    real = report_page._png

    def grab(fig):
        seen.append([(ax, [ln for ln in ax.get_lines()], list(ax.get_images())) for ax in fig.axes])
        return real(fig)

    monkeypatch.setattr(report_page, "_png", grab)
    return seen


def test_long_take_page_holds_bounded_points_per_curve_and_columns(tmp_path, monkeypatch):
    pytest.importorskip("matplotlib")
    n = 30000
    raw = _long_take(tmp_path, n)
    out, rep = skelfix.repair(raw, method="linear", max_gap_s=None, expected_error=False)
    assert max(s["n_frames"] for s in rep.filled) == 1500
    seen = _figures(monkeypatch)
    text = report_page.report_html(raw, out, rep, source="long")
    assert text.count("<img") == 2 and len(seen) == 2
    (map_axes,), traj = seen[0], seen[1]
    _, _, images = map_axes
    (img,) = images
    cols = img.get_array().shape[1]
    assert cols <= report_page._MAP_COLS
    assert cols >= report_page._MAP_COLS // 2  # not drawn coarser than it needs to be
    # the map still spans the whole take: its extent ends at the last frame's time (+ padding)
    left, right = img.get_extent()[:2]
    assert left < 0.0 and right >= raw.time[-1]
    # the 1500-frame gap's window is 7500 frames: every curve through it is thinned
    n_points = [len(ln.get_xdata()) for _, lines, _ in traj for ln in lines]
    assert n_points and max(n_points) <= report_page._CURVE_POINTS
    window = 1500 + 2 * 3000
    assert max(n_points) >= report_page._CURVE_POINTS // 2 and max(n_points) < window


def test_one_frame_states_survive_the_columns(tmp_path):
    raw = _long_take(tmp_path, 30000)
    out, rep = skelfix.repair(raw, method="linear", max_gap_s=None, expected_error=False)
    cat, step = report_page._categories(raw, rep)
    assert step > 1 and cat.shape == (-(-raw.n_frames // step), raw.n_joints)
    # the one filled frame of joint 3 shows in its column; the columns beside it are observed
    assert cat[23456 // step, 3] == 1
    assert cat[23456 // step - 1, 3] == 0 and cat[23456 // step + 1, 3] == 0
    assert (cat[10000 // step:11500 // step, 7] == 1).all()
    # a left-missing frame outranks a filled one in a shared column
    miss = dataclasses.replace(rep, left_missing=(
        {"joint": raw.joints[7], "start": 10001, "stop": 10002, "n_frames": 1, "why": "x"},))
    cat2, _ = report_page._categories(raw, miss)
    assert cat2[10001 // step, 7] == 4 and cat2[10001 // step + 1, 7] == 1


def test_short_take_map_is_frame_by_frame(tmp_path):
    from skelfix.cli import main

    p = tmp_path / "squats.csv.gz"
    assert main(["example", str(p)]) == 0
    raw = skelfix.read(p)
    _, rep = skelfix.repair(raw, expected_error=False)
    cat, step = report_page._categories(raw, rep)
    assert step == 1 and cat.shape == (raw.n_frames, raw.n_joints)
    # the same categories the frame-by-frame map had
    idx = {j: k for k, j in enumerate(raw.joints)}
    ref = np.full((raw.n_frames, raw.n_joints), -1, dtype=np.int8)
    ref[~np.isnan(raw.positions[..., 0])] = 0
    for k, spans in ((1, rep.filled), (3, rep.kept_unrepaired), (4, rep.left_missing)):
        for s in spans:
            ref[s["start"]:s["stop"], idx[s["joint"]]] = k
    np.testing.assert_array_equal(cat, ref)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_envelope_keeps_spikes_and_extremes(seed):
    rng = np.random.default_rng(seed)
    n = 100_000
    y = np.cumsum(rng.normal(size=n))
    y[rng.integers(n // 4, n // 2, size=40)] = np.nan  # short holes
    y[n // 2:n // 2 + 5000] = np.nan  # a long hole: the line must break there
    spike = int(rng.integers(n // 2 + 6000, n))
    y[spike] = np.nanmax(y) + 1000.0
    dip = int(rng.integers(0, n // 4))
    y[dip] = np.nanmin(y) - 1000.0
    k = report_page._envelope(n, y, 4000)
    assert len(k) <= 4000 and len(k) >= 1900
    assert (np.diff(k) > 0).all()
    assert spike in k and dip in k
    assert np.nanmax(y[k]) == np.nanmax(y) and np.nanmin(y[k]) == np.nanmin(y)
    assert np.isnan(y[k][(k >= n // 2 + 100) & (k < n // 2 + 4900)]).all()
    # short series are kept whole
    np.testing.assert_array_equal(report_page._envelope(3000, y[:3000], 4000), np.arange(3000))
