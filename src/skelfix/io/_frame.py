"""The coordinate frame a marker file (TRC, C3D) is written in, and how to read it back.

``axes="y-up"`` (default for TRC and C3D, as OpenSim, Pose2Sim and most biomechanics tools expect):
a tracker's camera space is turned so that Y is up and the subject faces +Z, with the rotation of
:func:`skelfix.axes.export_axes` (Azure Kinect / Orbbec, y down and z forward: 180 deg
about X; Kinect v2 / v1, y up and z forward: 180 deg about Y). Data without a tracker skeleton (a
marker set read from C3D/TRC, already in its lab frame) are written as they are. ``axes="tracker"``
writes the camera space unchanged (skelfix before 0.2).

The rotations are diagonal sign flips, so they are exact in floating point, and the file records them
(TRC: ``axes=`` in the ``PathFileType`` line; C3D: the ``SKELFIX:AXES`` parameter), so skelfix's readers
turn the data back into the tracker's frame bit for bit.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .._errors import ParameterError
from ..motion import Motion

__all__ = ["output_frame", "output_flips", "undo_frame", "AXES_CHOICES"]

AXES_CHOICES = ("y-up", "tracker")
_FLIPS = {"y_down": (1.0, -1.0, -1.0), "y_up": (-1.0, 1.0, -1.0), "none": (1.0, 1.0, 1.0)}


def output_frame(motion: Motion, axes: str, path: Path) -> tuple[NDArray[np.float64], str]:
    """The positions to write and the tag naming the input convention they were turned from.

    The tag is ``"tracker"`` (written as recorded) or ``"y_up<-y_down"`` style (turned from ``y_down``).
    """
    flips, tag = output_flips(motion, axes, path)
    pos = np.asarray(motion.positions)
    return (pos if flips is None else pos * flips), tag


def output_flips(motion: Motion, axes: str, path: Path) -> tuple[NDArray[np.float64] | None, str]:
    """:func:`output_frame` without the positions: the per-axis signs to multiply them by (None:
    as they are) and the tag, for writers that turn a block of frames at a time."""
    a = str(axes).replace("_", "-").lower()
    if a not in AXES_CHOICES:
        raise ParameterError(f"The 'axes' parameter of the {path.suffix or 'marker'} writer must be 'y-up' or "
                             f"'tracker'. Got {axes!r} instead.")
    if a == "tracker":
        return None, "tracker"
    from ..axes import export_axes

    m = export_axes(motion, "auto")
    src = next((k for k, v in _FLIPS.items() if np.array_equal(np.diag(m), v)), "none")
    if src == "none":
        return None, "tracker"
    return np.array(_FLIPS[src]), f"y_up<-{src}"


def undo_frame(pos: NDArray[np.float64], tag: Any) -> NDArray[np.float64]:
    """Positions read from a file written with ``tag`` back in the tracker's frame (exact)."""
    t = str(tag or "").strip("\x00 ")
    if not t.startswith("y_up<-"):
        return pos
    src = t.split("<-", 1)[1]
    if src not in _FLIPS:
        return pos
    return pos * np.array(_FLIPS[src])
