"""The compensator's local row of the linear / pchip window fill equals the registered methods'."""

from __future__ import annotations

import numpy as np
import pytest

from skelfix import skeletons
from skelfix.filling import get_method
from skelfix.gap_rule import fillable_mask
from skelfix.stream._local import fill_row

SK = skeletons.get("kinect_v1")


def _window(rng: np.random.Generator, w: int, nj: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    t = np.cumsum(rng.uniform(0.02, 0.05, w))                 # uneven: dropped frames
    pos = np.cumsum(rng.normal(size=(w, nj, 3)), axis=0) * 0.01
    pos[:, :3] = 0.5                                           # flat joints: zero slopes
    pos[:, 3, 0] = np.sin(np.arange(w))                        # an extremum at every knot
    obs = rng.random((w, nj)) > rng.uniform(0.2, 0.7)
    pos[~obs] = np.nan
    return pos, obs, t


@pytest.mark.parametrize("few", [False, True])
@pytest.mark.parametrize("kind", ["linear", "pchip"])
@pytest.mark.parametrize("max_gap_s", [None, 0.1])
def test_fill_row_equals_the_registered_fill_on_the_window(kind, max_gap_s, few):
    """``few``: asked for one to four joints at a time (pchip's Python-float path)."""
    rng = np.random.default_rng(5)
    meth = get_method(kind)
    n_checked = 0
    for _ in range(60):
        w = int(rng.integers(4, 30))
        pos, obs, t = _window(rng, w, SK.n_joints)
        k = int(rng.integers(1, w - 1))
        cand = ~obs[k] & obs[:k].any(axis=0) & obs[k + 1:].any(axis=0)
        js = np.flatnonzero(cand)
        if few:
            got = np.full((SK.n_joints, 3), np.nan)
            c = 0
            while c < js.size:
                part = js[c:c + int(rng.integers(1, 5))]
                c += part.size
                row = fill_row(kind, pos, obs, t, k, part, max_gap_s)
                assert np.isnan(np.delete(row, part, axis=0)).all()
                got[part] = row[part]
        else:
            got = fill_row(kind, pos, obs, t, k, js, max_gap_s)
        fillable = fillable_mask(~obs, t, max_gap_s=max_gap_s)
        want = meth.fill_array(pos.copy(), t, fillable=fillable, skeleton=SK)[k]
        want = np.where(fillable[k][:, None], want, np.nan)
        np.testing.assert_allclose(got, want, atol=1e-9, rtol=0)
        assert np.array_equal(np.isnan(got), np.isnan(want))
        n_checked += int(np.isfinite(got[:, 0]).sum())
    assert n_checked > 100     # the draws hit many gaps (first/last knots, two-knot joints, extrema)
