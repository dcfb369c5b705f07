"""Joint rotations from joint positions: the shared core of the BVH and glTF exporters.

Conventions (documented for users in ``docs/visualisation.md``):

* **Export frame** (:mod:`skelfix.axes`). Right-handed, Y up, metres, the subject facing +Z and their
  left at +X (the BVH and glTF convention). Azure Kinect / Orbbec camera space (x right, y down,
  z forward) is turned 180 degrees about X; Kinect v2 / v1 camera space (x left of the sensor, y up,
  z forward) is turned 180 degrees about Y; any other skeleton is kept as it is (``axes="none"``).
* **Rest pose.** ``rest="tpose"``: spine, neck and head up (+Y), arms straight out sideways, legs
  straight down, feet and nose forward (+Z); joints the table does not know keep the direction they
  have in the first fully observed frame. ``rest="first"``: every bone points the way it does in the
  first fully observed frame. Bone lengths (the rest offsets) are the calibrated ones
  (:func:`skelfix.calibrate.bone_lengths`).
* **Rotations.** A joint with one child is turned by the smallest rotation that points its bone
  the right way relative to its parent (no twist about the bone: minimal-twist), unless tracker
  orientations are given, which then set the twist. A joint with several children (pelvis, chest,
  wrist with thumb, head) points its first child exactly and takes the twist about that bone that
  best aligns the other children (the hip line for the pelvis, the shoulder line for the chest, the
  thumb for the wrist). Without tracker orientations, half of such a joint's twist about its incoming
  bone (``twist_share``) is handed to the single-child joint above it (spine, elbow, wrist), as a
  spine or forearm twists along its length; no joint moves.
* **Missing joints.** Where a joint or its first child is NaN the joint's local rotation holds its
  last value (its first value before the first valid frame); a NaN root holds its last position.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import NDArray
from scipy.spatial.transform import Rotation

from ._errors import DataError, check_param
from .axes import Axes, export_axes
from .calibrate import bone_lengths
from .motion import Motion, observed_mask

__all__ = ["Kinematics", "Rest", "Unwrap", "solve", "solve_blocks", "swing"]

Rest = Literal["tpose", "first"]

@dataclass(frozen=True)
class Kinematics:
    """A skeleton animation: rest offsets, per-frame local rotations and translations.

    ``position(child) = position(parent) + R_global(parent) @ translation(child)`` with
    ``R_global(j) = R_global(parent(j)) @ local(j)``; in the rest pose every local rotation is the
    identity and every translation is ``offsets``.
    """

    joints: tuple[str, ...]
    parents: tuple[int, ...]
    order: tuple[int, ...]
    offsets: NDArray[np.float64]  # (n_joints, 3) rest offset from the parent (root: first position)
    root_position: NDArray[np.float64]  # (n_frames, 3)
    local: NDArray[np.float64]  # (n_frames, n_joints, 4) local rotations, scalar-last (x, y, z, w)
    translations: NDArray[np.float64] | None  # (n_frames, n_joints, 3) exact offsets, or None
    time: NDArray[np.float64]

    def forward(self) -> NDArray[np.float64]:
        """Joint positions ``(n_frames, n_joints, 3)`` by forward kinematics (for checks)."""
        n, j = self.local.shape[:2]
        out = np.zeros((n, j, 3))
        glob: list[Rotation | None] = [None] * j
        for k in self.order:
            p = self.parents[k]
            loc = Rotation.from_quat(self.local[:, k])
            if p < 0:
                out[:, k] = self.root_position
                glob[k] = loc
                continue
            t = self.translations[:, k] if self.translations is not None else self.offsets[k]
            gp = glob[p]
            assert gp is not None
            out[:, k] = out[:, p] + gp.apply(np.ascontiguousarray(np.broadcast_to(t, (n, 3))))
            glob[k] = gp * loc
        return out


def _tpose_dir(name: str) -> NDArray[np.float64] | None:
    n = name.upper().replace("_", "")
    side = 1.0 if "LEFT" in n else -1.0 if "RIGHT" in n else 0.0
    arm = ("CLAVICLE", "SHOULDER", "ELBOW", "WRIST", "HANDTIP", "HAND")
    if side and "THUMB" in n:
        v = np.array([side, 0.0, 1.0])
    elif side and any(k in n for k in arm):
        v = np.array([side, 0.0, 0.0])
    elif side and "HIP" in n:
        v = np.array([side, -0.25, 0.0])
    elif side and any(k in n for k in ("KNEE", "ANKLE")):
        v = np.array([0.0, -1.0, 0.0])
    elif side and "FOOT" in n:
        v = np.array([0.0, -0.3, 1.0])
    elif side and "EAR" in n:
        v = np.array([side, 0.0, 0.0])
    elif side and "EYE" in n:
        v = np.array([0.35 * side, 0.25, 1.0])
    elif "NOSE" in n:
        v = np.array([0.0, 0.3, 1.0])
    elif side == 0 and any(k in n for k in ("SPINE", "NECK", "HEAD", "CHEST", "NAVEL")):
        v = np.array([0.0, 1.0, 0.0])
    else:
        return None
    return v / np.linalg.norm(v)


def _unit(v: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.bool_]]:
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    ok = np.isfinite(n[..., 0]) & (n[..., 0] > 1e-9)
    with np.errstate(invalid="ignore", divide="ignore"):
        u = np.where(ok[..., None], v / np.where(n > 0, n, 1.0), 0.0)
    return u, ok


def swing(a: NDArray[np.float64], b: NDArray[np.float64]) -> Rotation:
    """Smallest rotations taking unit vectors ``a`` to ``b`` (rows); identity where either is zero."""
    a = np.broadcast_to(a, b.shape)
    zero = (np.linalg.norm(a, axis=1) < 1e-12) | (np.linalg.norm(b, axis=1) < 1e-12)
    if zero.any():
        a = np.where(zero[:, None], np.array([0.0, 1.0, 0.0]), a)
        b = np.where(zero[:, None], np.array([0.0, 1.0, 0.0]), b)
    axis = np.cross(a, b)
    s = np.linalg.norm(axis, axis=1)
    c = np.einsum("ij,ij->i", a, b)
    ang = np.arctan2(s, c)
    # antiparallel: any axis perpendicular to a
    perp = np.cross(a, np.array([1.0, 0.0, 0.0]))
    bad = np.linalg.norm(perp, axis=1) < 1e-6
    perp[bad] = np.cross(a[bad], np.array([0.0, 1.0, 0.0]))
    small = s < 1e-12
    axis[small] = perp[small]
    axis /= np.linalg.norm(axis, axis=1, keepdims=True)
    return Rotation.from_rotvec(axis * ang[:, None])


def _hold(values: NDArray[np.float64], ok: NDArray[np.bool_], default: NDArray[np.float64],
          prev: NDArray[np.float64] | None = None) -> NDArray[np.float64]:
    """Forward-fill rows where ``ok`` is False with the last ok row (the first ok row before it).

    ``prev``: the held value at the end of the frames before these (a later block of a take);
    rows before the first ok row then take it.
    """
    out = np.array(values, copy=True)
    if not ok.any():
        out[:] = default if prev is None else prev
        return out
    idx = np.where(ok, np.arange(len(ok)), -1)
    idx = np.maximum.accumulate(idx)
    if prev is None:
        idx[idx < 0] = int(np.argmax(ok))
        return out[idx]
    held = out[np.maximum(idx, 0)]
    held[idx < 0] = prev
    return held


class _Carry:
    """What one block of frames hands the next so that blockwise results equal whole-take ones:
    the last held value of each :func:`_hold`, the last input row and sign parity of each
    :func:`_continuous_from`, and the state of each :class:`Unwrap`, keyed by use."""

    def __init__(self) -> None:
        self.held: dict[object, NDArray[np.float64]] = {}
        self.cont: dict[object, tuple[NDArray[np.float64], int]] = {}
        self.unwrap: dict[object, Unwrap] = {}

    def hold(self, key: object, values: NDArray[np.float64], ok: NDArray[np.bool_],
             default: NDArray[np.float64]) -> NDArray[np.float64]:
        prev = self.held.get(key)
        out = _hold(values, ok, default, prev)
        if prev is not None or ok.any():
            self.held[key] = np.array(out[-1], copy=True)
        return out

    def continuous(self, key: object, q: NDArray[np.float64]) -> NDArray[np.float64]:
        out, state = _continuous_from(q, self.cont.get(key))
        self.cont[key] = state
        return out


class Unwrap:
    """``np.unwrap(p, period=period, axis=0)`` over consecutive blocks of a series: each call takes
    the next rows and returns them unwrapped exactly as one call on the whole series would."""

    def __init__(self, period: float = 2 * np.pi) -> None:
        self.period = float(period)
        self.last: NDArray[np.float64] | None = None   # the last input row
        self.total: NDArray[np.float64] | None = None  # the running sum of the corrections

    def __call__(self, p: NDArray[np.float64]) -> NDArray[np.float64]:
        p = np.asarray(p, dtype=np.float64)
        if len(p) == 0:
            return np.array(p, copy=True)
        first = self.last is None
        dd = np.diff(p if first else np.concatenate([self.last[None], p]), axis=0)  # type: ignore[index]
        # numpy's own steps (numpy.unwrap, floating point, discont = period / 2)
        high = self.period / 2
        ddmod = np.mod(dd + high, self.period) - high
        np.copyto(ddmod, high, where=(ddmod == -high) & (dd > 0))
        ph_correct = ddmod - dd
        np.copyto(ph_correct, 0, where=abs(dd) < high)
        up = np.array(p, copy=True)
        if first:
            cum = ph_correct.cumsum(axis=0)
            up[1:] = p[1:] + cum
        else:
            cum = np.concatenate([self.total[None], ph_correct]).cumsum(axis=0)[1:]  # type: ignore[index]
            up = p + cum
        self.last = np.array(p[-1], copy=True)
        if len(cum):
            self.total = np.array(cum[-1], copy=True)
        elif self.total is None:
            self.total = np.zeros(p.shape[1:])
        return up


def solve(
    motion: Motion,
    /,
    *,
    axes: Axes = "auto",
    rest: Rest = "tpose",
    lengths: Literal["calibrated", "exact"] = "calibrated",
    orientations: NDArray[np.float64] | None = None,
    twist_share: float = 0.5,
) -> Kinematics:
    """Derive rest offsets and per-frame joint rotations from a motion's joint positions.

    Parameters
    ----------
    motion
        The motion (NaN joints allowed; see the module notes).
    axes
        Camera-space convention of the input; ``"auto"`` picks it from the skeleton.
    rest
        ``"tpose"`` or ``"first"`` (see the module notes).
    lengths
        ``"calibrated"``: rotations only, bones at their calibrated lengths (standard BVH; joint
        positions then differ from the input by the tracker's bone-length jitter).
        ``"exact"``: also per-frame translations, so forward kinematics gives back the input
        positions exactly (to rounding).
    orientations
        Tracker joint orientations ``(n_frames, n_joints, 4)`` as ``w, x, y, z`` in camera space
        (Azure Kinect), used for the twist of single-child joints; NaN or zero rows are ignored.
    twist_share
        Without orientations, the share of a branching joint's twist (chest, wrist or hand: the
        joints whose twist the shoulder line or the thumb define) handed down to the single-child
        joint above it (spine, elbow or wrist), as a spine or forearm twists along its length.
        0 keeps all the twist at the branching joint. Joint positions do not change.

    Returns
    -------
    Kinematics

    See Also
    --------
    solve_blocks : the same, a block of frames at a time (long takes).
    """
    plan = _Plan(motion, axes, rest, lengths, orientations, twist_share)
    return plan.frames(0, motion.n_frames, _Carry())


def solve_blocks(
    motion: Motion,
    /,
    *,
    block: int = 4096,
    axes: Axes = "auto",
    rest: Rest = "tpose",
    lengths: Literal["calibrated", "exact"] = "calibrated",
    orientations: NDArray[np.float64] | None = None,
    twist_share: float = 0.5,
) -> Iterator[Kinematics]:
    """:func:`solve`, a block of frames at a time: yields the frames ``a:b`` of ``solve(motion)``
    (same offsets, the same values bit for bit) for consecutive blocks covering the take.

    Memory stays in proportion to ``block`` frames (plus a few booleans per sample): the BVH
    writer streams an hour-long take this way. Rotations of a joint that has no valid frame yet
    hold its first valid value, so the first block reaches past the last joint's first valid
    frame (rounded up to whole blocks); with ``orientations`` the whole take is one block.
    Parameters as :func:`solve`; the checks run before the first block is yielded.
    """
    check_param("solve_blocks", "block", block, isinstance(block, int) and block >= 1, "an int >= 1")
    plan = _Plan(motion, axes, rest, lengths, orientations, twist_share)
    return plan.blocks(block)


class _Plan:
    """The part of :func:`solve` that needs the whole take (checks, reference frame, rest offsets,
    where each hold starts), and :meth:`frames`, the rotations of a block of frames."""

    def __init__(self, motion: Motion, axes: Axes, rest: Rest, lengths: Literal["calibrated", "exact"],
                 orientations: NDArray[np.float64] | None, twist_share: float) -> None:
        check_param("export", "rest", rest, rest in ("tpose", "first"), "'tpose' or 'first'")
        check_param("export", "lengths", lengths, lengths in ("calibrated", "exact"),
                    "'calibrated' or 'exact'")
        sk = motion.skeleton
        n, nj = motion.n_frames, motion.n_joints
        if n == 0:
            raise DataError("Cannot export a motion with no frames.")
        if sum(p < 0 for p in sk.parents) != 1:
            raise DataError(
                f"Export needs a skeleton with exactly one root joint; {sk.name!r} has "
                f"{sum(p < 0 for p in sk.parents)}. Give the joints a hierarchy (Skeleton parents)."
            )
        self.motion, self.sk, self.lengths = motion, sk, lengths
        self.m_axes = export_axes(motion, axes)
        # per sample: valid, and per joint with children the frames its first bone is usable at
        # (where each hold starts); block by block, no take-sized float arrays
        self.valid = np.zeros((n, nj), dtype=bool)
        starts = [0]
        step = 1 << 14
        first_ok = np.full(nj, n)
        pairs = [(c, p) for c, p in enumerate(sk.parents) if p >= 0] if lengths == "exact" else []
        first_pair = np.full(nj, n)
        for a in range(0, n, step):
            pos = self._pos(a, min(n, a + step))
            val = ~np.isnan(pos[..., 0])
            self.valid[a:a + len(pos)] = val
            for j in sk.order:
                kids = sk.children[j]
                if kids and first_ok[j] == n:
                    _, ok = _unit(pos[:, kids[0]] - pos[:, j])
                    ok &= val[:, j] & val[:, kids[0]]
                    if ok.any():
                        first_ok[j] = a + int(np.argmax(ok))
            for c, p in pairs:
                both = val[:, c] & val[:, p]
                if first_pair[c] == n and both.any():
                    first_pair[c] = a + int(np.argmax(both))
        root = sk.order[0]
        vroot = self.valid[:, root]
        starts += [int(f) for f in first_ok if f < n] + [int(f) for f in first_pair if f < n]
        if vroot.any():
            starts.append(int(np.argmax(vroot)))
        #: frames the first block must reach past (every hold's first value is then inside it)
        self.first_needed = max(starts) + 1

        # reference frame: the first frame with every joint present (else the most complete one)
        counts = self.valid.sum(axis=1)
        ref = int(np.argmax(counts))
        full = np.flatnonzero(counts == nj)
        if full.size:
            ref = int(full[0])
        self.ref = ref
        pos_ref = self._pos(ref, ref + 1)[0]

        lens = bone_lengths(motion)
        lens_all = bone_lengths(motion, observed_only=False)
        lens = np.where(np.isfinite(lens), lens, lens_all)
        rest_dir = np.zeros((nj, 3))
        offsets = np.zeros((nj, 3))
        for c, p in enumerate(sk.parents):
            if p < 0:
                continue
            d_ref, ok1 = _unit(pos_ref[c] - pos_ref[p])
            table = _tpose_dir(sk.joints[c]) if rest == "tpose" else None
            if table is not None:
                d = table
            elif ok1:
                d = d_ref
            else:
                d = np.array([0.0, 1.0, 0.0])
            rest_dir[c] = d
            length = lens[c] if np.isfinite(lens[c]) else 0.0
            offsets[c] = d * length
        if rest == "tpose":
            _rigid_clusters(sk.children, pos_ref, self.valid[ref], rest_dir, sk.joints)
            for c, p in enumerate(sk.parents):
                if p >= 0:
                    offsets[c] = rest_dir[c] * (lens[c] if np.isfinite(lens[c]) else 0.0)
        # the root's first held position (that of _hold at frame 0)
        if vroot.any():
            r0 = int(np.argmax(vroot))
            offsets[root] = self._pos(r0, r0 + 1)[0, root]
        else:
            offsets[root] = np.zeros(3)
        self.rest_dir, self.offsets = rest_dir, offsets

        self.quat_in = None
        if orientations is not None:
            q = np.asarray(orientations, dtype=np.float64)
            if q.shape != (n, nj, 4):
                raise DataError(
                    f"orientations must have shape (n_frames, n_joints, 4) = {(n, nj, 4)}; got {q.shape}. "
                    "Read them with skelfix.io.azure_csv.read_orientations for the same recording."
                )
            self.quat_in = q
            self.first_needed = n  # the tracker's reference orientation: the whole take at once
        check_param("export", "twist_share", twist_share,
                    isinstance(twist_share, int | float) and 0.0 <= twist_share <= 1.0, "a float in [0, 1]")
        self.twist_share = float(twist_share)

    def _pos(self, a: int, b: int) -> NDArray[np.float64]:
        # the axes are signed permutations: any block of frames gives the whole take's values
        return np.asarray(self.motion.positions[a:b]) @ self.m_axes.T

    def blocks(self, block: int) -> Iterator[Kinematics]:
        n = self.motion.n_frames
        first = -(-self.first_needed // block) * block
        carry = _Carry()
        a = 0
        while a < n:
            b = min(n, first if a == 0 else a + block)
            yield self.frames(a, b, carry)
            a = b

    def frames(self, a: int, b: int, carry: _Carry) -> Kinematics:
        """The frames ``a:b`` of the take's kinematics; blocks must come in order with one ``carry``
        and the first must reach past :attr:`first_needed`."""
        sk, rest_dir, offsets = self.sk, self.rest_dir, self.offsets
        n, nj = b - a, self.motion.n_joints
        pos = self._pos(a, b)
        valid = self.valid[a:b]
        root = sk.order[0]
        root_pos = carry.hold("root", pos[:, root], valid[:, root], np.zeros(3))
        quat_in = None if self.quat_in is None else self.quat_in[a:b]

        local = np.zeros((n, nj, 4))
        local[..., 3] = 1.0
        glob: list[Rotation | None] = [None] * nj
        ident = Rotation.identity(n)
        for j in sk.order:
            p = sk.parents[j]
            base = ident if p < 0 else glob[p]
            assert base is not None
            kids = sk.children[j]
            if not kids:
                glob[j] = base
                continue
            c0 = kids[0]
            v, ok = _unit(pos[:, c0] - pos[:, j])
            ok &= valid[:, j] & valid[:, c0]
            d_now = base.apply(np.tile(rest_dir[c0], (n, 1)))
            v_safe = np.where(ok[:, None], v, d_now)
            if len(kids) == 1 and quat_in is not None:
                target = _orientation_target(quat_in[:, j], self.m_axes, self.ref, base, rest_dir[c0], v_safe)
                start = target
            else:
                start = base
            sw = swing(start.apply(np.tile(rest_dir[c0], (n, 1))), v_safe)
            rot = sw * start
            if len(kids) > 1:
                num = np.zeros(n)
                den = np.zeros(n)
                for k in kids[1:]:
                    av = rot.apply(np.tile(rest_dir[k], (n, 1)))
                    bv, okk = _unit(pos[:, k] - pos[:, j])
                    okk &= ok & valid[:, k]
                    a_p = av - np.einsum("ij,ij->i", av, v_safe)[:, None] * v_safe
                    b_p = bv - np.einsum("ij,ij->i", bv, v_safe)[:, None] * v_safe
                    num += np.where(okk, np.einsum("ij,ij->i", np.cross(a_p, b_p), v_safe), 0.0)
                    den += np.where(okk, np.einsum("ij,ij->i", a_p, b_p), 0.0)
                theta = np.arctan2(num, den)
                rot = Rotation.from_rotvec(v_safe * theta[:, None]) * rot
            loc = (base.inv() * rot).as_quat()
            # keep quaternions in one hemisphere over time (no sign flips between frames)
            loc = carry.hold(("local", j), loc, ok, np.array([0.0, 0.0, 0.0, 1.0]))
            loc = carry.continuous(("local", j), loc)
            local[:, j] = loc
            glob[j] = base * Rotation.from_quat(loc)

        if quat_in is None and self.twist_share > 0:
            _share_twist(local, sk.children, rest_dir, self.twist_share, carry)
            if self.lengths == "exact":
                for j in sk.order:
                    p = sk.parents[j]
                    base = ident if p < 0 else glob[p]
                    assert base is not None
                    glob[j] = base * Rotation.from_quat(local[:, j])

        translations = None
        if self.lengths == "exact":
            translations = np.broadcast_to(offsets, (n, nj, 3)).copy()
            for c, p in enumerate(sk.parents):
                if p < 0:
                    translations[:, c] = root_pos
                    continue
                gp = glob[p]
                assert gp is not None
                t = gp.inv().apply(np.nan_to_num(pos[:, c] - pos[:, p]))
                okc = valid[:, c] & valid[:, p]
                translations[:, c] = carry.hold(("translation", c), t, okc, offsets[c])
        return Kinematics(
            joints=sk.joints,
            parents=sk.parents,
            order=sk.order,
            offsets=offsets,
            root_position=root_pos,
            local=local,
            translations=translations,
            time=np.asarray(self.motion.time[a:b], dtype=np.float64),
        )


def _rigid_clusters(children: tuple[tuple[int, ...], ...], ref_pos: NDArray[np.float64],
                    ref_ok: NDArray[np.bool_], rest_dir: NDArray[np.float64],
                    joints: tuple[str, ...]) -> None:
    """Give the extra children of a multi-child joint the shape they have in the reference frame.

    The first child keeps its table direction; the cluster is turned about it so that the other
    children come as close as possible to their table directions (in place on ``rest_dir``).
    """
    for j, kids in enumerate(children):
        if len(kids) < 2 or not ref_ok[j] or not all(ref_ok[k] for k in kids):
            continue
        ref = np.array([ref_pos[k] - ref_pos[j] for k in kids])
        norms = np.linalg.norm(ref, axis=1)
        if norms[0] < 1e-9:  # the first child sits on the joint: no shape to keep
            continue
        ref /= np.maximum(norms, 1e-12)[:, None]
        prim = rest_dir[kids[0]]
        sw = swing(ref[:1], prim[None, :])
        moved = sw.apply(ref)
        num = den = 0.0
        for i, k in enumerate(kids[1:], start=1):
            want = _tpose_dir(joints[k])
            if want is None:
                continue
            a = moved[i] - (moved[i] @ prim) * prim
            b = want - (want @ prim) * prim
            num += float(np.cross(a, b) @ prim)
            den += float(a @ b)
        turn = Rotation.from_rotvec(prim * np.arctan2(num, den)) if (num or den) else Rotation.identity()
        final = turn.apply(moved)
        for i, k in enumerate(kids[1:], start=1):
            if norms[i] >= 1e-9:  # a child on the joint keeps its table direction
                rest_dir[k] = final[i]


def _share_twist(local: NDArray[np.float64], children: tuple[tuple[int, ...], ...],
                 rest_dir: NDArray[np.float64], share: float, carry: _Carry | None = None) -> None:
    """Move ``share`` of each branching joint's twist to its single-child parent (in place).

    For a joint ``j`` with one child ``c`` that has several children, the twist of ``c``'s local
    rotation about the bone ``j -> c`` is split: ``j`` turns by ``share`` of it about that bone,
    ``c`` by the rest. The bone ``j -> c`` lies on that axis, so no joint moves. ``carry``: the
    state of the blocks before (see :func:`solve_blocks`).
    """
    carry = _Carry() if carry is None else carry
    for j, kids in enumerate(children):
        if len(kids) != 1 or len(children[kids[0]]) < 2:
            continue
        c = kids[0]
        axis = rest_dir[c]
        q = local[:, c]
        unwrap = carry.unwrap.setdefault(("twist", j), Unwrap())
        theta = unwrap(2.0 * np.arctan2(q[:, :3] @ axis, q[:, 3]))
        move = Rotation.from_rotvec(np.outer(theta * share, axis))
        local[:, j] = carry.continuous(("twist", j), (Rotation.from_quat(local[:, j]) * move).as_quat())
        local[:, c] = carry.continuous(("twist", c), (move.inv() * Rotation.from_quat(q)).as_quat())


def _continuous_from(q: NDArray[np.float64], state: tuple[NDArray[np.float64], int] | None
                     ) -> tuple[NDArray[np.float64], tuple[NDArray[np.float64], int]]:
    """Quaternion rows with signs flipped so consecutive rows never point apart; ``state`` (the
    last input row before these and the sign parity there) continues a series across blocks."""
    q = np.array(q, copy=True)
    if state is None:
        if len(q) < 2:
            return q, (np.array(q[-1], copy=True), 0) if len(q) else (np.zeros(4), 0)
        dots = np.einsum("ij,ij->i", q[1:], q[:-1])
        flips = np.concatenate([[False], dots < 0])
        parity = np.cumsum(flips)
    else:
        if len(q) == 0:
            return q, state
        prev, par = state
        qq = np.concatenate([prev[None], q])
        dots = np.einsum("ij,ij->i", qq[1:], qq[:-1])
        parity = np.cumsum(dots < 0) + par
    sign = np.where(parity % 2 == 1, -1.0, 1.0)
    return q * sign[:, None], (np.array(q[-1], copy=True), int(parity[-1] % 2))


def _orientation_target(q_wxyz: NDArray[np.float64], m_axes: NDArray[np.float64], ref: int,
                        base: Rotation, rest_dir: NDArray[np.float64],
                        v: NDArray[np.float64]) -> Rotation:
    """Global orientations that follow the tracker's joint orientation since the reference frame."""
    good = np.isfinite(q_wxyz).all(axis=1) & (np.linalg.norm(np.nan_to_num(q_wxyz), axis=1) > 1e-6)
    if not good[ref]:
        if not good.any():
            return base
        ref = int(np.argmax(good))
    qx = np.where(good[:, None], q_wxyz[:, [1, 2, 3, 0]], np.array([0.0, 0.0, 0.0, 1.0]))
    trk = Rotation.from_quat(qx)
    conj = Rotation.from_matrix(m_axes)
    trk = conj * trk * conj.inv()  # the same rotations expressed in the export frame
    # our minimal-twist orientation at the reference frame
    b_ref = base[ref]
    r_ref = swing(b_ref.apply(rest_dir)[None, :], v[ref][None, :]) * b_ref
    target = trk * trk[ref].inv() * r_ref
    # where the tracker gives nothing, fall back to the minimal-twist orientation
    fallback = base
    tq = np.where(good[:, None], target.as_quat(), fallback.as_quat())
    return Rotation.from_quat(tq)


def observed_fraction(motion: Motion) -> float:
    """Share of observed samples (used in export metadata)."""
    ok = observed_mask(motion)
    return float(ok.mean()) if ok.size else 0.0
