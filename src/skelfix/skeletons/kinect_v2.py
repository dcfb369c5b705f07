"""Kinect for Windows v2 skeleton (25 joints).

Joint order is the ``JointType`` enumeration of the Kinect for Windows SDK 2.0; the hierarchy is the
bone list drawn by the SDK's BodyBasics sample (thumbs hang from the wrist, hand tips from the hand).
"""

from __future__ import annotations

from ..skeleton import Skeleton

JOINTS = (
    "SpineBase", "SpineMid", "Neck", "Head",
    "ShoulderLeft", "ElbowLeft", "WristLeft", "HandLeft",
    "ShoulderRight", "ElbowRight", "WristRight", "HandRight",
    "HipLeft", "KneeLeft", "AnkleLeft", "FootLeft",
    "HipRight", "KneeRight", "AnkleRight", "FootRight",
    "SpineShoulder", "HandTipLeft", "ThumbLeft", "HandTipRight", "ThumbRight",
)  # fmt: skip

PARENTS = (
    -1, 0, 20, 2,
    20, 4, 5, 6,
    20, 8, 9, 10,
    0, 12, 13, 14,
    0, 16, 17, 18,
    1, 7, 6, 11, 10,
)  # fmt: skip


def _pairs() -> tuple[tuple[int, int], ...]:
    idx = {j: i for i, j in enumerate(JOINTS)}
    return tuple((idx[j], idx[j.replace("Left", "Right")]) for j in JOINTS if j.endswith("Left"))


# Range of motion as the angle between a joint's incoming and outgoing bone (180 = straight;
# elbows and knees signed, > 180 = hyperextension). Sources per row: docs/joint_limits.md.
ANGLE_LIMITS: dict[str, tuple[float, float]] = {
    "SpineMid": (110.0, 180.0),
    "SpineShoulder": (110.0, 180.0),
    "Neck": (120.0, 180.0),
    "ShoulderLeft": (20.0, 180.0),
    "ShoulderRight": (20.0, 180.0),
    "ElbowLeft": (30.0, 195.0),
    "ElbowRight": (30.0, 195.0),
    "WristLeft": (90.0, 180.0),
    "WristRight": (90.0, 180.0),
    "HipLeft": (45.0, 180.0),
    "HipRight": (45.0, 180.0),
    "KneeLeft": (40.0, 195.0),
    "KneeRight": (40.0, 195.0),
    "AnkleLeft": (60.0, 165.0),
    "AnkleRight": (60.0, 165.0),
}

# Capsule radius (m) around the bone ending at each joint, adult of average build, kept below
# body surface radii so that touching is not interpenetration (docs/detection.md).
SEGMENT_RADII_M: dict[str, float] = {
    "SpineMid": 0.1,
    "SpineShoulder": 0.1,
    "Neck": 0.07,
    "Head": 0.06,
    "ElbowLeft": 0.045,
    "ElbowRight": 0.045,
    "WristLeft": 0.035,
    "WristRight": 0.035,
    "HandLeft": 0.03,
    "HandRight": 0.03,
    "KneeLeft": 0.065,
    "KneeRight": 0.065,
    "AnkleLeft": 0.045,
    "AnkleRight": 0.045,
    "FootLeft": 0.035,
    "FootRight": 0.035,
}


SKELETON = Skeleton(
    name="kinect_v2",
    joints=JOINTS,
    parents=PARENTS,
    symmetric_pairs=_pairs(),
    angle_limits=ANGLE_LIMITS,
    segment_radii_m=SEGMENT_RADII_M,
    source="Kinect for Windows SDK 2.0, JointType enumeration and BodyBasics bone list",
)
