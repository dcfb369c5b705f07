"""Subject calibration (paper Step 1, formulas 1-3): this person's bone lengths.

:func:`bone_lengths` is the robust estimate every later stage uses; :func:`calibrate` adds the
T-pose search (:func:`find_tpose`), a robust spread per bone and the anthropometric ratio check of
the paper's formulas (1)/(2).

Our reading of formulas (1)/(2)
-------------------------------
Formula (1) says ``L_torso = L2 + L3 + L4 ≈ 4·L1``, ``L_upper_arm ≈ 2.2·L1``, ``L_forearm ≈ 1.9·L1``
with ``L1`` the head-to-neck distance. Formula (2) then writes the torso test as
``(L1 + L3) / L1 ∈ (4(1-a), 4(1+a))``; ``(L1 + L3)/L1 = 1 + L3/L1`` cannot be about 4 for a body
whose torso is three bones long, so we read it as a typo for ``(L2 + L3 + L4) / L1``, consistent with
formula (1). Each bound is an open interval ``(E(1-a), E(1+a))`` around the expected ratio ``E``.

The bones of each ratio per tracker are in :data:`RATIO_BONES` (bones named by their child joint):

* ``L1`` (head): Azure ``NECK→HEAD``, Kinect v2 ``Neck→Head``, Kinect v1 ``ShoulderCenter→Head``.
* torso: Azure ``PELVIS→SPINE_NAVEL→SPINE_CHEST→NECK`` (three bones, the paper's L2+L3+L4), Kinect v2
  ``SpineBase→SpineMid→SpineShoulder→Neck`` (three), Kinect v1 ``HipCenter→Spine→ShoulderCenter`` (two).
* upper arm ``SHOULDER→ELBOW`` and forearm ``ELBOW→WRIST``, left and right each checked on its own.

Real Kinect data does not satisfy the paper's ratios at ``a = 0.1``: the trackers place HEAD and NECK
by their own body models, not at anthropometric landmarks (``docs/detection.md`` has the numbers
measured on the shared recordings). :class:`Calibration` therefore reports the check; it never rejects
a subject by itself.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray

from ._errors import check_param
from .flags import runs
from .motion import Motion, observed_mask

__all__ = [
    "bone_lengths",
    "bone_length_series",
    "median_bone_lengths",
    "calibrate",
    "find_tpose",
    "Calibration",
    "RatioCheck",
    "RATIO_BONES",
    "EXPECTED_RATIOS",
    "BODY_ROLES",
]

#: expected ratio to L1 of formula (1)
EXPECTED_RATIOS: Mapping[str, float] = {"torso": 4.0, "upper_arm": 2.2, "forearm": 1.9}

#: per skeleton: ``head`` = the bone L1 (child joint), ``torso`` = the torso bones, and the arm bones
RATIO_BONES: Mapping[str, Mapping[str, tuple[str, ...]]] = {
    "azure_kinect": {
        "head": ("HEAD",),
        "torso": ("SPINE_NAVEL", "SPINE_CHEST", "NECK"),
        "upper_arm_left": ("ELBOW_LEFT",),
        "upper_arm_right": ("ELBOW_RIGHT",),
        "forearm_left": ("WRIST_LEFT",),
        "forearm_right": ("WRIST_RIGHT",),
    },
    "kinect_v2": {
        "head": ("Head",),
        "torso": ("SpineMid", "SpineShoulder", "Neck"),
        "upper_arm_left": ("ElbowLeft",),
        "upper_arm_right": ("ElbowRight",),
        "forearm_left": ("WristLeft",),
        "forearm_right": ("WristRight",),
    },
    "kinect_v1": {
        "head": ("Head",),
        "torso": ("Spine", "ShoulderCenter"),
        "upper_arm_left": ("ElbowLeft",),
        "upper_arm_right": ("ElbowRight",),
        "forearm_left": ("WristLeft",),
        "forearm_right": ("WristRight",),
    },
}

#: per skeleton, the joints that play each role in the T-pose test and the body frame
BODY_ROLES: Mapping[str, Mapping[str, str]] = {
    "azure_kinect": {
        "pelvis": "PELVIS", "neck": "NECK",
        "shoulder_left": "SHOULDER_LEFT", "elbow_left": "ELBOW_LEFT", "wrist_left": "WRIST_LEFT",
        "shoulder_right": "SHOULDER_RIGHT", "elbow_right": "ELBOW_RIGHT", "wrist_right": "WRIST_RIGHT",
    },
    "kinect_v2": {
        "pelvis": "SpineBase", "neck": "SpineShoulder",
        "shoulder_left": "ShoulderLeft", "elbow_left": "ElbowLeft", "wrist_left": "WristLeft",
        "shoulder_right": "ShoulderRight", "elbow_right": "ElbowRight", "wrist_right": "WristRight",
    },
    "kinect_v1": {
        "pelvis": "HipCenter", "neck": "ShoulderCenter",
        "shoulder_left": "ShoulderLeft", "elbow_left": "ElbowLeft", "wrist_left": "WristLeft",
        "shoulder_right": "ShoulderRight", "elbow_right": "ElbowRight", "wrist_right": "WristRight",
    },
}  # fmt: skip

_MAD_TO_SIGMA = 1.4826


def bone_length_series(positions: NDArray[np.float64], parents: tuple[int, ...], /) -> NDArray[np.float64]:
    """``(n_frames, n_joints)`` length of the bone ending at each joint (NaN for roots or missing)."""
    n, j = positions.shape[:2]
    out = np.full((n, j), np.nan)
    for c, p in enumerate(parents):  # one bone at a time: no take-sized temporaries (long takes)
        if p >= 0:
            out[:, c] = np.linalg.norm(positions[:, c] - positions[:, p], axis=1)
    return out


def median_bone_lengths(positions: NDArray[np.float64], parents: tuple[int, ...], /) -> NDArray[np.float64]:
    """``(n_joints,)`` median length of the bone ending at each joint over the frames where both of its
    ends are present (not NaN); NaN for roots and for bones never seen whole."""
    series = bone_length_series(positions, parents)
    out = np.full(positions.shape[1], np.nan)
    have = np.isfinite(series).any(axis=0)
    if have.any():
        out[have] = np.nanmedian(series[:, have], axis=0)
    return out


def bone_lengths(motion: Motion, /, *, observed_only: bool = True) -> NDArray[np.float64]:
    """Median length (m) of the bone ending at each joint over the frames where both ends are observed.

    Returns ``(n_joints,)``; NaN for roots and for bones never observed.
    """
    pos = motion.positions
    use = observed_mask(motion) if observed_only else None
    out = np.full(motion.n_joints, np.nan)
    # one bone at a time, no copy of the positions (the BVH writer calls this on hour-long takes):
    # the values of median_bone_lengths on a copy with the unobserved samples set to NaN
    for c, p in enumerate(motion.skeleton.parents):
        if p < 0:
            continue
        col = np.linalg.norm(pos[:, c] - pos[:, p], axis=1)
        if use is not None:
            col[~(use[:, c] & use[:, p])] = np.nan
        if np.isfinite(col).any():
            out[c] = np.nanmedian(col[:, None], axis=0)[0]
    return out


@dataclass(frozen=True)
class RatioCheck:
    """One line of formula (2): ``value = sum(bones) / L1`` against ``expected`` ± ``tolerance``."""

    name: str
    bones: tuple[str, ...]
    value: float
    expected: float
    tolerance: float

    @property
    def within(self) -> bool:
        """True when ``value`` lies in the open interval ``(expected(1-a), expected(1+a))``."""
        lo, hi = self.expected * (1 - self.tolerance), self.expected * (1 + self.tolerance)
        return bool(np.isfinite(self.value) and lo < self.value < hi)

    @property
    def needed_tolerance(self) -> float:
        """The smallest ``a`` this ratio would pass with (``|value/expected - 1|``)."""
        return float(abs(self.value / self.expected - 1.0))

    def to_dict(self) -> dict[str, Any]:
        return {"name": self.name, "bones": list(self.bones), "value": _num(self.value),
                "expected": self.expected, "tolerance": self.tolerance, "within": self.within,
                "needed_tolerance": _num(self.needed_tolerance)}


def _num(x: float) -> float | None:
    return None if not np.isfinite(x) else float(x)


@dataclass(frozen=True, eq=False)
class Calibration:
    """A subject model: bone lengths and how they were obtained.

    Attributes
    ----------
    bone_lengths
        ``(n_joints,)`` metres, the bone ending at each joint (indexed by child joint); NaN for roots
        and for bones never observed.
    bone_spread
        ``(n_joints,)`` metres, robust spread of each bone's length: 1.4826 × the median absolute
        deviation over the frames used (≈ one standard deviation for Gaussian noise).
    n_frames_used
        ``(n_joints,)`` how many frames contributed to each bone.
    tpose
        ``(start, stop)`` frame span of the T-pose used, stop exclusive, or None.
    ratios
        The formula (1)/(2) checks, empty for skeletons without a ratio table.
    source
        ``"tpose"`` when the lengths come from a T-pose segment, else ``"observed"``.
    tolerance
        The ``a`` of formula (2).
    skeleton
        Name of the skeleton.
    joints
        Joint names (for reports).
    """

    bone_lengths: NDArray[np.float64]
    bone_spread: NDArray[np.float64]
    n_frames_used: NDArray[np.int64]
    tpose: tuple[int, int] | None
    ratios: tuple[RatioCheck, ...]
    source: Literal["tpose", "observed"]
    tolerance: float
    skeleton: str
    joints: tuple[str, ...]

    @property
    def ratios_ok(self) -> bool:
        """True when every ratio check passes (vacuously True without a ratio table)."""
        return all(r.within for r in self.ratios)

    @property
    def size(self) -> float:
        """Sum of the calibrated torso bones (m), a size measure used to scale capsule radii; NaN if unknown."""
        table = RATIO_BONES.get(self.skeleton)
        if table is None:
            return float("nan")
        idx = {j: i for i, j in enumerate(self.joints)}
        return float(sum(self.bone_lengths[idx[b]] for b in table["torso"]))

    def to_dict(self) -> dict[str, Any]:
        return {
            "skeleton": self.skeleton,
            "source": self.source,
            "tpose": list(self.tpose) if self.tpose else None,
            "tolerance": self.tolerance,
            "ratios_ok": self.ratios_ok,
            "ratios": [r.to_dict() for r in self.ratios],
            "bones": {
                j: {"length_m": _num(self.bone_lengths[i]), "spread_m": _num(self.bone_spread[i]),
                    "n_frames": int(self.n_frames_used[i])}
                for i, j in enumerate(self.joints) if np.isfinite(self.bone_lengths[i])
            },
        }


def _unit(v: NDArray[np.float64]) -> NDArray[np.float64]:
    with np.errstate(invalid="ignore", divide="ignore"):
        return v / np.linalg.norm(v, axis=-1, keepdims=True)


def _angle_deg(a: NDArray[np.float64], b: NDArray[np.float64]) -> NDArray[np.float64]:
    with np.errstate(invalid="ignore"):
        return np.degrees(np.arccos(np.clip((_unit(a) * _unit(b)).sum(-1), -1.0, 1.0)))


def tpose_frames(motion: Motion, /, *, arm_tolerance_deg: float = 25.0, min_elbow_deg: float = 150.0,
                 max_wrist_speed_mps: float = 0.5) -> NDArray[np.bool_]:
    """``(n_frames,)`` True where the body holds a T-pose (both arms out sideways, straight, still).

    A frame qualifies when, for both arms, the shoulder-to-wrist direction is within
    ``arm_tolerance_deg`` of perpendicular to the torso axis (pelvis to neck), points outward along the
    shoulder line (cosine > 0.8), the elbow angle is at least ``min_elbow_deg``, both wrists move slower
    than ``max_wrist_speed_mps``, and all these joints are observed. The test uses only the body's own
    axes, so it works in any camera frame. All False for skeletons without :data:`BODY_ROLES`.
    """
    roles = BODY_ROLES.get(motion.skeleton.name)
    n = motion.n_frames
    if roles is None or n == 0:
        return np.zeros(n, dtype=bool)
    sk = motion.skeleton
    pos = np.array(motion.positions, copy=True)
    pos[~observed_mask(motion)] = np.nan
    p = {r: pos[:, sk.index(j)] for r, j in roles.items()}
    up = _unit(p["neck"] - p["pelvis"])
    lateral = _unit(p["shoulder_left"] - p["shoulder_right"])
    ok = np.ones(n, dtype=bool)
    for side, sign in (("left", 1.0), ("right", -1.0)):
        s, e, w = p[f"shoulder_{side}"], p[f"elbow_{side}"], p[f"wrist_{side}"]
        d = _unit(w - s)
        with np.errstate(invalid="ignore"):
            elevation = np.degrees(np.arccos(np.clip((d * up).sum(-1), -1, 1)))
            outward = (d * lateral).sum(-1) * sign
        elbow = _angle_deg(s - e, w - e)
        with np.errstate(invalid="ignore"):
            ok &= (np.abs(elevation - 90.0) <= arm_tolerance_deg) & (outward > 0.8) & (elbow >= min_elbow_deg)
        if n > 1:
            dt = np.diff(motion.time)
            v = np.linalg.norm(np.diff(w, axis=0), axis=-1) / dt
            speed = np.concatenate(([v[0]], v))
            speed = np.fmax(speed, np.concatenate((v, [v[-1]])))
            with np.errstate(invalid="ignore"):
                ok &= speed <= max_wrist_speed_mps
    return ok


def find_tpose(motion: Motion, /, *, min_duration_s: float = 0.5, **criteria: float) -> tuple[int, int] | None:
    """The longest run of T-pose frames (see :func:`tpose_frames`) lasting ``min_duration_s``, or None.

    Returns ``(start, stop)`` frame indices, stop exclusive.
    """
    check_param("find_tpose", "min_duration_s", min_duration_s,
                isinstance(min_duration_s, (int, float)) and min_duration_s >= 0, "a float >= 0")
    ok = tpose_frames(motion, **criteria)
    best: tuple[int, int] | None = None
    for a, b in runs(ok):
        dur = motion.time[b - 1] - motion.time[a]
        if b - a >= 2 and dur >= min_duration_s and (best is None or b - a > best[1] - best[0]):
            best = (a, b)
    return best


def _robust(series: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.int64]]:
    j = series.shape[1]
    med = np.full(j, np.nan)
    spread = np.full(j, np.nan)
    count = np.isfinite(series).sum(axis=0)
    have = count > 0
    if have.any():
        med[have] = np.nanmedian(series[:, have], axis=0)
        spread[have] = _MAD_TO_SIGMA * np.nanmedian(np.abs(series[:, have] - med[have]), axis=0)
    return med, spread, count.astype(np.int64)


def calibrate(motion: Motion, /, *, tolerance: float = 0.1,
              tpose: Literal["auto", "off"] | tuple[int, int] = "auto",
              min_tpose_s: float = 0.5) -> Calibration:
    """Calibrate a subject: bone lengths from a T-pose when there is one, else from observed frames.

    Parameters
    ----------
    motion
        The recording (not modified).
    tolerance
        ``a`` of formula (2), the allowed relative error of each anthropometric ratio.
    tpose
        ``"auto"``: look for a T-pose segment (:func:`find_tpose`) and take the lengths from it;
        ``"off"``: use all observed frames; ``(start, stop)``: the frame span of a T-pose (or any
        calibration segment) the caller knows.
    min_tpose_s
        Shortest T-pose accepted by the ``"auto"`` search, seconds.

    Returns
    -------
    Calibration

    Notes
    -----
    Only observed samples count (present and confidence ≥ 0.75). Each bone's length is the median over
    the frames where both its ends are observed, its spread 1.4826 × MAD. With a T-pose, the bones seen
    in it use the T-pose frames; bones never observed there fall back to all observed frames, and
    ``source`` stays ``"tpose"``.

    Examples
    --------
    >>> import numpy as np
    >>> from skelfix import Motion, skeletons
    >>> sk = skeletons.get("kinect_v1")
    >>> pos = np.zeros((2, 20, 3)); pos[:, 1:, 1] = np.arange(1, 20) * 0.1
    >>> cal = calibrate(Motion(positions=pos, time=[0.0, 0.1], skeleton=sk))
    >>> cal.source, round(float(cal.bone_lengths[1]), 3)
    ('observed', 0.1)
    """
    check_param("calibrate", "tolerance", tolerance,
                isinstance(tolerance, (int, float)) and not isinstance(tolerance, bool)
                and 0 < tolerance < 1, "a float in (0, 1)")
    pos = np.array(motion.positions, copy=True)
    pos[~observed_mask(motion)] = np.nan
    series = bone_length_series(pos, motion.skeleton.parents)
    lengths, spread, count = _robust(series)
    span: tuple[int, int] | None
    if isinstance(tpose, tuple):
        ok = (len(tpose) == 2 and all(isinstance(v, (int, np.integer)) for v in tpose)
              and 0 <= tpose[0] < tpose[1] <= motion.n_frames)
        check_param("calibrate", "tpose", tpose, ok,
                    f"'auto', 'off' or a (start, stop) frame span within 0..{motion.n_frames}")
        span = (int(tpose[0]), int(tpose[1]))
    else:
        check_param("calibrate", "tpose", tpose, tpose in ("auto", "off"),
                    "'auto', 'off' or a (start, stop) frame span")
        span = find_tpose(motion, min_duration_s=min_tpose_s) if tpose == "auto" else None
    source: Literal["tpose", "observed"] = "observed"
    if span is not None:
        t_len, t_spread, t_count = _robust(series[span[0]:span[1]])
        seen = t_count > 0
        lengths = np.where(seen, t_len, lengths)
        spread = np.where(seen, t_spread, spread)
        count = np.where(seen, t_count, count)
        source = "tpose"
    ratios = _ratio_checks(motion.skeleton.name, motion.joints, lengths, float(tolerance))
    for a in (lengths, spread, count):
        a.setflags(write=False)
    return Calibration(bone_lengths=lengths, bone_spread=spread, n_frames_used=count, tpose=span,
                       ratios=ratios, source=source, tolerance=float(tolerance),
                       skeleton=motion.skeleton.name, joints=motion.joints)


def _ratio_checks(name: str, joints: tuple[str, ...], lengths: NDArray[np.float64],
                  tolerance: float) -> tuple[RatioCheck, ...]:
    table = RATIO_BONES.get(name)
    if table is None:
        return ()
    idx = {j: i for i, j in enumerate(joints)}
    l1 = float(lengths[idx[table["head"][0]]])
    out = []
    for key, bones in table.items():
        if key == "head":
            continue
        kind = "torso" if key == "torso" else key.rsplit("_", 1)[0]
        total = float(sum(lengths[idx[b]] for b in bones))
        with np.errstate(invalid="ignore", divide="ignore"):
            value = total / l1 if l1 > 0 else float("nan")
        out.append(RatioCheck(name=key, bones=(table["head"][0], *bones), value=value,
                              expected=EXPECTED_RATIOS[kind], tolerance=tolerance))
    return tuple(out)
