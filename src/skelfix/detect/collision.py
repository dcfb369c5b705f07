"""Self-collision: body segments as capsules, the paper's Mesh Collider without a game engine."""

from __future__ import annotations

from collections.abc import Mapping
from functools import lru_cache

import numpy as np

from .._errors import check_param
from ..calibrate import Calibration, calibrate
from ..flags import Flags
from ..motion import Motion
from ..skeleton import Skeleton
from ._geometry import segment_closest

__all__ = ["collision", "capsule_pairs", "REFERENCE_TORSO_M"]

#: torso length (sum of the formula-(1) torso bones, m) of the subject the radii tables describe:
#: the median over the shared real recordings of each tracker (docs/detection.md)
REFERENCE_TORSO_M: Mapping[str, float] = {"azure_kinect": 0.58, "kinect_v2": 0.60, "kinect_v1": 0.43}


@lru_cache(maxsize=16)
def capsule_pairs(skeleton: Skeleton, min_separation: int = 3) -> tuple[tuple[int, int], ...]:
    """Pairs of capsule bones (by child joint) to test: both have a radius and lie at least
    ``min_separation`` bones apart in the skeleton (bones sharing a joint are 1 apart)."""
    sk = skeleton
    caps = [c for c in range(sk.n_joints) if sk.joints[c] in sk.segment_radii_m and sk.parents[c] >= 0]
    bones = [c for _, c in sk.bones]
    ends = {c: {c, sk.parents[c]} for c in bones}
    adj = {c: [d for d in bones if d != c and ends[c] & ends[d]] for c in bones}
    pairs = []
    for a in caps:
        dist = {a: 0}
        frontier = [a]
        while frontier:
            nxt = []
            for b in frontier:
                for d in adj[b]:
                    if d not in dist:
                        dist[d] = dist[b] + 1
                        nxt.append(d)
            frontier = nxt
        for b in caps:
            if b > a and dist.get(b, 10**6) >= min_separation:
                pairs.append((a, b))
    return tuple(pairs)


def collision(motion: Motion, /, *, calibration: Calibration | None = None, radius_scale: float = 1.0,
              min_separation: int = 3, limb_pairs: bool = False, attach_fraction: float = 0.35) -> Flags:
    """Flag limbs that pass through the body or through each other.

    Each bone with a radius in the skeleton's ``segment_radii_m`` is a capsule (a segment swept by a
    sphere). Two capsules interpenetrate when the distance between their segments is below the sum of
    their radii. The radii are scaled by the subject's size: ``calibration.size`` (torso length) over
    :data:`REFERENCE_TORSO_M`, clipped to [0.6, 1.5], times ``radius_scale``.

    Parameters
    ----------
    motion
        The recording.
    calibration
        Subject model (computed from ``motion`` when None).
    radius_scale
        Extra factor on every radius (below 1 = only deep interpenetration counts).
    min_separation
        Bones closer than this in the skeleton graph are never tested (neighbours touch by design).
    limb_pairs
        Also test limbs against each other (forearm through forearm, knee through knee). Off by
        default: hands clasp, arms cross and knees touch in ordinary motion, and on real recordings
        these contacts dominate what the test finds (``docs/detection.md``).
    attach_fraction
        A contact whose closest point lies in this proximal fraction of a limb segment is not counted:
        that end is where the limb joins the trunk (an elbow resting at the side, the top of the thigh
        beside the pelvis).

    Notes
    -----
    The intruder is flagged, not the body it enters: for a limb against the torso or head, the child
    joint of the limb's bone and every joint below it (a hand through the belly flags the hand and its
    fingers; a forearm flags wrist and hand); for two limbs, both. Vectorised over frames; NaN
    samples never collide.
    """
    check_param("collision", "radius_scale", radius_scale,
                isinstance(radius_scale, (int, float)) and not isinstance(radius_scale, bool)
                and radius_scale > 0, "a float > 0")
    check_param("collision", "min_separation", min_separation,
                isinstance(min_separation, int) and min_separation >= 1, "an int >= 1")
    check_param("collision", "limb_pairs", limb_pairs, isinstance(limb_pairs, bool), "a bool")
    check_param("collision", "attach_fraction", attach_fraction,
                isinstance(attach_fraction, (int, float)) and 0 <= attach_fraction < 1, "a float in [0, 1)")
    sk = motion.skeleton
    n, nj = motion.n_frames, motion.n_joints
    flag = np.zeros((n, nj), dtype=bool)
    pairs = capsule_pairs(sk, min_separation)
    if not pairs or n == 0:
        return Flags.single("collision", flag, motion.joints)
    scale = 1.0
    ref = REFERENCE_TORSO_M.get(sk.name)
    if ref is not None:
        cal = calibration if calibration is not None else calibrate(motion)
        if np.isfinite(cal.size) and cal.size > 0:
            scale = float(np.clip(cal.size / ref, 0.6, 1.5))
    scale *= float(radius_scale)
    pos = np.asarray(motion.positions)
    par = np.asarray(sk.parents)
    rad = np.array([sk.segment_radii_m.get(j, 0.0) for j in sk.joints]) * scale
    mirror = sk.mirror()
    limb = np.array([mirror[j] != j for j in range(nj)])
    keep = np.array([limb_pairs or not (limb[i] and limb[k]) for i, k in pairs], dtype=bool)
    pairs = tuple(p for p, ok in zip(pairs, keep, strict=True) if ok)
    if not pairs:
        return Flags.single("collision", flag, motion.joints)
    a = np.array([p[0] for p in pairs])
    b = np.array([p[1] for p in pairs])
    d, sa, sb = segment_closest(pos[:, par[a]], pos[:, a], pos[:, par[b]], pos[:, b])  # (n, n_pairs)
    with np.errstate(invalid="ignore"):
        hit = d < (rad[a] + rad[b])
        hit &= ~limb[a] | (sa >= attach_fraction)
        hit &= ~limb[b] | (sb >= attach_fraction)
    hits: dict[str, int] = {}
    for k in np.flatnonzero(hit.any(axis=0)):
        ca, cb = int(a[k]), int(b[k])
        rows = hit[:, k]
        intruders = [c for c in (ca, cb) if limb[c]] or [ca, cb]
        for c in intruders:
            for j in (c, *sk.descendants(c)):
                flag[:, j] |= rows & ~np.isnan(pos[:, j, 0])
        hits[f"{sk.joints[ca]}~{sk.joints[cb]}"] = int(rows.sum())
    return Flags.single("collision", flag, motion.joints,
                        details={"radius_scale": scale, "pairs_hit": hits})
