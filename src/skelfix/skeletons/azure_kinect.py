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


SKELETON = Skeleton(
    name="azure_kinect",
    joints=JOINTS,
    parents=PARENTS,
    symmetric_pairs=_pairs(),
    aliases={"SPINE_NAVAL": "SPINE_NAVEL"},
    source="Azure Kinect DK documentation, 'Azure Kinect body tracking joints' (k4abt_joint_id_t)",
)
