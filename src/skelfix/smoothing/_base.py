"""The contract every smoothing method follows.

A smoother is a parameter class like a fill method. It implements :meth:`SmoothMethod.smooth_run`
on one run of consecutive present samples of one joint (``(n, 3)`` values, ``(n,)`` times); the
driver :func:`skelfix.smoothing.smooth` splits every joint's trajectory at its NaN gaps, so no method
ever sees a NaN (scipy filters would spread it).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, fields
from typing import Any, ClassVar

import numpy as np
from numpy.typing import NDArray

__all__ = ["SmoothMethod"]


@dataclass(frozen=True, kw_only=True)
class SmoothMethod:
    name: ClassVar[str] = ""
    summary: ClassVar[str] = ""
    #: True if the output at frame i depends only on frames <= i (usable live)
    causal: ClassVar[bool] = False

    def __post_init__(self) -> None:
        self.validate()

    def validate(self) -> None:
        """Raise :class:`~skelfix.ParameterError` (via ``check_param``) for a bad parameter."""

    def get_params(self) -> dict[str, Any]:
        return asdict(self)

    @classmethod
    def param_names(cls) -> tuple[str, ...]:
        return tuple(f.name for f in fields(cls))

    def smooth_run(self, values: NDArray[np.float64], time: NDArray[np.float64], /) -> NDArray[np.float64]:
        """Smoothed ``(n, 3)`` values of one gap-free run (n >= 1)."""
        raise NotImplementedError
