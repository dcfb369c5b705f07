"""Azure Kinect Body Tracking skeleton (32 joints), also used by Orbbec Femto.

Joint order and hierarchy follow ``k4abt_joint_id_t`` and the joint hierarchy table of the Azure
Kinect DK documentation, "Azure Kinect body tracking joints"
(learn.microsoft.com/azure/kinect-dk/body-joints). Older SDK headers spell joint 1 ``SPINE_NAVAL``;
both spellings are accepted.
"""

from __future__ import annotations

from ..skeleton import Skeleton

JOINTS = (
    "PELVIS", "SPINE_NAVEL", "SPINE_CHEST", "NECK",
    "CLAVICLE_LEFT", "SHOULDER_LEFT", "ELBOW_LEFT", "WRIST_LEFT", "HAND_LEFT", "HANDTIP_LEFT",
    "THUMB_LEFT",
    "CLAVICLE_RIGHT", "SHOULDER_RIGHT", "ELBOW_RIGHT", "WRIST_RIGHT", "HAND_RIGHT",
    "HANDTIP_RIGHT", "THUMB_RIGHT",
    "HIP_LEFT", "KNEE_LEFT", "ANKLE_LEFT", "FOOT_LEFT",
    "HIP_RIGHT", "KNEE_RIGHT", "ANKLE_RIGHT", "FOOT_RIGHT",
    "HEAD", "NOSE", "EYE_LEFT", "EAR_LEFT", "EYE_RIGHT", "EAR_RIGHT",
)  # fmt: skip

PARENTS = (
    -1, 0, 1, 2,
    2, 4, 5, 6, 7, 8, 7,
    2, 11, 12, 13, 14, 15, 14,
    0, 18, 19, 20,
    0, 22, 23, 24,
    3, 26, 26, 26, 26, 26,
)  # fmt: skip


def _pairs() -> tuple[tuple[int, int], ...]:
    idx = {j: i for i, j in enumerate(JOINTS)}
    return tuple(
        (idx[j], idx[j.replace("LEFT", "RIGHT")]) for j in JOINTS if j.endswith("_LEFT")
    )


# Range of motion as the angle between a joint's incoming and outgoing bone (180 = straight;
# elbows and knees signed, > 180 = hyperextension). Sources per row: docs/joint_limits.md.
ANGLE_LIMITS: dict[str, tuple[float, float]] = {
    "SPINE_NAVEL": (110.0, 180.0),
    "SPINE_CHEST": (110.0, 180.0),
    "NECK": (120.0, 180.0),
    "CLAVICLE_LEFT": (50.0, 150.0),
    "CLAVICLE_RIGHT": (50.0, 150.0),
    "SHOULDER_LEFT": (20.0, 180.0),
    "SHOULDER_RIGHT": (20.0, 180.0),
    "ELBOW_LEFT": (30.0, 195.0),
    "ELBOW_RIGHT": (30.0, 195.0),
    "WRIST_LEFT": (90.0, 180.0),
    "WRIST_RIGHT": (90.0, 180.0),
    "HIP_LEFT": (45.0, 180.0),
    "HIP_RIGHT": (45.0, 180.0),
    "KNEE_LEFT": (40.0, 195.0),
    "KNEE_RIGHT": (40.0, 195.0),
    "ANKLE_LEFT": (60.0, 165.0),
    "ANKLE_RIGHT": (60.0, 165.0),
}

# Capsule radius (m) around the bone ending at each joint, adult of average build, kept below
# body surface radii so that touching is not interpenetration (docs/detection.md).
SEGMENT_RADII_M: dict[str, float] = {
    "SPINE_NAVEL": 0.1,
    "SPINE_CHEST": 0.1,
    "NECK": 0.08,
    "HEAD": 0.06,
    "ELBOW_LEFT": 0.045,
    "ELBOW_RIGHT": 0.045,
    "WRIST_LEFT": 0.035,
    "WRIST_RIGHT": 0.035,
    "HAND_LEFT": 0.03,
    "HAND_RIGHT": 0.03,
    "KNEE_LEFT": 0.065,
    "KNEE_RIGHT": 0.065,
    "ANKLE_LEFT": 0.045,
    "ANKLE_RIGHT": 0.045,
    "FOOT_LEFT": 0.035,
    "FOOT_RIGHT": 0.035,
}


SKELETON = Skeleton(
    name="azure_kinect",
    joints=JOINTS,
    parents=PARENTS,
    symmetric_pairs=_pairs(),
    angle_limits=ANGLE_LIMITS,
    segment_radii_m=SEGMENT_RADII_M,
    aliases={"SPINE_NAVAL": "SPINE_NAVEL"},
    source="Azure Kinect DK documentation, 'Azure Kinect body tracking joints' (k4abt_joint_id_t)",
)
