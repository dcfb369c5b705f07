"""``pca``: gap filling from the intercorrelation of all joints (Gløersen & Federolf 2016).

Implemented from the description in: Gløersen Ø., Federolf P. (2016) "Predicting Missing Marker
Trajectories in Human Motion Data Using Marker Intercorrelations", PLoS ONE 11(3): e0152616,
doi:10.1371/journal.pone.0152616 (their MATLAB function ``PredictMissingMarkers``, strategy R2),
which extends Federolf (2013) "A novel approach to solve the 'missing marker problem' in marker-based
motion analysis that exploits the segment coordination patterns in multi-limb motion data",
PLoS ONE 8(10): e78689.

For each joint with a gap:

1. subtract the mean trajectory of the joints that are complete in the data (a coordinate system
   moving with the subject);
2. drop (zero) the other gapped joints that are far from it (mean distance above
   ``distal_threshold`` times its mean distance to all joints) or whose gaps overlap its gap;
3. take the frames where every remaining joint is known, normalise each coordinate to unit
   variance and weight each joint by ``exp(-d**2 / (2 * weight_scale_m**2))`` of its mean
   distance ``d`` to the gapped joint (the gapped joint itself by ``mm_weight``);
4. compute principal components of these complete frames, with and without (zeroed) the gapped
   joint, keep as many as reach ``min_cum_sv`` of the cumulative singular values, and map the
   gap frames from the incomplete basis into the complete one (Federolf 2013, eq. 1);
5. undo the normalisation and add the mean trajectory back.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from .._errors import check_param
from ..skeleton import Skeleton
from . import register
from ._base import FillMethod

__all__ = ["PCA"]


def _n_components(sv: NDArray[np.float64], share: float) -> int:
    c = np.cumsum(sv)
    if c[-1] <= 0:
        return 1
    return int(np.searchsorted(c, share * c[-1]) + 1)


def _mean_distances(x: NDArray[np.float64], rows: NDArray[np.intp]) -> NDArray[np.float64]:
    """``(nj, nj)``: the mean distance from each joint of ``rows`` to every joint over the frames
    where both are known (NaN without any; the other rows NaN); ``x`` ``(n, nj, 3)``.

    One row at a time and one coordinate at a time: the same operations, in the same order, as
    ``np.linalg.norm(x[:, :, None] - x[:, None, :], axis=3)`` averaged over the frames (the same
    values), without its ``(n, nj, nj, 3)`` temporaries (1.3 GB for 10 minutes of 32 joints) and its
    reduction over an axis of 3, which made it most of the cost of ``pca`` on a long take.
    """
    nj = x.shape[1]
    dist = np.full((nj, nj), np.nan)
    xc = [np.ascontiguousarray(x[..., c]) for c in range(3)]
    for i in rows.tolist():
        d0, d1, d2 = (xc[c][:, i:i + 1] - xc[c] for c in range(3))
        diff = np.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
        ok = np.isfinite(diff)
        cnt = ok.sum(axis=0)
        dist[i] = np.where(cnt > 0, np.where(ok, diff, 0.0).sum(axis=0) / np.maximum(cnt, 1), np.nan)
    return dist


@register
@dataclass(frozen=True, kw_only=True)
class PCA(FillMethod):
    """Distance-weighted PCA over all joints (``PredictMissingMarkers``, strategy R2).

    Parameters
    ----------
    weight_scale_m
        ``sigma`` of the distance weights, metres (the paper's 200 mm).
    mm_weight
        Weight of the gapped joint itself (0.02).
    distal_threshold
        Other gapped joints farther than this share of the mean distance are left out (0.5).
    min_cum_sv
        Share of the cumulative singular values the kept components must reach (0.99).
    min_complete_frames
        Fewest frames with every used joint known needed to fill (else the gap stays NaN).

    Notes
    -----
    The method works on the frames it is given: when the data has few complete frames (a Kinect
    recording with many low-confidence joints), the other gapped joints are dropped as in the
    paper, and gaps without enough complete frames stay NaN.
    """

    name = "pca"
    summary = "distance-weighted PCA over all joints (Gløersen & Federolf 2016)"
    weight_scale_m: float = 0.2
    mm_weight: float = 0.02
    distal_threshold: float = 0.5
    min_cum_sv: float = 0.99
    min_complete_frames: int = 10

    def validate(self) -> None:
        for k in ("weight_scale_m", "mm_weight", "distal_threshold"):
            v = getattr(self, k)
            check_param("pca", k, v, isinstance(v, (int, float)) and not isinstance(v, bool)
                        and np.isfinite(v) and v > 0, "a float > 0")
        check_param("pca", "min_cum_sv", self.min_cum_sv, isinstance(self.min_cum_sv, (int, float))
                    and 0 < self.min_cum_sv <= 1, "a float in (0, 1]")
        check_param("pca", "min_complete_frames", self.min_complete_frames,
                    isinstance(self.min_complete_frames, int) and self.min_complete_frames >= 2,
                    "an int >= 2")

    def fill_array(self, positions: NDArray[np.float64], time: NDArray[np.float64], /, *,
                   fillable: NDArray[np.bool_], skeleton: Skeleton) -> NDArray[np.float64]:
        n, nj = positions.shape[:2]
        out = positions
        known = ~np.isnan(positions[..., 0])
        gapped = ~known.all(axis=0)
        complete = ~gapped
        if complete.sum() == 0:
            return out
        mean_traj = positions[:, complete].mean(axis=1)  # (n, 3)
        x = positions - mean_traj[:, None]
        todo = np.flatnonzero(fillable.any(axis=0))
        dist = _mean_distances(x, todo)
        for i in todo:
            di = np.nan_to_num(dist[i], nan=np.inf)
            finite = np.isfinite(di)
            thresh = self.distal_threshold * (di[finite & (np.arange(nj) != i)].mean()
                                              if (finite & (np.arange(nj) != i)).any() else np.inf)
            gap_i = ~known[:, i]
            use = np.ones(nj, dtype=bool)
            for k in np.flatnonzero(gapped):
                if k == i:
                    continue
                if di[k] > thresh or (~known[gap_i, k]).any():
                    use[k] = False
            cols = np.flatnonzero(use)
            xi = x[:, cols].reshape(n, -1)
            ii = int(np.flatnonzero(cols == i)[0])
            icols = slice(3 * ii, 3 * ii + 3)
            rows_complete = np.isfinite(xi).all(axis=1)
            want = fillable[:, i]
            if rows_complete.sum() < self.min_complete_frames or not want.any():
                continue
            w = np.exp(-np.where(np.isfinite(di[cols]), di[cols], 1e9) ** 2
                       / (2 * self.weight_scale_m**2))
            w[ii] = self.mm_weight
            w3 = np.repeat(w, 3)
            N = xi[rows_complete]
            Nz = N.copy()
            Nz[:, icols] = 0.0
            mu, mu_z = N.mean(axis=0), Nz.mean(axis=0)
            sd = N.std(axis=0)
            sd[sd == 0] = 1.0
            Nn = (N - mu) / sd * w3
            Nzn = (Nz - mu_z) / sd * w3
            M = xi[want].copy()
            M[:, icols] = 0.0
            Mn = (M - mu_z) / sd * w3
            scale = np.sqrt(max(N.shape[0] - 1, 1))
            _, s1, v1 = np.linalg.svd(Nn / scale, full_matrices=False)
            _, s2, v2 = np.linalg.svd(Nzn / scale, full_matrices=False)
            n_pc = max(_n_components(s1, self.min_cum_sv), _n_components(s2, self.min_cum_sv))
            n_pc = min(n_pc, v1.shape[0], v2.shape[0])
            P, Pz = v1[:n_pc].T, v2[:n_pc].T
            rec = Mn @ Pz @ (P.T @ Pz) @ P.T
            rec = mu + rec * sd / w3
            est = rec[:, icols] + mean_traj[want]
            out[want, i] = est
        return out
