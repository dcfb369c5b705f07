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


SKELETON = Skeleton(
    name="kinect_v2",
    joints=JOINTS,
    parents=PARENTS,
    symmetric_pairs=_pairs(),
    source="Kinect for Windows SDK 2.0, JointType enumeration and BodyBasics bone list",
)
