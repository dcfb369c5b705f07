"""Detection: functions that return :class:`~skelfix.Flags`, and :func:`mask` that acts on them.

Each detector is a function ``detector(motion, /, **options) -> Flags`` with one reason. Detection
never changes data; :func:`mask` turns chosen reasons into NaN.
"""

from __future__ import annotations

from collections.abc import Iterable

import numpy as np

from .._errors import check_param
from ..flags import REASONS, Flags
from ..motion import OBSERVED_MIN, Motion

__all__ = ["low_confidence", "missing", "mask"]


def missing(motion: Motion, /) -> Flags:
    """Samples with no position (NaN)."""
    return Flags.single("missing", np.isnan(motion.positions[..., 0]), motion.joints)


def low_confidence(motion: Motion, /, *, min_confidence: float = OBSERVED_MIN) -> Flags:
    """Present samples whose tracker confidence is below ``min_confidence``.

    With the default 0.75 this flags Azure Kinect LOW/NONE and Kinect v2 Inferred/NotTracked joints
    (their positions are the SDK's guesses). A motion without confidence flags nothing.
    """
    check_param("low_confidence", "min_confidence", min_confidence,
                isinstance(min_confidence, (int, float)) and 0 <= min_confidence <= 1,
                "a float in [0, 1]")
    present = ~np.isnan(motion.positions[..., 0])
    if motion.confidence is None:
        m = np.zeros_like(present)
    else:
        m = present & (motion.confidence < min_confidence)
    return Flags.single("low_confidence", m, motion.joints)


def mask(motion: Motion, flags: Flags, /, *, reasons: Iterable[str] | None = None) -> Motion:
    """Set the flagged samples to NaN (all reasons, or only ``reasons``).

    The returned Motion records in ``history`` how many samples each reason removed.
    """
    rs = tuple(reasons) if reasons is not None else None
    if rs is not None:
        for r in rs:
            check_param("mask", "reasons", r, r in REASONS, f"names from {REASONS}")
    m = flags.any(rs)
    if m.shape != (motion.n_frames, motion.n_joints):
        check_param("mask", "flags", flags.shape, False,
                    f"Flags of shape {(motion.n_frames, motion.n_joints)} (same motion)")
    pos = np.array(motion.positions, copy=True)
    pos[m] = np.nan
    return motion.replace(positions=pos, op="mask",
                          params={"reasons": list(rs) if rs else list(flags.masks),
                                  "n_masked": int(m.sum())})
