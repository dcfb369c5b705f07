"""The online compensator: repaired frames from a running tracker, delayed by exactly K frames.

How it works, per body:

* a ring buffer keeps the last ``history + lookahead + 1`` frames as they arrived (positions with
  the samples that are not observed set to NaN, timestamps, the tracker's confidence);
* frame ``e`` is emitted when frame ``e + lookahead`` of the same body arrives (or when the body
  leaves, or on :meth:`Compensator.flush`);
* **fast path**: if every joint of frame ``e`` is observed (and no blend is running) the frame is
  emitted as it came, with no fill call;
* otherwise, if some missing joint of frame ``e`` has an observed sample before *and* after it
  inside the buffered window ``e - history .. e + lookahead``, the registered fill method runs on
  that window exactly as :func:`skelfix.fill` would (same ``fillable`` mask, same ``fill_array``
  call) and frame ``e``'s row is taken: the online output then equals the offline repair of the
  same window;
* a missing joint whose gap is not closed inside the look-ahead is **extrapolated**: by default
  (``model="pose"``) its own velocity at first, handing over to a linear pose model learned from
  the buffered frames when the gap starts, which predicts it from the joints still observed (a
  lost limb moves on with the body that is still seen); where that model cannot be learned,
  ``model="mixed"``: its own velocity handing over to the bone's angular velocity about its
  repaired parent at the bone length learned so far (the paper's dynamic estimate). Velocities
  fade with time constant ``damping_s`` so a long gap does not spin the limb away, and each
  motion is scaled by how well it predicted the joint in pretend gaps of the buffered frames
  (``backtest``);
* when such a gap closes inside the look-ahead, the output eases from the extrapolation to
  the window fill over the frames left before the joint returns; when it closes with no frame left
  to ramp over (``lookahead=0``, or a gap longer than the window), the offset is blended out over the
  first ``blend_frames`` observed frames after the return (those samples are marked filled).

Memory per body is fixed by ``history`` and ``lookahead``; bodies that stop sending frames are
flushed and dropped after ``leave_after_s``.
"""

from __future__ import annotations

import math
from collections import OrderedDict
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.linalg import lapack

from .._errors import DataError, check_param
from ..filling import get_method
from ..gap_rule import check_max_gap_s, fillable_mask
from ..motion import OBSERVED_MIN
from ..skeleton import Skeleton
from ._local import LOCAL_METHODS
from ._local import fill_row as fill_row_local
from ._window_model import mirrored_fill_row

__all__ = ["Compensator", "StreamFrame"]

_MODELS = ("pose", "prior", "mixed", "bone", "position")

# the most emitted frames each body keeps for the dynamic model's fit
_OUT_KEEP = 9
# rows of the bone-length ring (the online calibration), and how often it is refreshed
_BL_ROWS = 256
_BL_EVERY = 4
_BL_REFRESH = 16
# registered fill methods that fill each joint from that joint's own samples only (per-coordinate
# interpolation): for these the window fill is asked only for the joints missing in the emitted frame
_PER_JOINT_METHODS = frozenset({"linear", "pchip", "spline"})
# the ramp from an extrapolation into the window fill eases in with weight w**3 (w linear in frames
# left to the joint's return): measured on the bench's Azure and mocap gaps at K = 3, more accurate
# than w**2 (which was more accurate than a linear ramp) for model "mixed" and "pose"
_RAMP_POW = 3
# pose model (model="pose"): fewest buffered frames to learn from, and the ridge penalty relative to
# the mean squared feature norm
_POSE_MIN_ROWS = 20
_POSE_RIDGE = 0.1
# the pose model's estimate (the joint's offset from its anchor) is kept within the range it took
# in the training frames, widened by this share of the range on each side: a body part that moved
# little while the model was learned (a leg while the hands worked) is not swung by a pose of the
# other joints the model never saw
_POSE_CLAMP = 0.1
# model="pose", backtest=: the two motions of the hand-over (the joint's damped velocity, the pose
# model's displacement) are scaled per horizon by their least-squares fit when back-tested on the
# buffered window (every observed frame of the joint the start of a pretend gap, the frame h later
# its truth; the pose model's residuals leave-one-out), in [0, 1]; "blend" also weighs hold,
# velocity and pose by inverse mean squared error. Horizons _BT_HS (up to _BT_H frames; those in
# between take the factor below them); a horizon with fewer than _BT_MIN pairs takes the one below
# it (the first one too few: the plain hand-over).
_BT_H = 30
_BT_HS = np.array([1, 2, 3, 4, 6, 9, 13, 19, 30])   # the horizons back-tested
_BT_MIN = 4
_BACKTESTS = ("shrink", "blend", None)


@dataclass(frozen=True, eq=False)
class StreamFrame:
    """One repaired frame of one body, as emitted by :class:`Compensator`.

    Attributes
    ----------
    body
        The body id given to :meth:`Compensator.push`.
    index
        Frame number of this body (0 for its first frame since it (re)appeared).
    t
        Timestamp (s) of the frame, as pushed.
    positions
        ``(n_joints, 3)`` repaired positions (metres); NaN where nothing could be estimated.
    filled
        ``(n_joints,)`` True where the position was written by the compensator (filled,
        extrapolated or blended) rather than passed through.
    extrapolated
        ``(n_joints,)`` True where the value comes (wholly or partly) from the causal extrapolation.
    confidence
        ``(n_joints,)`` the tracker's confidence as pushed, or None.
    unrepaired
        ``(n_joints,)`` True where the sample was not observed (low confidence, a rejected jump),
        could be neither filled nor extrapolated, and keeps the tracker's value as pushed
        (``Compensator(drop_unrepaired=False)``, the default; nothing measured is lost). None: all
        False.
    """

    body: Any
    index: int
    t: float
    positions: NDArray[np.float64]
    filled: NDArray[np.bool_]
    extrapolated: NDArray[np.bool_]
    confidence: NDArray[np.float64] | None = None
    unrepaired: NDArray[np.bool_] | None = None


def _cross(a: NDArray[np.float64], b: NDArray[np.float64]) -> NDArray[np.float64]:
    """Cross product over the last axis (np.cross is slow on tiny arrays)."""
    a0, a1, a2 = a[..., 0], a[..., 1], a[..., 2]
    b0, b1, b2 = b[..., 0], b[..., 1], b[..., 2]
    return np.stack((a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0), axis=-1)


def _rotate(u: NDArray[np.float64], rotvec: NDArray[np.float64]) -> NDArray[np.float64]:
    """Rodrigues rotation of the vector ``u`` by the rotation vector ``rotvec`` (scalar math: fast)."""
    kx, ky, kz = rotvec.tolist()
    theta = math.sqrt(kx * kx + ky * ky + kz * kz)
    if theta < 1e-12:
        return u
    kx, ky, kz = kx / theta, ky / theta, kz / theta
    ux, uy, uz = u.tolist()
    c, s = math.cos(theta), math.sin(theta)
    kd = (kx * ux + ky * uy + kz * uz) * (1.0 - c)
    return np.array((ux * c + (ky * uz - kz * uy) * s + kx * kd,
                     uy * c + (kz * ux - kx * uz) * s + ky * kd,
                     uz * c + (kx * uy - ky * ux) * s + kz * kd))


def _rotvecs_from(a: NDArray[np.float64], b: NDArray[np.float64]) -> NDArray[np.float64]:
    """``(m, 3)`` rotation vectors taking unit vector ``a`` to each unit row of ``b`` (shortest arc)."""
    cr = _cross(a[None, :], b)
    s = np.sqrt(np.einsum("ij,ij->i", cr, cr))
    c = b @ a
    scale = np.where(s > 1e-12, np.arctan2(s, c) / np.where(s > 1e-12, s, 1.0), 0.0)
    return cr * scale[:, None]


def _runs_through(mask: NDArray[np.bool_], k: int) -> NDArray[np.bool_]:
    """Only the runs of True (per column) that contain row ``k``."""
    out = np.zeros_like(mask)
    n = mask.shape[0]
    for c in np.flatnonzero(mask[k]).tolist():
        col = mask[:, c]
        a, b = k, k + 1
        while a > 0 and col[a - 1]:
            a -= 1
        while b < n and col[b]:
            b += 1
        out[a:b, c] = True
    return out


class _Body:
    """Ring buffers and extrapolation state of one tracked body."""

    def __init__(self, n_joints: int, cap: int, bone_lengths: NDArray[np.float64] | None) -> None:
        j = n_joints
        self.cap = cap
        self.pos = np.full((cap, j, 3), np.nan)
        self.raw = np.full((cap, j, 3), np.nan)    # the positions as pushed (kept when unrepaired)
        self.obs = np.zeros((cap, j), dtype=bool)
        self.time = np.zeros(cap)
        self.conf: NDArray[np.float64] | None = None
        self.n_in = 0          # frames received
        self.n_out = 0         # frames emitted
        self.last_t = -np.inf
        # the last emitted frames (newest last), for the dynamic model
        self.out_pos = np.full((_OUT_KEEP, j, 3), np.nan)
        self.out_time = np.full(_OUT_KEEP, np.nan)
        self.out_head = 0      # ring index of the next emitted frame
        # extrapolation state per joint
        self.ex_active = np.zeros(j, dtype=bool)
        self.ex_mode = np.zeros(j, dtype=np.int8)   # 0 none, 1 bone rotation, 2 own position
        self.ex_t0 = np.zeros(j)
        self.ex_base = np.full((j, 3), np.nan)      # unit bone direction, or position
        self.ex_vel = np.zeros((j, 3))              # angular (rad/s) or linear (m/s) velocity
        self.ex_acc = np.zeros((j, 3))
        self.ex_len = np.full(j, np.nan)
        self.ex_llo = np.full(j, np.nan)            # range of the bone's length (keep_lengths)
        self.ex_lhi = np.full(j, np.nan)
        self.ex_pbase = np.full((j, 3), np.nan)     # parent bone's unit direction at the start
        # the bone model's fit when it was deferred (model="pose": only its fallback)
        self.lz_fit: list[tuple[Any, ...] | None] = [None] * j
        self.ex_qbase = np.full((j, 3), np.nan)     # position model (model="mixed")
        self.ex_qvel = np.zeros((j, 3))
        # pose model (model="pose"): per lost joint, the joints it is predicted from, the one its
        # coordinates are taken relative to, the ridge weights and means, and the offset at the start
        self.px_on = np.zeros(j, dtype=bool)
        self.px_feat = np.zeros((j, j), dtype=bool)
        self.px_fidx: list[NDArray[np.int64]] = [np.zeros(0, dtype=np.int64)] * j   # the same, as indices
        self.px_anchor = np.zeros(j, dtype=np.int64)
        self.px_w = np.zeros((j, 3 * j, 3))
        self.px_xm = np.zeros((j, 3 * j))
        self.px_ym = np.zeros((j, 3))
        self.px_off = np.zeros((j, 3))
        self.px_lo = np.zeros((j, 3))              # range of the offset in the training frames
        self.px_hi = np.zeros((j, 3))
        # back-test per joint and horizon (velocity and pose factors; hold / velocity / pose
        # weights of "blend"), the frame period it was made with, and the queue for the next frame
        self.bt_on = np.zeros(j, dtype=bool)
        self.bt_w = np.ones((j, _BT_H + 1, 5))
        self.bt_dt = np.ones(j)
        self.bt_todo: list[tuple[list[int], NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]] = []
        # model="prior": the prior's estimate of the lost joints in the frame being emitted
        self.pr_row: NDArray[np.float64] | None = None
        # online jump test (max_speed_mps): each joint's last accepted observed sample
        self.acc_pos = np.full((j, 3), np.nan)
        self.acc_t = np.full(j, np.nan)
        self.ramp_first = np.full(j, -1, dtype=np.int64)   # first frame of the ramp into a fill
        self.blend_left = np.zeros(j, dtype=np.int64)       # post-return blend frames left
        self.blend_total = np.zeros(j, dtype=np.int64)
        self.blend_delta = np.zeros((j, 3))
        # online calibration: a ring of bone lengths over observed frames
        self.bl_ring = np.full((_BL_ROWS, j), np.nan)
        self.bl_n = 0
        self.bl_cache = (np.array(bone_lengths, dtype=np.float64) if bone_lengths is not None
                         else np.full(j, np.nan))
        self.bl_dirty = False
        self.bl_at = 0

    def bone_lengths(self) -> NDArray[np.float64]:
        # the median over the ring is refreshed every _BL_REFRESH new rows (or while it is empty)
        if self.bl_dirty and (self.bl_n - self.bl_at >= _BL_REFRESH or not np.isfinite(self.bl_cache).any()):
            rows = self.bl_ring[: min(self.bl_n, _BL_ROWS)]
            have = np.isfinite(rows).any(axis=0)
            if have.any():
                est = self.bl_cache.copy()
                sub = np.sort(rows[:, have], axis=0)            # NaN sort last
                cnt = np.isfinite(sub).sum(axis=0)
                lo, hi = (cnt - 1) // 2, cnt // 2
                cols = np.arange(sub.shape[1])
                est[have] = 0.5 * (sub[lo, cols] + sub[hi, cols])
                self.bl_cache = est
            self.bl_dirty = False
            self.bl_at = self.bl_n
        return self.bl_cache


class Compensator:
    """Online repair of one or more tracked bodies with a fixed look-ahead.

    Push frames as they arrive with :meth:`push`; each call returns the frames that became ready,
    each delayed by exactly ``lookahead`` frames of its body. Call :meth:`flush` at the end of the
    session for the frames still held back.

    Parameters
    ----------
    skeleton
        The joint set of every body.
    lookahead
        ``K``, frames of delay: frame ``e`` of a body is emitted when frame ``e + K`` arrives.
        0 is purely causal (missing joints are extrapolated until they return).
    method
        A registered fill method (:func:`skelfix.filling.methods`) or a FillMethod instance, run on
        the buffered window when a gap closes inside the look-ahead. Default ``"pchip"``: it keeps
        six bodies under 1 ms median per frame; ``"dsra"`` is about as accurate online at this
        look-ahead and ten times slower (docs/streaming.md).
    max_gap_s
        Longest gap (s) to fill or extrapolate; past it a joint stays missing (NaN). None: no limit.
    history
        Frames of the past kept in the window for the fill (the window is ``history + 1 + K`` frames).
    min_confidence
        Samples with confidence below this are treated as missing. None: only NaN is missing (the
        confidence is ignored).
    damping_s
        Time constant (s) with which the extrapolation's angular velocity and acceleration fade.
        None: undamped, the paper's ``θ0 + ωt + ½αt²``.
    fit_frames
        Emitted frames (newest included) the dynamic model's velocity and acceleration are fitted
        over when an extrapolation starts (2..9; default 3: on the bench's gaps a short fit
        followed the motion at the start of a gap better than 8 frames, docs/streaming.md).
    acceleration
        Fit the angular acceleration too (needs ``fit_frames`` >= 5); False: velocity only.
    model
        The model of a lost joint: ``"bone"`` (its bone turns on about the repaired parent at the
        learned length), ``"position"`` (its own position moves on with its velocity),
        ``"mixed"``: the position model at first, handing over to the bone model with time
        constant ``handover_s`` (the joint's own velocity is the better guess for the first
        frames; the bone, which moves with the body, for the later ones), or ``"pose"``
        (default): the position model at first, handing over to a pose model learned from the
        buffered frames when the gap starts, which predicts the lost joint from the joints still
        observed (ridge regression of its offset from its nearest observed ancestor on the
        other joints' offsets; docs/streaming.md). Where the pose model cannot be learned
        (fewer than 20 buffered frames with the joint and the others observed) or a joint it
        reads is lost too, ``"pose"`` falls back to ``"mixed"``. ``"prior"``: as ``"pose"``, but
        handing over to the registered learned prior (``skelfix.filling.prior``, asked through
        its ``fill_array`` on the buffered frames mirrored about the emitted one); slower, and
        less accurate than ``"pose"`` on the bench (docs/streaming.md).
    handover_s
        Time constant (s) of the hand-over of ``model="mixed"``, ``"pose"`` and ``"prior"``
        (default 0.15).
    backtest
        ``model="pose"``: how far each motion of the hand-over is trusted. ``"shrink"``
        (default): when a gap starts, the joint's damped velocity and the pose model are
        back-tested on the buffered frames (each observed frame the start of a pretend gap; the
        pose model's leave-one-out residuals) and each is scaled, per horizon, by its
        least-squares fit there, in [0, 1], so a still joint whose last velocity is jitter
        stays still. ``"blend"``: also blends hold, velocity and pose by their back-tested
        inverse mean squared errors in the hand-over's first part. None: the plain hand-over.
        The back-test runs one frame after the gap starts (docs/streaming.md).
    keep_lengths
        Keep an extrapolated joint (and the extrapolation a ramp starts from) at a length from
        its parent, as repaired in this frame, within the range its bone's length took in the
        buffered window when the gap started (and its length in the last frame before it),
        moving it along the bone where it is outside (True, the default): the joints of a lost
        chain are estimated one by one, and without this a drifting estimate can carry a hand
        away from the arm (docs/streaming.md). False: as the model gives it.
    relative
        Extrapolate a bone's motion relative to its parent bone (the parent bone's turn since the
        gap began, taken from the parent's repaired positions, is applied on top); False: in the
        camera frame.
    blend_frames
        Observed frames after a return over which a left-over extrapolation offset is blended out.
        0 disables the blend (the output then jumps to the observed value).
    leave_after_s
        A body whose last frame is older than this, measured against the newest timestamp pushed,
        has its held frames emitted and its buffer dropped; it starts afresh (with its learned bone
        lengths) when it comes back.
    bone_lengths
        Known bone lengths (``(n_joints,)`` metres, NaN where unknown) to start the online
        calibration with.
    drop_unrepaired
        False (default): nothing measured is lost. A sample that is not observed (confidence
        below ``min_confidence``, or rejected by ``max_speed_mps``) and can be neither filled nor
        extrapolated (past ``max_gap_s``, no model yet) is emitted with the tracker's value as
        pushed and marked in :attr:`StreamFrame.unrepaired`, the rule of :func:`skelfix.repair`.
        True: such samples are emitted as NaN.
    max_speed_mps
        Online counterpart of :func:`skelfix.detect.jump` (None, the default: off). A sample
        farther from the joint's last accepted sample than ``max_speed_mps`` times the time between
        them is a tracker glitch when, inside the look-ahead, the joint jumps back (away from the
        glitch, within reach of that sample): the glitch samples count as missing (filled or extrapolated like any gap;
        ``stats["rejected"]`` counts them). Without a return in sight the sample is kept (a glitch
        longer than the look-ahead cannot be told from a real move), so it needs ``lookahead >= 1``
        and catches glitches of up to ``lookahead`` frames. 10 m/s is the offline detector's
        limit, above what limbs do in sport.
    **params
        Parameters of the fill method.

    Examples
    --------
    >>> import numpy as np
    >>> from skelfix import skeletons
    >>> from skelfix.stream import Compensator
    >>> sk = skeletons.get("kinect_v1")
    >>> comp = Compensator(sk, lookahead=2, method="linear")
    >>> out = []
    >>> for i in range(5):
    ...     p = np.ones((20, 3)) * i
    ...     if i == 2:
    ...         p[7] = np.nan
    ...     out += comp.push(p, t=i / 30)
    >>> out += comp.flush()
    >>> [f.index for f in out], out[2].positions[7].round(9).tolist(), bool(out[2].filled[7])
    ([0, 1, 2, 3, 4], [2.0, 2.0, 2.0], True)
    """

    def __init__(
        self,
        skeleton: Skeleton,
        /,
        *,
        lookahead: int = 3,
        method: Any = "pchip",
        max_gap_s: float | None = 1.0,
        history: int = 60,
        min_confidence: float | None = OBSERVED_MIN,
        damping_s: float | None = 0.1,
        fit_frames: int = 3,
        acceleration: bool = False,
        model: str = "pose",
        handover_s: float = 0.15,
        backtest: str | None = "shrink",
        relative: bool = False,
        keep_lengths: bool = True,
        blend_frames: int = 3,
        leave_after_s: float = 0.5,
        bone_lengths: ArrayLike | None = None,
        max_speed_mps: float | None = None,
        drop_unrepaired: bool = False,
        **params: Any,
    ) -> None:
        fn = "Compensator"
        if not isinstance(skeleton, Skeleton):
            raise DataError(f"Compensator needs a skelfix.Skeleton, got {type(skeleton).__name__}; "
                            "use skelfix.skeletons.get(name).")
        check_param(fn, "lookahead", lookahead, isinstance(lookahead, (int, np.integer))
                    and not isinstance(lookahead, bool) and lookahead >= 0, "an int >= 0")
        check_param(fn, "history", history, isinstance(history, (int, np.integer))
                    and not isinstance(history, bool) and history >= 2, "an int >= 2")
        max_gap_s = check_max_gap_s(fn, max_gap_s)
        check_param(fn, "min_confidence", min_confidence, min_confidence is None
                    or (isinstance(min_confidence, (int, float)) and 0 <= min_confidence <= 1),
                    "a float in [0, 1] or None")
        check_param(fn, "damping_s", damping_s, damping_s is None
                    or (isinstance(damping_s, (int, float)) and damping_s > 0), "a float > 0 or None")
        check_param(fn, "blend_frames", blend_frames, isinstance(blend_frames, (int, np.integer))
                    and not isinstance(blend_frames, bool) and blend_frames >= 0, "an int >= 0")
        check_param(fn, "fit_frames", fit_frames, isinstance(fit_frames, (int, np.integer))
                    and not isinstance(fit_frames, bool) and 2 <= fit_frames <= _OUT_KEEP,
                    f"an int in 2..{_OUT_KEEP}")
        check_param(fn, "model", model, model in _MODELS,
                    "'bone', 'position', 'mixed', 'prior', or 'pose' (the default)")
        check_param(fn, "backtest", backtest, backtest in _BACKTESTS, "'shrink', 'blend' or None")
        check_param(fn, "handover_s", handover_s,
                    isinstance(handover_s, (int, float)) and handover_s > 0, "a float > 0")
        check_param(fn, "leave_after_s", leave_after_s,
                    isinstance(leave_after_s, (int, float)) and leave_after_s > 0, "a float > 0")
        check_param(fn, "max_speed_mps", max_speed_mps, max_speed_mps is None
                    or (isinstance(max_speed_mps, (int, float)) and not isinstance(max_speed_mps, bool)
                        and max_speed_mps > 0), "a float > 0 or None")
        if max_speed_mps is not None and lookahead < 1:
            check_param(fn, "max_speed_mps", max_speed_mps, False,
                        "None with lookahead=0 (the jump test needs a look-ahead to see the joint "
                        "jump back)")
        check_param(fn, "drop_unrepaired", drop_unrepaired, isinstance(drop_unrepaired, bool), "a bool")
        self.drop_unrepaired = drop_unrepaired
        self.max_speed_mps = None if max_speed_mps is None else float(max_speed_mps)
        self.skeleton = skeleton
        self.lookahead = int(lookahead)
        self.history = int(history)
        self.method = get_method(method, **params)
        self._per_joint = self.method.name in _PER_JOINT_METHODS
        # the registered linear / pchip (not a subclass with other behaviour): frame e's row of the
        # window fill is computed locally (stream._local) instead of calling fill_array
        self._local = (self.method.name if self.method.name in LOCAL_METHODS
                       and type(self.method) is type(get_method(self.method.name)) else None)
        self.max_gap_s = None if max_gap_s is None else float(max_gap_s)
        self.min_confidence = None if min_confidence is None else float(min_confidence)
        self.damping_s = None if damping_s is None else float(damping_s)
        self.blend_frames = int(blend_frames)
        self.fit_frames = int(fit_frames)
        self.acceleration = bool(acceleration)
        self.relative = bool(relative)
        check_param(fn, "keep_lengths", keep_lengths, isinstance(keep_lengths, bool), "a bool")
        self.keep_lengths = keep_lengths
        self.model = model
        self._pose = model == "pose"
        self.backtest = backtest
        self._mixed = model in ("mixed", "pose", "prior")
        # model="prior": the registered learned prior, asked through the fill contract on the
        # mirrored buffer (stream._window_model)
        self._prior = get_method("prior") if model == "prior" else None
        # what the pose models started in the frame being emitted share (see _start_pose)
        self._pose_cache: dict[Any, Any] = {}
        self._bt_res: tuple[NDArray[np.int64], NDArray[np.float64]] | None = None
        # joints whose pose model was learned in the frame being emitted, for _backtest
        self._bt_pending: dict[int, tuple[NDArray[np.int64], NDArray[np.float64]]] = {}
        self.handover_s = float(handover_s)
        self.leave_after_s = float(leave_after_s)
        nj = skeleton.n_joints
        if bone_lengths is not None:
            bl = np.asarray(bone_lengths, dtype=np.float64)
            if bl.shape != (nj,):
                raise DataError(f"Compensator bone_lengths must have shape ({nj},); got {bl.shape}.")
            self._init_bl: NDArray[np.float64] | None = bl
        else:
            self._init_bl = None
        self._cap = self.history + self.lookahead + 1
        self._bodies: dict[Any, _Body] = {}
        # learned bone lengths of bodies that left, kept for when they come back (bounded)
        self._calib: OrderedDict[Any, NDArray[np.float64]] = OrderedDict()
        self._latest_t = -np.inf
        self._parents = np.array(skeleton.parents)
        self._child = np.array([c for c, p in enumerate(skeleton.parents) if p >= 0], dtype=int)
        self._par = self._parents[self._child]
        self._order = np.array(skeleton.order, dtype=np.int64)
        #: counters: frames pushed, frames emitted, frames that needed the fill method, ...,
        #: samples kept unrepaired (the tracker's value emitted, nothing could be estimated)
        self.stats = {"pushed": 0, "emitted": 0, "fast": 0, "fill_calls": 0, "extrapolated": 0,
                      "rejected": 0, "unrepaired": 0}

    # -- public API -------------------------------------------------------------------------
    @property
    def bodies(self) -> tuple[Any, ...]:
        """Ids of the bodies currently tracked (with frames in the buffer)."""
        return tuple(self._bodies)

    def bone_lengths(self, body: Any = 0) -> NDArray[np.float64]:
        """The bone lengths (m) learned so far for ``body`` (NaN where not yet seen)."""
        if body in self._bodies:
            return self._bodies[body].bone_lengths().copy()
        if body in self._calib:
            return self._calib[body].copy()
        raise DataError(f"Compensator has no body {body!r}; known: {sorted(map(str, self._bodies))}.")

    def push(self, positions: ArrayLike, confidence: ArrayLike | None = None, *, t: float,
             body: Any = 0) -> list[StreamFrame]:
        """Add one frame of one body; returns the frames that became ready (possibly none).

        Parameters
        ----------
        positions
            ``(n_joints, 3)`` metres, NaN for a joint the tracker did not give.
        confidence
            ``(n_joints,)`` in [0, 1], or None.
        t
            Timestamp (s); strictly increasing per body. Dropped frames are simply absent: the fill
            and the extrapolation use the real timestamps.
        body
            Any hashable body id (the tracker's).

        Returns
        -------
        list of StreamFrame
            Ready frames: this body's frame ``n - K`` and, when other bodies left, their held frames.
        """
        nj = self.skeleton.n_joints
        p = np.asarray(positions, dtype=np.float64)
        if p.shape != (nj, 3):
            raise DataError(f"Compensator.push: positions of body {body!r} at t={t} have shape {p.shape}; "
                            f"expected ({nj}, 3) for skeleton {self.skeleton.name!r}.")
        c = None
        if confidence is not None:
            c = np.asarray(confidence, dtype=np.float64)
            if c.shape != (nj,):
                raise DataError(f"Compensator.push: confidence of body {body!r} at t={t} has shape "
                                f"{c.shape}; expected ({nj},).")
        t = float(t)
        if not np.isfinite(t):
            raise DataError(f"Compensator.push: body {body!r} got a non-finite timestamp {t}.")
        out: list[StreamFrame] = []
        # bodies that stopped sending frames: emit what they hold and drop them
        if t > self._latest_t:
            self._latest_t = t
            for b in [b for b, s in self._bodies.items()
                      if b != body and t - s.last_t > self.leave_after_s]:
                out.extend(self._retire(b))
        s = self._bodies.get(body)
        if s is not None and t <= s.last_t:
            raise DataError(f"Compensator.push: body {body!r} got t={t:.6f} s, not after its previous "
                            f"frame at t={s.last_t:.6f} s; timestamps must increase per body.")
        if s is not None and t - s.last_t > self.leave_after_s:
            out.extend(self._retire(body))
            s = None
        if s is None:
            s = _Body(nj, self._cap, self._calib.pop(body, self._init_bl))
            self._bodies[body] = s
        self._store(s, p, c, t)
        self.stats["pushed"] += 1
        e = s.n_in - 1 - self.lookahead
        if e >= 0:
            out.append(self._emit(body, s, e, s.n_in - 1))
        return out

    def flush(self, body: Any = None) -> list[StreamFrame]:
        """Emit every held frame (of ``body``, or of all bodies) with the look-ahead available.

        The flushed bodies are dropped (their learned bone lengths are kept for a return).
        """
        out: list[StreamFrame] = []
        for b in ([body] if body is not None else list(self._bodies)):
            if b in self._bodies:
                out.extend(self._retire(b))
        return out

    # -- internals --------------------------------------------------------------------------
    def _retire(self, body: Any) -> list[StreamFrame]:
        s = self._bodies[body]
        out = [self._emit(body, s, e, s.n_in - 1) for e in range(s.n_out, s.n_in)]
        del self._bodies[body]
        self._calib[body] = s.bone_lengths().copy()
        self._calib.move_to_end(body)
        while len(self._calib) > 64:
            self._calib.popitem(last=False)
        return out

    def _store(self, s: _Body, p: NDArray[np.float64], c: NDArray[np.float64] | None, t: float) -> None:
        i = s.n_in % s.cap
        ok = ~np.isnan(p[:, 0])
        if c is not None:
            if s.conf is None:
                s.conf = np.full((s.cap, p.shape[0]), np.nan)
            s.conf[i] = c
            if self.min_confidence is not None:
                ok &= c >= self.min_confidence
        s.obs[i] = ok
        row = s.pos[i]
        row[:] = p
        s.raw[i] = p
        if not ok.all():
            row[~ok] = np.nan
        s.time[i] = t
        s.last_t = t
        # online calibration
        if s.n_in % _BL_EVERY == 0 and self._child.size:
            k = (s.n_in // _BL_EVERY) % _BL_ROWS
            d = row[self._child] - row[self._par]
            s.bl_ring[k, self._child] = np.sqrt(np.einsum("ij,ij->i", d, d))
            s.bl_n += 1
            s.bl_dirty = True
        s.n_in += 1

    def _push_out(self, s: _Body, pos: NDArray[np.float64], t: float) -> None:
        h = s.out_head
        s.out_pos[h] = pos
        s.out_time[h] = t
        s.out_head = (h + 1) % _OUT_KEEP

    def _emit(self, body: Any, s: _Body, e: int, last: int) -> StreamFrame:
        cap = s.cap
        i = e % cap
        t = float(s.time[i])
        if self.max_speed_mps is not None:
            self._reject_jumps(s, e, last)
        obs_e = s.obs[i]
        conf = None if s.conf is None else s.conf[i].copy()
        s.n_out = e + 1
        self.stats["emitted"] += 1
        nj = obs_e.shape[0]
        if s.bt_todo:
            self._run_backtests(s)
        if obs_e.all() and not s.blend_left.any() and not s.ex_active.any():
            pos = s.pos[i].copy()
            self._push_out(s, pos, t)
            self.stats["fast"] += 1
            z = np.zeros(nj, dtype=bool)
            return StreamFrame(body, e, t, pos, z, z.copy(), conf, z.copy())
        if not s.blend_left.any() and not s.ex_active.any() and not s.obs[:, ~obs_e].any():
            # every missing joint of frame e is unseen in the whole buffer (a hand the tracker
            # never found): nothing can fill or extrapolate it, so the slow path would only pass
            # the frame through (the same result, without its per-joint work)
            pos = s.pos[i].copy()
            self._push_out(s, pos, t)
            z = np.zeros(nj, dtype=bool)
            unrep = z.copy()
            if not self.drop_unrepaired:
                unrep = np.isnan(pos[:, 0]) & ~np.isnan(s.raw[i, :, 0])
                if unrep.any():
                    pos[unrep] = s.raw[i, unrep]
                    self.stats["unrepaired"] += int(unrep.sum())
            return StreamFrame(body, e, t, pos, z, z.copy(), conf, unrep)
        return self._emit_slow(body, s, e, last, t, conf)

    def _reject_jumps(self, s: _Body, e: int, last: int) -> None:
        """Mark the glitch samples of frame ``e`` (and of its glitch run up to the joint's return
        inside the look-ahead) missing; then frame ``e``'s accepted samples become the references."""
        assert self.max_speed_mps is not None
        vmax = self.max_speed_mps
        i = e % s.cap
        js = np.flatnonzero(s.obs[i] & np.isfinite(s.acc_t))
        if js.size:
            dist = np.linalg.norm(s.pos[i, js] - s.acc_pos[js], axis=1)
            for j in js[dist > vmax * (s.time[i] - s.acc_t[js])]:
                ref, t_ref = s.acc_pos[j], s.acc_t[j]
                p_prev, t_prev = s.pos[i, j], s.time[i]
                # the return: the first later step that is a jump again (from the glitch's previous
                # sample) and lands within reach of the reference; steps within the limit continue it
                back = None
                for f in range(e + 1, last + 1):
                    k = f % s.cap
                    if not s.obs[k, j]:
                        continue
                    if (np.linalg.norm(s.pos[k, j] - p_prev) > vmax * (s.time[k] - t_prev)
                            and np.linalg.norm(s.pos[k, j] - ref) <= vmax * (s.time[k] - t_ref)):
                        back = f
                        break
                    p_prev, t_prev = s.pos[k, j], s.time[k]
                if back is None:
                    continue  # no return in sight: a real move or a glitch longer than the look-ahead
                for f in range(e, back):
                    k = f % s.cap
                    if s.obs[k, j]:
                        s.obs[k, j] = False
                        s.pos[k, j] = np.nan
                        self.stats["rejected"] += 1
        ok = s.obs[i]
        s.acc_pos[ok] = s.pos[i, ok]
        s.acc_t[ok] = s.time[i]

    def _window(self, s: _Body, e: int, last: int) -> tuple[NDArray[np.int64], int]:
        lo = max(0, e - self.history, s.n_in - s.cap)
        idx = np.arange(lo, last + 1) % s.cap
        return idx, e - lo

    def _window_obs(self, s: _Body, e: int, last: int) -> tuple[NDArray[np.int64], NDArray[np.bool_]]:
        """The window's ring indices and observed mask, kept for the frame being emitted."""
        hit = self._pose_cache.get("win")
        if hit is None:
            idx, _ = self._window(s, e, last)
            hit = self._pose_cache["win"] = (idx, s.obs[idx])
        return hit

    def _emit_slow(self, body: Any, s: _Body, e: int, last: int, t: float,
                   conf: NDArray[np.float64] | None) -> StreamFrame:
        i = e % s.cap
        obs_e = s.obs[i].copy()
        pos = s.pos[i].copy()
        self._pose_cache = {}
        nj = pos.shape[0]
        filled = np.zeros(nj, dtype=bool)
        extrap = np.zeros(nj, dtype=bool)
        missing = ~obs_e
        fill_row: NDArray[np.float64] | None = None
        ret_in: NDArray[np.int64] | None = None   # frames from e to the joint's return, -1 if none
        if missing.any():
            idx, k = self._window(s, e, last)
            ow = s.obs[idx]
            self._pose_cache["win"] = (idx, ow)    # for the extrapolations started below
            cand = missing & ow[:k].any(axis=0) & ow[k + 1:].any(axis=0)
            if cand.any() and self._local is not None:
                # linear / pchip: frame e's value of the window fill, from the few samples it
                # depends on (stream._local; equal to fill_array on the window)
                fill_row = fill_row_local(self._local, s.pos[idx], ow, s.time[idx], k,
                                          np.flatnonzero(cand), self.max_gap_s)
                if np.isfinite(fill_row[:, 0]).any():
                    self.stats["fill_calls"] += 1
                    after = ow[k + 1:]
                    ret_in = np.where(after.any(axis=0), after.argmax(axis=0) + 1, -1)
                else:
                    fill_row = None
            elif cand.any():
                pw = s.pos[idx]
                tw = s.time[idx]
                if self._per_joint:
                    # each joint is filled from its own samples only: the other joints and the
                    # other gaps of the same joint cannot change frame e's result, so only the
                    # gaps through frame e are asked for
                    fillable = np.zeros_like(ow)
                    fillable[:, cand] = _runs_through(fillable_mask(~ow[:, cand], tw, max_gap_s=self.max_gap_s), k)
                else:
                    fillable = fillable_mask(~ow, tw, max_gap_s=self.max_gap_s)
                if fillable[k].any():
                    est = np.asarray(self.method.fill_array(np.array(pw, copy=True), tw,
                                                            fillable=fillable, skeleton=self.skeleton),
                                     dtype=np.float64)
                    self.stats["fill_calls"] += 1
                    wrote = fillable[k] & np.isfinite(est[k]).all(axis=1)
                    fill_row = np.where(wrote[:, None], est[k], np.nan)
                    after = ow[k + 1:]
                    first = np.where(after.any(axis=0), after.argmax(axis=0) + 1, -1)
                    ret_in = first
        # joints whose post-return blend is running: observed now, offset fading out
        blending = s.blend_left > 0
        # resolve joints parents-first so extrapolated children hang from repaired parents
        # a missing joint neither filled nor extrapolating can only start an extrapolation if it
        # was known in the last emitted frame: the others (a hand never tracked) are skipped here
        startable = np.isfinite(s.out_pos[(s.out_head - 1) % _OUT_KEEP, :, 0])
        if fill_row is not None:
            startable |= np.isfinite(fill_row[:, 0])
        todo = (missing & startable) | s.ex_active | blending | (s.ramp_first >= 0)
        s.pr_row = None
        if self._prior is not None:
            want = missing & startable
            if fill_row is not None:
                want &= ~np.isfinite(fill_row[:, 0])
            want |= s.ex_active            # (a joint that returns now: the blend's start)
            if self.max_gap_s is not None:   # not past the limit, where nothing is extrapolated
                want &= ~s.ex_active | (t - s.ex_t0 <= self.max_gap_s + 1e-9)
            if want.any():
                lo = max(0, e - self.history, s.n_in - s.cap)
                widx = np.arange(lo, e + 1) % s.cap
                s.pr_row = mirrored_fill_row(self._prior, s.pos[widx], s.time[widx], want,
                                             self.skeleton)
        # the extrapolations that start in this frame are set up first, so that their pose models'
        # back-tests run together (one window, every joint at once)
        start = todo & missing & ~s.ex_active
        if fill_row is not None:
            start &= ~np.isfinite(fill_row[:, 0])
        no_start = np.zeros(nj, dtype=bool)
        if start.any():
            self._bt_pending = {}
            for j in np.flatnonzero(start).tolist():
                s.blend_left[j] = 0
                no_start[j] = not self._start_extrapolation(s, j, t, obs_e, e, last)
            if self._bt_pending:
                self._backtest(s, self._bt_pending)
                self._bt_pending = {}
        for j in self._order[todo[self._order]].tolist():
            if obs_e[j]:
                if s.ex_active[j]:
                    # the joint returned while still extrapolating (no ramp into a fill was
                    # possible): blend the offset out over the next observed frames
                    if self.blend_frames > 0 and s.ramp_first[j] < 0:
                        ex = self._extrapolate(s, j, t, pos)
                        if ex is not None and self.keep_lengths:
                            ex = self._at_length(s, j, ex, pos)
                        if ex is not None:
                            s.blend_delta[j] = ex - pos[j]
                            s.blend_left[j] = self.blend_frames
                            s.blend_total[j] = self.blend_frames
                            blending[j] = True
                    s.ex_active[j] = False
                    s.ramp_first[j] = -1
                if blending[j]:
                    n_left = int(s.blend_left[j])
                    w = n_left / (s.blend_total[j] + 1.0)
                    pos[j] = pos[j] + w * s.blend_delta[j]
                    s.blend_left[j] = n_left - 1
                    filled[j] = True
                    extrap[j] = True
                continue
            s.blend_left[j] = 0
            f = None if fill_row is None or not np.isfinite(fill_row[j, 0]) else fill_row[j]
            if f is not None and not s.ex_active[j]:
                pos[j] = f                      # the offline fill of the window, as is
                filled[j] = True
                continue
            if not s.ex_active[j]:
                if no_start[j] or not self._start_extrapolation(s, j, t, obs_e, e, last):
                    continue
            ex = self._extrapolate(s, j, t, pos)
            if ex is None:
                continue
            if self.keep_lengths:
                ex = self._at_length(s, j, ex, pos)
            if f is not None and ret_in is not None and ret_in[j] > 0:
                # ramp from the extrapolation into the fill, reaching the fill at the return
                if s.ramp_first[j] < 0:
                    s.ramp_first[j] = e
                r = e + int(ret_in[j])
                w = ((r - e) / (r - s.ramp_first[j] + 1.0)) ** _RAMP_POW
                pos[j] = f + w * (ex - f)
            else:
                pos[j] = ex
            filled[j] = True
            extrap[j] = True
        if extrap.any():
            self.stats["extrapolated"] += 1
        self._push_out(s, pos, t)
        unrep = np.zeros(nj, dtype=bool)
        if not self.drop_unrepaired:
            # nothing measured is lost: the tracker's value where nothing could be estimated (the
            # dynamic model above saw the repaired frame, without these)
            unrep = np.isnan(pos[:, 0]) & ~np.isnan(s.raw[i, :, 0])
            if unrep.any():
                pos[unrep] = s.raw[i, unrep]
                self.stats["unrepaired"] += int(unrep.sum())
        return StreamFrame(body, e, t, pos, filled, extrap, conf, unrep)

    def _at_length(self, s: _Body, j: int, ex: NDArray[np.float64],
                   pos: NDArray[np.float64]) -> NDArray[np.float64]:
        """``ex`` moved along the bone from ``j``'s parent in ``pos`` (this frame, parents
        already repaired) into the range of lengths the bone took in the buffered window when the
        gap started (its length in the last emitted frame included); unchanged where it is in
        that range or the parent or the range is unknown."""
        p = int(self._parents[j])
        if p < 0:
            return ex
        pp = pos[p]
        d = ex - pp
        n = math.sqrt(float(d @ d))
        lo, hi = float(s.ex_llo[j]), float(s.ex_lhi[j])
        if not (math.isfinite(lo) and math.isfinite(n)) or n < 1e-9 or lo <= n <= hi:
            return ex
        return pp + d * (min(max(n, lo), hi) / n)

    def _start_extrapolation(self, s: _Body, j: int, t: float, obs_e: NDArray[np.bool_], e: int,
                             last: int) -> bool:
        """Capture the dynamic model of joint ``j`` from the last emitted frames; False if impossible.

        The bone's direction relative to its parent over the last ``fit_frames`` emitted frames is
        expressed as rotation vectors from the newest direction, and ``r(τ) = ωτ + ½ατ²`` is fitted
        by least squares through the newest frame (τ ≤ 0): the paper's angular velocity and
        acceleration, estimated over several frames so tracker jitter does not dominate.
        """
        nf = self.fit_frames
        ring = (s.out_head + np.arange(_OUT_KEEP - nf, _OUT_KEEP)) % _OUT_KEEP   # oldest .. newest
        hist = s.out_pos[ring, j]
        times = s.out_time[ring]
        okj = np.isfinite(hist[:, 0]) & np.isfinite(times)
        if not okj[-1]:
            return False        # not known in the previous frame: nothing to continue from
        p = int(self._parents[j])
        s.ex_t0[j] = times[-1]
        s.lz_fit[j] = None
        s.ex_llo[j] = s.ex_lhi[j] = np.nan
        if p >= 0:
            d0 = hist[-1] - s.out_pos[ring[-1], p]
            l0 = math.sqrt(float(d0 @ d0))
            s.ex_llo[j] = s.ex_lhi[j] = l0
            # the range the bone's length took in the buffered window (the tracker's own
            # variation of it), with its length in the last emitted frame
            idx, ow = self._window_obs(s, e, last)
            both = ow[:, j] & ow[:, p]
            if both.any():
                dw = s.pos[idx[both], j] - s.pos[idx[both], p]
                lw = np.sqrt(np.einsum("ij,ij->i", dw, dw))
                s.ex_llo[j] = min(l0, float(lw.min()))
                s.ex_lhi[j] = max(l0, float(lw.max()))
        s.ex_vel[j] = 0.0
        s.ex_acc[j] = 0.0
        if self._mixed:
            s.ex_qbase[j] = hist[-1]
            rows = np.flatnonzero(okj[:-1])
            s.ex_qvel[j] = 0.0
            if rows.size:
                tau = times[rows] - times[-1]
                s.ex_qvel[j] = (tau @ (hist[rows] - hist[-1])) / float(tau @ tau)
        if self.model != "position" and p >= 0 and np.isfinite(s.out_pos[ring[-1], p, 0]):
            par = s.out_pos[ring, p]
            d = hist - par
            n = np.sqrt(np.einsum("ij,ij->i", d, d))
            ok = okj & np.isfinite(par[:, 0]) & (n > 1e-9)
            if not ok[-1]:
                return False
            s.ex_mode[j] = 1
            bl = s.bone_lengths()[j]
            s.ex_len[j] = bl if np.isfinite(bl) else n[-1]
            s.ex_pbase[j] = np.nan
            if self._pose and not self.relative:
                # here the bone model is only the pose model's fallback: fitted from these
                # frames when first needed, if ever
                s.lz_fit[j] = (d, n, ok, times)
            elif not self.relative:
                self._bone_fit(s, j, d, n, ok, times)
            else:
                u = d / np.where(ok, n, 1.0)[:, None]
                s.ex_base[j] = u[-1]
                g = int(self._parents[p])
                pu = None
                if g >= 0:
                    gp = s.out_pos[ring, g]
                    pd = par - gp
                    pn = np.sqrt(np.einsum("ij,ij->i", pd, pd))
                    pok = np.isfinite(pd[:, 0]) & (pn > 1e-9)
                    if pok[-1]:
                        pu = pd / np.where(pok, pn, 1.0)[:, None]
                        s.ex_pbase[j] = pu[-1]
                        ok &= pok
                rows = np.flatnonzero(ok[:-1])
                if rows.size:
                    y = _rotvecs_from(u[-1], u[rows])
                    if pu is not None:
                        # the bone's own motion relative to its parent bone: the parent's turn
                        # is applied afterwards from the parent's repaired position in each frame
                        y = y - _rotvecs_from(pu[-1], pu[rows])
                    self._fit(s, j, times[rows] - times[-1], y)
        else:
            s.ex_mode[j] = 2
            s.ex_base[j] = hist[-1]
            rows = np.flatnonzero(okj[:-1])
            if rows.size:
                self._fit(s, j, times[rows] - times[-1], hist[rows] - hist[-1])
        s.px_on[j] = False
        s.bt_on[j] = False
        if self._pose:
            self._bt_res = None
            self._start_pose(s, j, obs_e, e, last, hist[-1], ring[-1])
            if s.px_on[j] and self._bt_res is not None and self.backtest is not None:
                self._bt_pending[j] = self._bt_res
        s.ex_active[j] = True
        s.ramp_first[j] = -1
        return True

    def _start_pose(self, s: _Body, j: int, obs_e: NDArray[np.bool_], e: int, last: int,
                    x_last: NDArray[np.float64], r_last: int) -> None:
        """Learn the pose model of joint ``j`` from the buffered frames (``model="pose"``).

        Features are the joints observed in frame ``e`` (and known in the last emitted frame);
        the frames of the buffered window where ``j`` and all of them were observed are the
        training set. Coordinates are taken relative to ``j``'s nearest ancestor among the
        features (the whole limb moves with it); ``j``'s offset is regressed on the features'
        offsets by ridge regression (dual form: the window has fewer frames than coordinates).
        The estimated offset is kept within the range it took in the training frames (widened by
        ``_POSE_CLAMP`` of it on each side), and the model's miss at the last emitted frame is
        kept as a constant offset, so the estimate starts where the joint was.
        """
        # joints lost in the same frame (a limb chain) share the features (the joints observed
        # now: a lost joint is never one) and usually the anchor and training frames, so the
        # window's feature matrix and the factorised Gram matrix are kept for the frame
        cache = self._pose_cache
        prev = s.out_pos[r_last]
        if "feat" not in cache:
            idx, ow = self._window_obs(s, e, last)
            feat = obs_e & np.isfinite(prev[:, 0])
            cache["feat"] = (idx, ow, feat, ow[:, feat].all(axis=1))
            # the features' columns in a frame's flat coordinates, and each column's axis
            fcols = (3 * np.flatnonzero(feat)[:, None] + np.arange(3)).ravel()
            cache["cols"] = (fcols, fcols % 3)
        idx, ow, feat, feat_rows = cache["feat"]
        rows = np.flatnonzero(ow[:, j] & feat_rows)
        if rows.size < _POSE_MIN_ROWS or feat.sum() < 3:
            return
        a = int(self._parents[j])
        while a >= 0 and not feat[a]:
            a = int(self._parents[a])
        if a < 0:
            a = int(np.flatnonzero(feat)[0])
        key = (a, rows.tobytes())
        hit = cache.get(key)
        if hit is None:
            pw = s.pos[idx[rows]]
            # the features relative to the anchor, (rows, 3 x features): the same differences
            # as (pw[:, feat] - pw[:, a:a + 1]), taken as two gathers of flat columns and one
            # subtraction (a broadcast over a last axis of 3 is slow in numpy), written in C
            # order as before (the gathers are column-major: the mean would sum in another order)
            fcols, axes = cache["cols"]
            pf = pw.reshape(rows.size, -1)
            x = np.subtract(pf[:, fcols], pf[:, axes + 3 * a], order="C")
            xm = x.mean(axis=0)
            xc = x - xm
            k = xc @ xc.T
            lam = _POSE_RIDGE * float(np.trace(k)) / rows.size + 1e-12
            cache["lam", key] = lam
            k.flat[:: rows.size + 1] += lam
            # K + lam I is symmetric positive definite (lam > 0): its Cholesky factor L gives
            # the solve (dpotrs, per joint) and the diagonal of the inverse (K^-1 = L^-T L^-1:
            # the column sums of squares of L^-1), which is 1 - leverage of each training row
            # (ridge hat matrix I - lam (K + lam I)^-1, plus the mean's 1/n), the leave-one-out
            # residual being the residual over it. About half the time of np.linalg.inv (an LU
            # solve against the identity) and of the inverse from the factor (dpotri); the same
            # figures to rounding (relative 1e-15 on the shared takes' windows)
            fac, info = lapack.dpotrf(k, lower=1, clean=1, overwrite_a=1)
            if info == 0:
                linv, info = lapack.dtrtri(fac, lower=1)
            if info != 0:                    # not positive definite in floating point
                return
            keep = np.maximum(lam * np.einsum("ij,ij->j", linv, linv) - 1.0 / rows.size, 1e-3)
            hit = cache[key] = (pw, xm, xc, fac, keep)
        pw, xm, xc, fac, keep = hit
        y = pw[:, j] - pw[:, a]
        ym = y.mean(axis=0)
        alpha, _ = lapack.dpotrs(fac, y - ym, lower=1)
        w = xc.T @ alpha
        m3 = w.shape[0]
        s.px_feat[j] = feat
        s.px_fidx[j] = np.flatnonzero(feat)
        s.px_anchor[j] = a
        s.px_w[j, :m3] = w
        s.px_xm[j, :m3] = xm
        s.px_ym[j] = ym
        lo, hi = y.min(axis=0), y.max(axis=0)
        s.px_lo[j], s.px_hi[j] = lo - _POSE_CLAMP * (hi - lo), hi + _POSE_CLAMP * (hi - lo)
        s.px_off[j] = 0.0
        s.px_on[j] = True
        p0 = self._pose_at(s, j, prev)
        if p0 is None:
            s.px_on[j] = False
        else:
            s.px_off[j] = x_last - p0
            # leave-one-out residuals of the training rows (fitted = y - lam * alpha; unclamped)
            res = np.full((idx.size, 3), np.nan)
            res[rows] = (cache["lam", key] * alpha) / keep[:, None] if ("lam", key) in cache else np.nan
            self._bt_res = (idx, res)

    def _backtest(self, s: _Body, pending: dict[int, tuple[NDArray[np.int64], NDArray[np.float64]]]) -> None:
        """Queue the back-test of the lost joints just started (run by the body's next frame).

        ``pending`` maps each joint whose pose model was learned in this frame to the buffered
        window ``idx`` and the model's leave-one-out residuals ``res`` (``(len(idx), 3)``, NaN off
        its training rows). Every frame ``r`` of the window where the joint was observed is taken
        as the last frame before a pretend gap and the observed frame ``r + h`` as its truth, for
        the horizons ``_BT_HS``; the displacement ``x[r+h] - x[r]`` is compared with what *hold*
        (0), the *velocity* (``v_r g(τ)``: ``v_r`` fitted over the ``fit_frames`` frames ending
        at ``r`` as when a gap starts, ``g`` the damped integral) and the *pose* model
        (``P[r+h] - P[r]``, ``P = x - res``) predict. Per horizon: the least-squares scale of the
        velocity and of the pose prediction, in [0, 1], and the three predictions' inverse mean
        squared errors, normalised (``backtest="blend"`` only). A horizon with fewer than
        ``_BT_MIN`` pairs takes the factors of the one below it. All joints of the frame are done
        at once (one window), by :meth:`_backtest_now`.
        """
        js = list(pending)
        idx = pending[js[0]][0]
        if any(pending[j][0] is not idx for j in js):
            for j in js:
                self._backtest(s, {j: pending[j]})
            return
        jj = np.array(js)
        # the window as it is now (the ring moves on), for the next frame of this body
        s.bt_todo.append((js, s.pos[idx][:, jj], np.stack([pending[j][1] for j in js], axis=1),
                          s.time[idx].copy()))

    def _run_backtests(self, s: _Body) -> None:
        """The back-tests queued by the previous frame of ``s`` (spread over two frames, so that a
        gap's start and its back-test do not add up in one frame): until then the factors are 1."""
        todo, s.bt_todo = s.bt_todo, []
        for js, x, res, tm in todo:
            live = [c for c, j in enumerate(js) if s.ex_active[j] and s.px_on[j]]
            if live:
                self._backtest_now(s, [js[c] for c in live], x[:, live], res[:, live], tm)

    def _backtest_now(self, s: _Body, js: list[int], x: NDArray[np.float64], res: NDArray[np.float64],
                      tm: NDArray[np.float64]) -> None:
        jj = np.array(js)
        n = x.shape[0]
        hmax = min(_BT_H, n - 1)
        nf = self.fit_frames
        if hmax < 1 or n < nf + 1:
            return
        # the velocity fitted at each row over the nf rows ending there (all observed: else NaN)
        # (rows nf - 1 .. n - 1 and the pretend gaps' first frames 0 .. n - 1 as slices and
        # broadcasts rather than gathers: the same figures, fewer copies)
        # (the joints' coordinates flattened, m x 3: a broadcast over a last axis of 3 is slow)
        xf = x.reshape(n, -1)
        v = np.full(xf.shape, np.nan)
        r0 = nf - 1
        num = np.zeros((n - r0, xf.shape[1]))
        den = np.zeros(n - r0)
        for lag in range(1, nf):
            tau = tm[r0 - lag: n - lag] - tm[r0:]
            num += tau[:, None] * (xf[r0 - lag: n - lag] - xf[r0:])
            den += tau * tau
        v[r0:] = num / den[:, None]
        hs = _BT_HS[_BT_HS <= hmax]
        src = np.arange(n)[None, :]
        dst = src + hs[:, None]                          # (H, n)
        inside = dst < n
        dst = np.minimum(dst, n - 1)
        tau = tm[dst] - tm[None, :]
        g = tau if self.damping_s is None else self.damping_s * (1.0 - np.exp(-tau / self.damping_s))
        d = x[dst] - x[None]                             # (H, n, m, 3) the truth's displacement
        hn, nn, mm = d.shape[:3]
        pv = (v[None] * g[..., None]).reshape(d.shape)
        pp = d - (res[dst] - res[None])
        # NaN wherever a sample, the velocity or a residual is missing
        valid = inside[..., None] & np.isfinite(pv[..., 0] + pp[..., 0])
        cnt = valid.sum(axis=1)                          # (H, m)
        good = cnt >= _BT_MIN
        vm = np.repeat(valid, 3, axis=-1).reshape(d.shape)   # (a mask as large as the data)
        d = np.where(vm, d, 0.0)
        q = np.where(vm, np.stack((pv, pp)), 0.0)      # (2, H, n, m, 3)
        pv, pp = q[0], q[1]

        ones = np.ones(nn)

        def dot(a: NDArray[np.float64], b: NDArray[np.float64]) -> NDArray[np.float64]:
            # sum over frames and coordinates, (H, m); a product with ones is several times
            # faster here than np.einsum or a reduction over two strided axes
            return (ones @ (a * b).reshape(hn, nn, mm * 3)).reshape(hn, mm, 3).sum(axis=-1)

        # the four sums of the two scales in one product with ones (the same per-slice sums
        # as four calls of dot): d.pv, d.pp, pv.pv, pp.pp
        sums = (ones @ np.concatenate((d * q, q * q)).reshape(4 * hn, nn, mm * 3))
        sums = sums.reshape(4, hn, mm, 3).sum(axis=-1)
        cv = np.clip(sums[0] / np.maximum(sums[2], 1e-12), 0.0, 1.0)
        cp = np.clip(sums[1] / np.maximum(sums[3], 1e-12), 0.0, 1.0)
        if self.backtest == "blend":
            ev, ep = d - pv, d - pp
            mse = np.stack((dot(d, d), dot(ev, ev), dot(ep, ep)), axis=-1) / np.maximum(cnt, 1)[..., None]
            iw = 1.0 / (mse + 1e-8)                      # 1e-8 m^2: (0.1 mm)^2
            iw /= iw.sum(axis=-1, keepdims=True)
        else:
            iw = np.zeros(cv.shape + (3,))
        fac = np.concatenate((cv[..., None], cp[..., None], iw), axis=-1)   # (H, m, 5)
        # each horizon from the nearest judged one at or below it (beyond the last: the last)
        hh = np.arange(hs.size)[:, None]
        near = np.maximum.accumulate(np.where(good, hh, 0), axis=0)        # (H, m)
        pick = near[np.searchsorted(hs, np.arange(1, _BT_H + 1), side="right") - 1]   # (_BT_H, m)
        cols = np.arange(jj.size)[None, :]
        w = fac[pick, cols]                              # (_BT_H, m, 5)
        ok = good[0]
        dt = float(tm[-1] - tm[0]) / (n - 1) if tm[-1] > tm[0] else 1.0 / 30
        for c, j in enumerate(js):
            if ok[c]:                                    # else: the first horizon cannot be judged
                s.bt_w[j, 1:] = w[:, c]
                s.bt_w[j, 0] = w[0, c]
                s.bt_dt[j] = dt
                s.bt_on[j] = True

    def _pose_at(self, s: _Body, j: int, pos: NDArray[np.float64]) -> NDArray[np.float64] | None:
        """The pose model's estimate of joint ``j`` in the frame ``pos``; None if a feature is missing.

        A feature (or the anchor) missing in ``pos`` takes its value in the last emitted frame: a
        joint lost after the gap began, and repaired later in this frame's order (or not at
        all), would otherwise switch ``j`` to the fallback model for this frame and back.
        """
        f = pos[s.px_fidx[j]]
        an = pos[s.px_anchor[j]]
        if not math.isfinite(float(f.sum() + an.sum())):
            prev = s.out_pos[(s.out_head - 1) % _OUT_KEEP]
            f = np.where(np.isnan(f), prev[s.px_fidx[j]], f)
            an = np.where(np.isnan(an), prev[s.px_anchor[j]], an)
        x = (f - an).ravel()
        m3 = x.size
        y = s.px_ym[j] + (x - s.px_xm[j, :m3]) @ s.px_w[j, :m3]
        if not math.isfinite(float(y.sum())):
            return None                    # a feature is missing (NaN spreads through the product)
        y = np.minimum(np.maximum(y, s.px_lo[j]), s.px_hi[j])
        return an + y + s.px_off[j]

    def _bone_fit(self, s: _Body, j: int, d: NDArray[np.float64], n: NDArray[np.float64],
                  ok: NDArray[np.bool_], times: NDArray[np.float64]) -> None:
        """The bone model's direction and angular velocity (:meth:`_start_extrapolation`,
        ``relative=False``) from the bone vectors ``d`` of the fitted frames."""
        u = d / np.where(ok, n, 1.0)[:, None]
        s.ex_base[j] = u[-1]
        rows = np.flatnonzero(ok[:-1])
        if rows.size:
            self._fit(s, j, times[rows] - times[-1], _rotvecs_from(u[-1], u[rows]))

    def _fit(self, s: _Body, j: int, tau: NDArray[np.float64], y: NDArray[np.float64]) -> None:
        """Least-squares ``y ≈ v·τ + ½a·τ²`` (a only with enough frames and ``acceleration``)."""
        if self.acceleration and tau.size >= 4:
            a = np.stack([tau, 0.5 * tau * tau], axis=1)
            coef = np.linalg.lstsq(a, y, rcond=None)[0]
            s.ex_vel[j], s.ex_acc[j] = coef[0], coef[1]
        else:
            s.ex_vel[j] = (tau @ y) / float(tau @ tau)

    def _extrapolate(self, s: _Body, j: int, t: float, pos: NDArray[np.float64]) -> NDArray[np.float64] | None:
        """Position of joint ``j`` at time ``t`` from its dynamic model (``pos``: this frame so far)."""
        tau = float(t - s.ex_t0[j])
        if self.max_gap_s is not None and tau > self.max_gap_s + 1e-9:
            return None
        if self.damping_s is None:
            g, h = tau, 0.5 * tau * tau
        else:
            d = self.damping_s
            g = d * (1.0 - math.exp(-tau / d))       # integral of exp(-s/d)
            h = d * (tau - g)                        # double integral of exp(-s/d)
        pr = s.pr_row
        if pr is not None and math.isfinite(pr[j, 0]):
            # the joint's own velocity first, handing over to the learned prior's estimate
            wb = 1.0 - math.exp(-tau / self.handover_s)
            return wb * pr[j] + (1.0 - wb) * (s.ex_qbase[j] + s.ex_qvel[j] * g)
        if s.px_on[j]:
            pe = self._pose_at(s, j, pos)
            if pe is not None:
                # the joint's own velocity first, handing over to the pose model
                wb = 1.0 - math.exp(-tau / self.handover_s)
                q0 = s.ex_qbase[j]
                if s.bt_on[j]:
                    # each motion scaled by how well it predicted this joint on the take so far
                    h = min(_BT_H, max(1, int(round(tau / s.bt_dt[j]))))
                    cv, cp, _, iv, ip = s.bt_w[j, h].tolist()
                    dv = s.ex_qvel[j] * g
                    if self.backtest == "blend":
                        # the hand-over's first part a blend of hold, velocity and pose model
                        return q0 + wb * cp * (pe - q0) + (1.0 - wb) * (iv * dv + ip * (pe - q0))
                    # each motion scaled by how well it predicted this joint on the take so far
                    return q0 + wb * cp * (pe - q0) + (1.0 - wb) * cv * dv
                return wb * pe + (1.0 - wb) * (q0 + s.ex_qvel[j] * g)
        mode = s.ex_mode[j]
        lz = s.lz_fit[j]
        if mode == 1 and lz is not None:
            self._bone_fit(s, j, *lz)
            s.lz_fit[j] = None
        if mode == 1:
            p = int(self._parents[j])
            if not math.isfinite(pos[p, 0]):
                return None
            step = s.ex_vel[j] * g
            if self.acceleration:
                step = step + s.ex_acc[j] * h
            u = _rotate(s.ex_base[j], step)
            pb = s.ex_pbase[j]
            if self.relative and math.isfinite(pb[0]):
                gp = int(self._parents[p])
                pd = pos[p] - pos[gp]
                pn = math.sqrt(float(pd @ pd))
                if math.isfinite(pn) and pn > 1e-9:
                    u = _rotate(u, _rotvecs_from(pb, (pd / pn)[None, :])[0])
            b = pos[p] + s.ex_len[j] * u
            if self._mixed:
                q = s.ex_qbase[j] + s.ex_qvel[j] * g
                wb = 1.0 - math.exp(-tau / self.handover_s)
                return wb * b + (1.0 - wb) * q
            return b
        step = s.ex_vel[j] * g + s.ex_acc[j] * h
        if s.ex_mode[j] == 2:
            return s.ex_base[j] + step
        return None
