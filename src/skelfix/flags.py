"""The :class:`Flags` type: which samples are suspect, and why.

Detection (:mod:`skelfix.detect`) returns ``Flags``; masking (:func:`skelfix.detect.mask`) turns
chosen reasons into NaN gaps. Keeping them apart lets a user look before anything is deleted.
"""

from __future__ import annotations

from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray

from ._errors import DataError

__all__ = ["Flags", "REASONS", "Reason", "runs"]

Reason = Literal["missing", "low_confidence", "bone_length", "joint_limit", "collision",
                 "left_right_swap", "jump"]
REASONS: tuple[str, ...] = ("missing", "low_confidence", "bone_length", "joint_limit", "collision",
                            "left_right_swap", "jump")


def runs(mask: NDArray[np.bool_], /) -> list[tuple[int, int]]:
    """``[start, stop)`` spans of consecutive True values of a 1-D mask.

    >>> runs(np.array([0, 1, 1, 0, 1], bool))
    [(1, 3), (4, 5)]
    """
    m = np.asarray(mask, dtype=bool).reshape(-1)
    if m.size == 0:
        return []
    d = np.diff(np.concatenate(([0], m.view(np.int8), [0])))
    starts = np.flatnonzero(d == 1)
    stops = np.flatnonzero(d == -1)
    return [(int(a), int(b)) for a, b in zip(starts, stops, strict=True)]


@dataclass(frozen=True)
class Flags:
    """A boolean ``(n_frames, n_joints)`` mask per reason.

    Combine with ``|`` (reason by reason); ``flags.any()`` is the union over reasons.
    """

    masks: Mapping[str, NDArray[np.bool_]] = field(default_factory=dict)
    joints: tuple[str, ...] = ()
    shape: tuple[int, int] = (0, 0)
    details: Mapping[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        masks = {}
        for reason, m in self.masks.items():
            if reason not in REASONS:
                raise DataError(f"Unknown flag reason {reason!r}; use one of {REASONS}.")
            arr = np.array(m, dtype=bool, copy=True)
            if arr.shape != tuple(self.shape):
                raise DataError(
                    f"Flags mask for {reason!r} has shape {arr.shape}, expected {tuple(self.shape)}."
                )
            arr.setflags(write=False)
            masks[reason] = arr
        object.__setattr__(self, "masks", MappingProxyType(masks))
        object.__setattr__(self, "details", MappingProxyType(dict(self.details)))

    @classmethod
    def empty(cls, n_frames: int, joints: tuple[str, ...]) -> Flags:
        return cls({}, joints=tuple(joints), shape=(n_frames, len(joints)))

    @classmethod
    def single(cls, reason: str, mask: NDArray[np.bool_], joints: tuple[str, ...],
               details: Mapping[str, Any] | None = None) -> Flags:
        mask = np.asarray(mask, dtype=bool)
        return cls({reason: mask}, joints=tuple(joints), shape=mask.shape,
                   details={reason: details} if details else {})

    def __or__(self, other: Flags) -> Flags:
        if not isinstance(other, Flags):
            return NotImplemented
        if self.shape != other.shape and self.masks and other.masks:
            raise DataError(f"Cannot combine Flags of shapes {self.shape} and {other.shape}.")
        shape = self.shape if self.masks or not other.masks else other.shape
        out: dict[str, NDArray[np.bool_]] = dict(self.masks)
        for r, m in other.masks.items():
            out[r] = out[r] | m if r in out else m
        return Flags(out, joints=self.joints or other.joints, shape=shape,
                     details={**self.details, **other.details})

    def __getitem__(self, reason: str) -> NDArray[np.bool_]:
        if reason in self.masks:
            return self.masks[reason]
        if reason not in REASONS:
            raise KeyError(reason)
        return np.zeros(self.shape, dtype=bool)

    def __iter__(self) -> Iterator[str]:
        return iter(self.masks)

    def any(self, reasons: tuple[str, ...] | None = None) -> NDArray[np.bool_]:
        """Union of the masks of ``reasons`` (all when None)."""
        out = np.zeros(self.shape, dtype=bool)
        for r, m in self.masks.items():
            if reasons is None or r in reasons:
                out |= m
        return out

    def count(self) -> dict[str, int]:
        return {r: int(m.sum()) for r, m in self.masks.items()}

    def spans(self, reason: str | None = None) -> list[dict[str, Any]]:
        """Every flagged span: ``{"reason", "joint", "start", "stop"}`` (frames, stop exclusive)."""
        out = []
        for r, m in self.masks.items():
            if reason is not None and r != reason:
                continue
            for j in range(m.shape[1]):
                for a, b in runs(m[:, j]):
                    out.append({"reason": r, "joint": self.joints[j], "start": a, "stop": b})
        out.sort(key=lambda s: (s["reason"], s["start"], s["joint"]))
        return out

    def __repr__(self) -> str:
        return f"Flags(shape={self.shape}, counts={self.count()})"
