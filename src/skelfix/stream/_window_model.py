"""A fill method as the live extrapolation model: the buffered past mirrored about the newest frame.

``Compensator(model="prior")`` asks a registered fill method (the learned motion prior,
``skelfix.filling.prior``) where a lost joint is in the frame being emitted, with no future frame
to close the gap. The method is used only through the public fill contract
(``fill_array(positions, time, fillable=, skeleton=)``), so any implementation registered under
that name works (the per-frame pose prior of today or a temporal one): the buffered frames up to
the emitted one are followed by the same frames in reverse order (time mirrored about the emitted
frame), which closes the gap with the joint's last observed sample on both sides, and the method's
fill of the emitted frame (the middle of the mirrored gap) is the estimate. For a per-frame prior
this is its conditional estimate given the joints seen in that frame plus its miss at the joint's
last observed sample (the fill meets the gap's edges); a temporal model sees a motion that turns
back at the emitted frame, whose past half is the real one.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..skeleton import Skeleton

__all__ = ["mirrored_fill_row"]


def mirrored_fill_row(method: Any, pos: NDArray[np.float64], time: NDArray[np.float64],
                      joints: NDArray[np.bool_], skeleton: Skeleton) -> NDArray[np.float64]:
    """The fill ``method``'s estimate of ``joints`` in the last frame of the window ``pos``.

    ``pos`` ``(W, J, 3)`` holds the buffered frames up to the emitted one (NaN = not observed),
    ``time`` ``(W,)`` their times; ``joints`` ``(J,)`` the lost joints wanted (missing in the last
    frame, or returning in it: its sample there is not used). Returns ``(J, 3)``, NaN where the
    method gives nothing (a gap that started before the window, a method that declines).
    """
    nj = pos.shape[1]
    out = np.full((nj, 3), np.nan)
    w = pos.shape[0]
    if w < 2 or not joints.any():
        return out
    pos = pos.copy()
    pos[-1, joints] = np.nan         # a joint that returns in this frame: the estimate without it
    pm = np.concatenate((pos, pos[-2::-1]))
    tm = np.concatenate((time, 2.0 * time[-1] - time[-2::-1]))
    miss = np.isnan(pm[..., 0])
    # the gap through the last frame of each wanted joint, closed by the mirror
    known_before = ~miss[: w - 1]
    has = known_before.any(axis=0) & joints
    if not has.any():
        return out
    last_obs = w - 2 - np.argmax(known_before[::-1], axis=0)          # last observed row < w - 1
    fillable = np.zeros_like(miss)
    for j in np.flatnonzero(has).tolist():
        a = int(last_obs[j]) + 1
        fillable[a: 2 * w - 1 - a, j] = True
    est = np.asarray(method.fill_array(pm.copy(), tm, fillable=fillable, skeleton=skeleton),
                     dtype=np.float64)
    row = est[w - 1]
    ok = has & np.isfinite(row).all(axis=1)
    out[ok] = row[ok]
    return out
