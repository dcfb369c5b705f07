"""``auto``: per gap, registered methods blended or picked by pseudo-gap error beside the gap."""

from __future__ import annotations

import numpy as np
import pytest

from skelfix import ParameterError, skeletons
from skelfix.filling import get_method
from skelfix.filling.auto import MARGIN, pseudo_spans


@pytest.mark.parametrize(("n", "gap", "blocked", "expected"), [
    (60, (20, 26), None, [(10, 16), (30, 36)]),           # shift = 6 + MARGIN both ways
    (60, (5, 10), None, [(14, 19)]),                      # no room before
    (60, (20, 26), (31, 32), [(10, 16)]),                 # a missing frame after: only before
    (60, (20, 26), (36, 37), [(10, 16)]),                 # the edge frame after must be observed too
    (30, (10, 20), None, []),                             # no room either side
])
def test_pseudo_spans(n, gap, blocked, expected):
    obs = np.ones((n, 2), dtype=bool)
    fill = np.zeros((n, 2), dtype=bool)
    fill[gap[0]:gap[1], 1] = True
    obs[fill] = False
    if blocked:
        obs[blocked[0]:blocked[1], 1] = False
    gaps, spans, mask = pseudo_spans(obs, fill)
    assert gaps == [(1, *gap)]
    assert spans == [expected]
    assert mask[:, 1].sum() == sum(b - a for a, b in expected) and not mask[:, 0].any()
    assert MARGIN == 4


def _sine():
    sk = skeletons.get("kinect_v1")
    t = np.arange(90) / 30
    base = np.random.default_rng(0).normal(size=(1, sk.n_joints, 3)) * 0.3
    pos = base + (np.sin(2 * np.pi * 0.8 * t)[:, None, None] * np.array([0.2, 0.1, 0.05]))
    return sk, t, pos


@pytest.mark.parametrize(("candidates", "winner"), [
    (("linear", "spline"), "spline"),
    (("spline", "linear"), "spline"),
])
def test_best_takes_the_method_that_won_beside_the_gap(candidates, winner):
    sk, t, truth = _sine()
    pos = truth.copy()
    fill = np.zeros(pos.shape[:2], dtype=bool)
    fill[40:48, 7] = True
    pos[fill] = np.nan
    got = get_method("auto", candidates=candidates, choose="best").fill_array(
        pos.copy(), t, fillable=fill, skeleton=sk)
    ref = get_method(winner).fill_array(pos.copy(), t, fillable=fill, skeleton=sk)
    np.testing.assert_allclose(got[fill], ref[fill])
    blend = get_method("auto", candidates=candidates).fill_array(pos.copy(), t, fillable=fill,
                                                                 skeleton=sk)
    err = {m: np.abs(r[fill] - truth[fill]).mean() for m, r in (("best", got), ("blend", blend))}
    lin = get_method("linear").fill_array(pos.copy(), t, fillable=fill, skeleton=sk)
    assert err["blend"] < np.abs(lin[fill] - truth[fill]).mean()


@pytest.mark.parametrize(("params", "match"), [
    ({"candidates": ("auto",)}, "'candidates' parameter of auto"),
    ({"candidates": ()}, "'candidates' parameter of auto"),
    ({"choose": "mean"}, "'choose' parameter of auto"),
    ({"per": "body"}, "'per' parameter of auto"),
    ({"power": 0.0}, "'power' parameter of auto"),
])
def test_bad_parameters(params, match):
    with pytest.raises(ParameterError, match=match):
        get_method("auto", **params)


@pytest.mark.parametrize(("per_side", "expected"), [
    (1, [(10, 16), (30, 36)]),
    (2, [(10, 16), (30, 36), (40, 46)]),            # k * (6 + MARGIN); (0, 6) has no edge frame
    (3, [(10, 16), (30, 36), (40, 46), (50, 56)]),
])
def test_pseudo_spans_per_side(per_side, expected):
    obs = np.ones((60, 1), dtype=bool)
    fill = np.zeros((60, 1), dtype=bool)
    fill[20:26, 0] = True
    obs[fill] = False
    _, spans, _ = pseudo_spans(obs, fill, per_side)
    assert sorted(spans[0]) == sorted(expected)
