"""Subject calibration (paper Step 1, formulas 1-3): this person's bone lengths.

:func:`bone_lengths` is the robust estimate every later stage uses. (T-pose detection and the
anthropometric ratio check of formulas (1)/(2) extend this module.)
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from .motion import Motion, observed_mask

__all__ = ["bone_lengths", "bone_length_series"]


def bone_length_series(positions: NDArray[np.float64], parents: tuple[int, ...], /) -> NDArray[np.float64]:
    """``(n_frames, n_joints)`` length of the bone ending at each joint (NaN for roots or missing)."""
    n, j = positions.shape[:2]
    out = np.full((n, j), np.nan)
    child = np.array([c for c, p in enumerate(parents) if p >= 0], dtype=int)
    par = np.array([parents[c] for c in child], dtype=int)
    if child.size:
        out[:, child] = np.linalg.norm(positions[:, child] - positions[:, par], axis=2)
    return out


def bone_lengths(motion: Motion, /, *, observed_only: bool = True) -> NDArray[np.float64]:
    """Median length (m) of the bone ending at each joint over the frames where both ends are observed.

    Returns ``(n_joints,)``; NaN for roots and for bones never observed.
    """
    pos = np.array(motion.positions, copy=True)
    if observed_only:
        pos[~observed_mask(motion)] = np.nan
    series = bone_length_series(pos, motion.skeleton.parents)
    out = np.full(motion.n_joints, np.nan)
    have = np.isfinite(series).any(axis=0)
    if have.any():
        out[have] = np.nanmedian(series[:, have], axis=0)
    return out
