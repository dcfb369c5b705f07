"""The :class:`Skeleton` type: joint names and the hierarchy that connects them.

A skeleton is plain data. Tracker-specific skeletons live in :mod:`skelfix.skeletons`, one module per
tracker; generic ones (a BVH file's hierarchy, a C3D marker set) are built with :meth:`Skeleton.generic`.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from functools import cached_property
from types import MappingProxyType

from ._errors import DataError

__all__ = ["Skeleton"]


def _frozen_map(m: Mapping | None) -> Mapping:
    return MappingProxyType(dict(m or {}))


@dataclass(frozen=True, eq=False)
class Skeleton:
    """Joint names and hierarchy of one tracker's body model.

    Parameters
    ----------
    name
        Identifier, e.g. ``"azure_kinect"``; ``get(name)`` in :mod:`skelfix.skeletons` returns it.
    joints
        Joint names in the tracker's own order (the order of the position arrays).
    parents
        Index of each joint's parent, ``-1`` for a root. Several roots are allowed (a marker set
        has no hierarchy: every marker is its own root).
    symmetric_pairs
        ``(left, right)`` joint-index pairs.
    angle_limits
        Per joint name, ``(min_deg, max_deg)`` of the angle between the joint's incoming and
        outgoing bone (180 = straight), the range of motion the body allows. Documented with
        sources in ``docs/joint_limits.md``.
    segment_radii_m
        Per child joint name, the radius in metres of the capsule around the bone that ends at
        that joint (for self-collision checks), for an adult of average build.
    aliases
        Other spellings of joint names (``{"SPINE_NAVAL": "SPINE_NAVEL"}``), used by readers.
    source
        The SDK document the definition follows.
    """

    name: str
    joints: tuple[str, ...]
    parents: tuple[int, ...]
    symmetric_pairs: tuple[tuple[int, int], ...] = ()
    angle_limits: Mapping[str, tuple[float, float]] = field(default_factory=dict)
    segment_radii_m: Mapping[str, float] = field(default_factory=dict)
    aliases: Mapping[str, str] = field(default_factory=dict)
    source: str = ""

    def __post_init__(self) -> None:
        joints = tuple(str(j) for j in self.joints)
        parents = tuple(int(p) for p in self.parents)
        object.__setattr__(self, "joints", joints)
        object.__setattr__(self, "parents", parents)
        object.__setattr__(
            self, "symmetric_pairs", tuple((int(a), int(b)) for a, b in self.symmetric_pairs)
        )
        object.__setattr__(self, "angle_limits", _frozen_map(self.angle_limits))
        object.__setattr__(self, "segment_radii_m", _frozen_map(self.segment_radii_m))
        object.__setattr__(self, "aliases", _frozen_map(self.aliases))
        n = len(joints)
        if n == 0:
            raise DataError(f"Skeleton {self.name!r} has no joints; give at least one joint name.")
        if len(parents) != n:
            raise DataError(
                f"Skeleton {self.name!r} has {n} joints but {len(parents)} parents; "
                "give exactly one parent index (-1 for a root) per joint."
            )
        if len(set(joints)) != n:
            dup = sorted({j for j in joints if joints.count(j) > 1})
            raise DataError(f"Skeleton {self.name!r} repeats joint names {dup}; names must be unique.")
        for i, p in enumerate(parents):
            if p < -1 or p >= n or p == i:
                raise DataError(
                    f"Skeleton {self.name!r}: joint {joints[i]!r} has parent index {p}; "
                    f"it must be -1 (root) or another joint's index in 0..{n - 1}."
                )
        # cycle check: walking up from any joint must reach a root within n steps
        for i in range(n):
            j, steps = i, 0
            while j != -1:
                j = parents[j]
                steps += 1
                if steps > n:
                    raise DataError(
                        f"Skeleton {self.name!r}: the parents of {joints[i]!r} form a cycle; "
                        "every chain of parents must end at a root (-1)."
                    )
        for a, b in self.symmetric_pairs:
            if not (0 <= a < n and 0 <= b < n) or a == b:
                raise DataError(
                    f"Skeleton {self.name!r}: symmetric pair ({a}, {b}) is not two distinct joint indices."
                )
        for key in (*self.angle_limits, *self.segment_radii_m):
            if key not in joints:
                raise DataError(
                    f"Skeleton {self.name!r}: limits or radii name an unknown joint {key!r}."
                )

    # -- derived, read-only views ------------------------------------------------------------
    @property
    def n_joints(self) -> int:
        return len(self.joints)

    @cached_property
    def bones(self) -> tuple[tuple[int, int], ...]:
        """``(parent, child)`` index pairs, one per non-root joint, in joint order."""
        return tuple((p, c) for c, p in enumerate(self.parents) if p >= 0)

    @cached_property
    def order(self) -> tuple[int, ...]:
        """Joint indices ordered so that every parent comes before its children (roots first)."""
        children = self.children
        out: list[int] = []
        stack = [i for i, p in enumerate(self.parents) if p == -1][::-1]
        while stack:
            j = stack.pop()
            out.append(j)
            stack.extend(children[j][::-1])
        return tuple(out)

    @cached_property
    def children(self) -> tuple[tuple[int, ...], ...]:
        kids: list[list[int]] = [[] for _ in self.joints]
        for c, p in enumerate(self.parents):
            if p >= 0:
                kids[p].append(c)
        return tuple(tuple(k) for k in kids)

    @cached_property
    def _index(self) -> Mapping[str, int]:
        idx = {j: i for i, j in enumerate(self.joints)}
        for alias, real in self.aliases.items():
            if real in idx:
                idx.setdefault(alias, idx[real])
        return MappingProxyType(idx)

    def index(self, joint: str | int) -> int:
        """Index of a joint given by name (or alias, case-insensitive fallback) or index."""
        if isinstance(joint, int):
            if not 0 <= joint < self.n_joints:
                raise DataError(
                    f"Joint index {joint} is out of range for skeleton {self.name!r} "
                    f"(0..{self.n_joints - 1})."
                )
            return joint
        if joint in self._index:
            return self._index[joint]
        low = {k.lower(): v for k, v in self._index.items()}
        if joint.lower() in low:
            return low[joint.lower()]
        raise DataError(
            f"Skeleton {self.name!r} has no joint {joint!r}; its joints are: {', '.join(self.joints)}."
        )

    def descendants(self, joint: str | int) -> tuple[int, ...]:
        """All joints below ``joint`` in the hierarchy (not including it)."""
        root = self.index(joint)
        out: list[int] = []
        stack = list(self.children[root])
        while stack:
            j = stack.pop()
            out.append(j)
            stack.extend(self.children[j])
        return tuple(sorted(out))

    def mirror(self) -> tuple[int, ...]:
        """For each joint, the index of its left/right counterpart (itself if it has none)."""
        m = list(range(self.n_joints))
        for a, b in self.symmetric_pairs:
            m[a], m[b] = b, a
        return tuple(m)

    @classmethod
    def generic(cls, name: str, joints: Sequence[str], parents: Sequence[int] | None = None) -> Skeleton:
        """A skeleton with no tracker tables, e.g. a BVH hierarchy or a marker set (no parents)."""
        if parents is None:
            parents = [-1] * len(joints)
        pairs = _guess_pairs(list(joints))
        return cls(name=name, joints=tuple(joints), parents=tuple(parents), symmetric_pairs=pairs)

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Skeleton):
            return NotImplemented
        return (self.name, self.joints, self.parents) == (other.name, other.joints, other.parents)

    def __hash__(self) -> int:
        return hash((self.name, self.joints, self.parents))

    def __repr__(self) -> str:
        return f"Skeleton(name={self.name!r}, n_joints={self.n_joints})"


def _guess_pairs(joints: list[str]) -> tuple[tuple[int, int], ...]:
    """Left/right pairs by name (``LeftArm``/``RightArm``, ``lShldr``/``rShldr``, ``LKNE``/``RKNE``)."""
    idx = {j: i for i, j in enumerate(joints)}
    pairs = []
    swaps = [("Left", "Right"), ("left", "right"), ("LEFT", "RIGHT"), ("_L", "_R"), ("L_", "R_")]
    for j, i in idx.items():
        cand = None
        for a, b in swaps:
            if a in j:
                cand = j.replace(a, b, 1)
                break
        if cand is None and len(j) > 1 and j[0] in "lL" and (j[1].isupper() or j[0] == "L"):
            cand = ("r" if j[0] == "l" else "R") + j[1:]
        if cand and cand in idx and cand != j:
            pairs.append((i, idx[cand]))
    return tuple(pairs)
