"""Kinect for Windows v1 skeleton (20 joints).

Joint order is ``NUI_SKELETON_POSITION_INDEX`` of the Kinect for Windows SDK 1.8 (HipCenter first);
the hierarchy is the SDK's skeleton bone list (SkeletonBasics sample).
"""

from __future__ import annotations

from ..skeleton import Skeleton

JOINTS = (
    "HipCenter", "Spine", "ShoulderCenter", "Head",
    "ShoulderLeft", "ElbowLeft", "WristLeft", "HandLeft",
    "ShoulderRight", "ElbowRight", "WristRight", "HandRight",
    "HipLeft", "KneeLeft", "AnkleLeft", "FootLeft",
    "HipRight", "KneeRight", "AnkleRight", "FootRight",
)  # fmt: skip

PARENTS = (
    -1, 0, 1, 2,
    2, 4, 5, 6,
    2, 8, 9, 10,
    0, 12, 13, 14,
    0, 16, 17, 18,
)  # fmt: skip


def _pairs() -> tuple[tuple[int, int], ...]:
    idx = {j: i for i, j in enumerate(JOINTS)}
    return tuple((idx[j], idx[j.replace("Left", "Right")]) for j in JOINTS if j.endswith("Left"))


SKELETON = Skeleton(
    name="kinect_v1",
    joints=JOINTS,
    parents=PARENTS,
    symmetric_pairs=_pairs(),
    source="Kinect for Windows SDK 1.8, NUI_SKELETON_POSITION_INDEX and SkeletonBasics bone list",
)
