"""Anatomical detectors: bone lengths that leave the subject's calibration, joint angles out of range."""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from .._errors import check_param
from ..calibrate import Calibration, bone_length_series, calibrate
from ..flags import Flags
from ..motion import Motion
from ._geometry import joint_angles, primary_child

__all__ = ["bone_length", "joint_limit"]


def _is_num(x: Any) -> bool:
    return isinstance(x, (int, float)) and not isinstance(x, bool) and np.isfinite(x)


def bone_length(motion: Motion, /, *, calibration: Calibration | None = None,
                tolerance: float = 0.1, spread_k: float | None = 3.0) -> Flags:
    """Flag joints at the wrong end of a bone whose length leaves its calibrated value.

    A bone is bad at a frame when ``|L - L_cal| > max(tolerance * L_cal, spread_k * spread)``:
    formula (2)'s validity rule applied to every bone, widened for bones the tracker itself cannot
    hold steady (``spread`` is the calibration's robust spread, 1.4826 × MAD; Kinect v2 hand and thumb
    bones vary by 25-35 % frame to frame, so judging them at 10 % would flag most frames).

    Which end is wrong? A joint whose present bones are *all* bad is the
    culprit (an elbow pulled away stretches both the upper arm and the forearm, while the wrist's hand
    bones stay fine, so only the elbow is flagged); when neither end of a bad bone is such a joint,
    the bone's child is flagged.

    Parameters
    ----------
    motion
        The recording.
    calibration
        The subject model; :func:`skelfix.calibrate.calibrate` of ``motion`` when None.
    tolerance
        Allowed relative deviation, the paper's ``a`` (0.1).
    spread_k
        How many robust spreads a bone may deviate before it counts as bad; None to use the
        tolerance alone (the paper's rule). Measured false-positive rates in ``docs/detection.md``.

    Notes
    -----
    Only present (non-NaN) samples are judged; NaN samples are never flagged. Details hold the
    calibrated lengths used.
    """
    check_param("bone_length", "tolerance", tolerance, _is_num(tolerance) and tolerance > 0,
                "a float > 0")
    check_param("bone_length", "spread_k", spread_k,
                spread_k is None or (_is_num(spread_k) and spread_k > 0), "a float > 0 or None")
    cal = calibration if calibration is not None else calibrate(motion)
    sk = motion.skeleton
    if cal.bone_lengths.shape != (motion.n_joints,):
        check_param("bone_length", "calibration", cal.skeleton, False,
                    f"a Calibration of skeleton {sk.name!r}")
    series = bone_length_series(np.asarray(motion.positions), sk.parents)
    ref = cal.bone_lengths
    allowed = tolerance * ref
    if spread_k is not None:
        allowed = np.fmax(allowed, spread_k * cal.bone_spread)
    with np.errstate(invalid="ignore"):
        bad = np.abs(series - ref) > allowed  # (n, j) by child joint; NaN compares False
    present = np.isfinite(series)
    n, nj = series.shape
    n_bad = np.zeros((n, nj), dtype=np.int64)
    n_have = np.zeros((n, nj), dtype=np.int64)
    for p, c in sk.bones:
        for end in (p, c):
            n_bad[:, end] += bad[:, c]
            n_have[:, end] += present[:, c]
    culprit = (n_have > 0) & (n_bad == n_have)
    flag = culprit.copy()
    for p, c in sk.bones:
        orphan = bad[:, c] & ~culprit[:, p] & ~culprit[:, c]
        flag[:, c] |= orphan
    return Flags.single("bone_length", flag, motion.joints,
                        details={"tolerance": tolerance, "spread_k": spread_k,
                                 "calibrated_m": {sk.joints[c]: float(ref[c]) for _, c in sk.bones
                                                  if np.isfinite(ref[c])}})


def joint_limit(motion: Motion, /, *, limits: dict[str, tuple[float, float]] | None = None,
                margin_deg: float = 0.0) -> Flags:
    """Flag joints whose angle leaves the range of motion of the skeleton's ``angle_limits`` table.

    The angle at a joint is the one between its incoming bone (from the parent) and its outgoing bone
    (to its first child); 180° is straight. Elbows and knees are signed, so hyperextension reads above
    180° (see :func:`skelfix.detect._geometry.joint_angles`). The table and its sources are in
    ``docs/joint_limits.md``.

    Parameters
    ----------
    motion
        The recording.
    limits
        Overrides per joint name ``(min_deg, max_deg)``; the skeleton's table otherwise.
    margin_deg
        Extra slack on both ends of every range.

    Notes
    -----
    A violation flags the joint and the child its outgoing bone ends at (the proximal bone, nearer the
    torso, is tracked more reliably than the distal one). NaN samples are never flagged. Details hold
    the angles that broke each limit.
    """
    check_param("joint_limit", "margin_deg", margin_deg, _is_num(margin_deg) and margin_deg >= 0,
                "a float >= 0")
    sk = motion.skeleton
    table = dict(sk.angle_limits)
    if limits is not None:
        for name, rng in limits.items():
            sk.index(name)
            ok = (isinstance(rng, (tuple, list)) and len(rng) == 2 and all(_is_num(v) for v in rng)
                  and rng[0] < rng[1])
            check_param("joint_limit", "limits", {name: rng}, ok, "a mapping joint -> (min_deg, max_deg)")
            table[sk.joints[sk.index(name)]] = (float(rng[0]), float(rng[1]))
    n, nj = motion.n_frames, motion.n_joints
    flag = np.zeros((n, nj), dtype=bool)
    worst: dict[str, list[float]] = {}
    if table and n:
        ang = joint_angles(sk, np.asarray(motion.positions), np.asarray(motion.time))
        for name, (lo, hi) in table.items():
            j = sk.index(name)
            a = ang[:, j]
            with np.errstate(invalid="ignore"):
                out: NDArray[np.bool_] = (a < lo - margin_deg) | (a > hi + margin_deg)
            if out.any():
                flag[:, j] |= out
                c = primary_child(sk, j)
                if c >= 0:
                    flag[:, c] |= out & ~np.isnan(motion.positions[:, c, 0])
                worst[name] = [float(np.nanmin(a[out])), float(np.nanmax(a[out]))]
    return Flags.single("joint_limit", flag, motion.joints,
                        details={"limits": {k: list(v) for k, v in table.items()},
                                 "violations_deg": worst})
