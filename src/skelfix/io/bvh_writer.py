"""BVH export with joint rotations derived from joint positions (Blender, MotionBuilder, bvhio...).

The file follows the Biovision convention every importer reads: a ``HIERARCHY`` of joints with rest
``OFFSET`` s, the root with six channels (``Xposition Yposition Zposition`` then the three
rotations), every other joint with three rotation channels in the same order, and a ``MOTION``
block with one line per frame. Rotations are intrinsic Euler angles in degrees in the channel order
(``ZXY`` by default: ``R = Rz @ Rx @ Ry``), unwrapped over time so no channel jumps by 360.

Axes, units, rest pose, twist and missing-joint rules are those of
:mod:`skelfix.joint_rotations`: Y up, subject facing +Z, metres by default (``units="cm"`` for
tools that expect centimetres), T-pose rest with calibrated bone lengths. With ``lengths="exact"``
every joint also gets ``Xposition Yposition Zposition`` channels that carry its per-frame offset, so
the file reproduces the input positions exactly. Those channels *replace* the joint's ``OFFSET``, as
Blender, bvhio and MotionBuilder read them (MotionBuilder writes such files with the channels equal
to the ``OFFSET`` at rest); a reader that adds ``OFFSET`` and channels misplaces such joints. The
root's ``OFFSET`` is always zero, so both readings agree for the root. The default
``"calibrated"`` writes rotations only, the form retargeting tools expect.

BVH needs a constant frame rate: ``Frame Time`` is ``1 / motion.fps`` with all its digits; frames the
tracker dropped are not re-inserted (resample first if the timing matters: ``Motion.resample`` or
``skelfix convert --resample FPS``). BVH has no place for the take's start time: frame 1 is the first
frame, whatever time it was recorded at (skelfix JSON, TRC, C3D and glTF keep it). Blender's BVH
importer takes the rate and range from the file only with *Update Scene FPS* and *Update Scene
Duration* ticked (both off by default; ``bpy.ops.import_anim.bvh(update_scene_fps=True,
update_scene_duration=True)``); see ``docs/interop.md``.
"""

from __future__ import annotations

import itertools
import os
import warnings
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import IO, Literal

import numpy as np
from numpy.typing import NDArray
from scipy.spatial.transform import Rotation

from .._errors import ParameterError, check_param
from ..atomic import atomic_write, refuse_input_overwrite
from ..axes import Axes
from ..joint_rotations import Kinematics, Rest, Unwrap, solve_blocks
from ..motion import Motion

__all__ = ["write_bvh", "body_paths", "euler_channels"]

_UNITS = {"m": 1.0, "cm": 100.0, "mm": 1000.0}
_ORDERS = ("ZXY", "ZYX", "XYZ", "XZY", "YXZ", "YZX")


def euler_channels(kin: Kinematics, rotation_order: str = "ZXY") -> NDArray[np.float64]:
    """``(n_frames, n_joints, 3)`` intrinsic Euler angles in degrees, in ``rotation_order``, unwrapped."""
    eul = _euler(kin, rotation_order)
    if len(eul) > 1:
        eul = np.unwrap(eul, period=360.0, axis=0)
    return eul


def _euler(kin: Kinematics, rotation_order: str) -> NDArray[np.float64]:
    n, nj = kin.local.shape[:2]
    with warnings.catch_warnings():
        # gimbal lock: scipy still returns angles that give the same rotation
        warnings.simplefilter("ignore", UserWarning)
        eul = Rotation.from_quat(kin.local.reshape(-1, 4)).as_euler(rotation_order, degrees=True)
    return eul.reshape(n, nj, 3)


def _name(s: str) -> str:
    return "".join(ch if ch.isalnum() or ch in "_-." else "_" for ch in s) or "joint"


def body_paths(motions: Sequence[Motion], path: str | Path, /) -> list[Path]:
    """The files :func:`write_bvh` writes for ``motions``: ``path`` for one body, else one
    ``<stem>.body<ID>.bvh`` per body beside it (BVH holds one skeleton per file)."""
    p = Path(path)
    if len(motions) == 1:
        return [p]
    return [p.with_name(f"{p.stem}.body{m.meta.get('body_id', i)}{p.suffix}")
            for i, m in enumerate(motions)]


def write_bvh(
    motion: Motion | Sequence[Motion],
    path: str | os.PathLike[str],
    /,
    *,
    rotation_order: str = "ZXY",
    units: Literal["m", "cm", "mm"] = "m",
    axes: Axes = "auto",
    rest: Rest = "tpose",
    lengths: Literal["calibrated", "exact"] = "calibrated",
    orientations: NDArray[np.float64] | None = None,
    twist_share: float = 0.5,
    precision: int = 6,
    block: int = 4096,
) -> list[Path]:
    """Write a motion as BVH with root translation and per-joint rotations.

    Parameters
    ----------
    motion
        One body, or several: several bodies go to one file each, ``<stem>.body<ID>.bvh`` beside
        ``path`` (BVH holds one skeleton).
    path
        Target file; written atomically, never the motion's own source file.
    rotation_order
        Euler channel order, one of ``ZXY`` (default), ``ZYX``, ``XYZ``, ``XZY``, ``YXZ``, ``YZX``;
        intrinsic, i.e. ``ZXY`` means ``R = Rz @ Rx @ Ry``.
    units
        Length unit of offsets and positions in the file.
    axes, rest, lengths, orientations, twist_share
        See :func:`skelfix.joint_rotations.solve`. ``orientations`` (Azure Kinect joint
        orientations, ``w, x, y, z``) sets the twist of single-child joints.
    precision
        Decimals written.
    block
        Frames solved and written at a time (:func:`skelfix.joint_rotations.solve_blocks`): memory
        in proportion to it, not to the take; the file is the same for any value.

    Returns
    -------
    list of Path
        The files written.

    Notes
    -----
    NaN joints (unrepaired gaps) hold their last rotation; a NaN root holds its last position.
    Leaf joints (hand tips, feet, face points) are ``JOINT`` s with zero rotation and a short
    ``End Site`` along their bone, so their positions survive the round trip.

    Examples
    --------
    >>> import numpy as np, tempfile, pathlib
    >>> from skelfix import Motion, skeletons
    >>> sk = skeletons.get("kinect_v1")
    >>> rng = np.random.default_rng(0)
    >>> m = Motion(positions=rng.normal(size=(4, 20, 3)), time=np.arange(4) / 30, skeleton=sk)
    >>> out = write_bvh(m, pathlib.Path(tempfile.mkdtemp()) / "a.bvh")
    >>> out[0].read_text().splitlines()[0]
    'HIERARCHY'
    """
    order = rotation_order.upper() if isinstance(rotation_order, str) else rotation_order
    check_param("write_bvh", "rotation_order", rotation_order, order in _ORDERS, f"one of {_ORDERS}")
    check_param("write_bvh", "units", units, units in _UNITS, "'m', 'cm' or 'mm'")
    check_param("write_bvh", "precision", precision, isinstance(precision, int) and 1 <= precision <= 12,
                "an int in 1..12")
    check_param("write_bvh", "block", block, isinstance(block, int) and block >= 1, "an int >= 1")
    p = Path(path)
    motions = [motion] if isinstance(motion, Motion) else list(motion)
    if not motions:
        raise ParameterError("write_bvh needs at least one Motion; got an empty list.")
    if len(motions) > 1 and orientations is not None:
        raise ParameterError("write_bvh: 'orientations' can only be given for a single body.")
    targets = body_paths(motions, p)
    refuse_input_overwrite(motions, p)
    for m, t in zip(motions, targets, strict=True):
        refuse_input_overwrite([m], t)
        blocks = solve_blocks(m, block=block, axes=axes, rest=rest, lengths=lengths,
                              orientations=orientations, twist_share=twist_share)
        with atomic_write(t, "w", encoding="ascii", newline="\n") as f:
            _write_bvh_text(f, blocks, m.n_frames, m.fps, order, _UNITS[units], precision)
    return targets


def _write_bvh_text(f: IO[str], blocks: Iterator[Kinematics], n: int, fps: float, order: str,
                    scale: float, precision: int) -> None:
    """The BVH text of ``blocks`` (consecutive blocks of frames of one take, ``n`` frames in all),
    written to ``f`` one block of frames at a time; the same text as one block of all frames."""
    first = next(blocks)
    nj = first.local.shape[1]
    children: list[list[int]] = [[] for _ in range(nj)]
    for c, par in enumerate(first.parents):
        if par >= 0:
            children[par].append(c)
    rot_ch = " ".join(f"{a}rotation" for a in order)
    exact = first.translations is not None
    fmt = f"{{:.{precision}f}}"
    lines = ["HIERARCHY"]
    channels: list[tuple[str, int]] = []  # the MOTION columns: ("root" | "translation" | "rotation", joint)
    root = first.order[0]

    def emit(j: int, depth: int) -> None:
        ind = "\t" * depth
        kw = "ROOT" if j == root else "JOINT"
        lines.append(f"{ind}{kw} {_name(first.joints[j])}")
        lines.append(f"{ind}{{")
        # the root's OFFSET is zero so that readers that add OFFSET to the position channels and
        # readers that replace it (Blender, bvhio, MotionBuilder) agree
        off = np.zeros(3) if j == root else first.offsets[j] * scale
        lines.append(f"{ind}\tOFFSET " + " ".join(fmt.format(v) for v in off))
        if j == root or exact:
            lines.append(f"{ind}\tCHANNELS 6 Xposition Yposition Zposition {rot_ch}")
            channels.append(("root" if j == root else "translation", j))
        else:
            lines.append(f"{ind}\tCHANNELS 3 {rot_ch}")
        channels.append(("rotation", j))
        if children[j]:
            for c in children[j]:
                emit(c, depth + 1)
        else:
            length = float(np.linalg.norm(first.offsets[j])) if j != root else 0.0
            d = first.offsets[j] / length if length > 0 else np.array([0.0, 1.0, 0.0])
            end = d * max(0.25 * length, 0.02) * scale
            lines.append(f"{ind}\tEnd Site")
            lines.append(f"{ind}\t{{")
            lines.append(f"{ind}\t\tOFFSET " + " ".join(fmt.format(v) for v in end))
            lines.append(f"{ind}\t}}")
        lines.append(f"{ind}}}")

    emit(root, 0)
    frame_time = 1.0 / fps if np.isfinite(fps) and fps > 0 else 1.0 / 30.0
    lines.append("MOTION")
    lines.append(f"Frames: {n}")
    # all digits: Blender's importer ("Update Scene FPS") then gets the exact rate (fps_base 1.0 at 30 fps)
    lines.append(f"Frame Time: {frame_time!r}")
    f.write("\n".join(lines) + "\n")
    unwrap = Unwrap(360.0)  # over the whole take, as euler_channels
    tiny = 0.5 * 10.0**-precision
    for kin in itertools.chain([first], blocks):
        eul = unwrap(_euler(kin, order)) if n > 1 else _euler(kin, order)
        cols = []
        for kind, j in channels:
            if kind == "root":
                cols.append(kin.root_position * scale)
            elif kind == "translation":
                cols.append(kin.translations[:, j] * scale)  # type: ignore[index]
            else:
                cols.append(eul[:, j])
        data = np.concatenate(cols, axis=1)
        data = np.where(np.abs(data) < tiny, 0.0, data)  # no "-0.000000"
        # one %-format per block: the same text as fmt.format per value (both are Python's "f" repr)
        row = " ".join([f"%.{precision}f"] * data.shape[1])
        f.write("\n".join([row] * len(data)) % tuple(data.ravel().tolist()) + "\n")
