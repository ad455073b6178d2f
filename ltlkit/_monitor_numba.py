"""numba-compiled batch walks of :mod:`ltlkit._monitor_kernel` (imports numba: imported only by
:func:`ltlkit._monitor_kernel.kernel`). See that module for what they compute."""
from __future__ import annotations

import numba
import numpy as np

__all__ = ["parallel", "serial"]


@numba.njit(cache=True, nogil=True)
def _walk(vals: np.ndarray, lens: np.ndarray, cols: np.ndarray, dst: np.ndarray,
          status: np.ndarray, end: np.ndarray, initial: int, b: int,
          out: np.ndarray) -> None:  # pragma: no cover - compiled
    """Trace ``b``: ``out[b] = (code, step, decided)``."""
    m = cols.shape[0]
    s = initial
    if status[s] != 0:
        out[b, 0] = status[s]
        out[b, 1] = 0
        out[b, 2] = 1
        return
    code = 0
    for t in range(lens[b]):
        code = 0
        for j in range(m):
            if vals[b, t, cols[j]]:
                code |= 1 << j
        s = dst[code, s]
        if status[s] != 0:
            out[b, 0] = status[s]
            out[b, 1] = t
            out[b, 2] = 1
            return
    out[b, 0] = end[code, s]
    out[b, 1] = lens[b] - 1
    out[b, 2] = 0


@numba.njit(cache=True, nogil=True)
def serial(vals: np.ndarray, lens: np.ndarray, cols: np.ndarray, dst: np.ndarray,
           status: np.ndarray, end: np.ndarray, initial: int,
           out: np.ndarray) -> None:  # pragma: no cover - compiled
    """Every trace of the batch, in order."""
    for b in range(vals.shape[0]):
        _walk(vals, lens, cols, dst, status, end, initial, b, out)


@numba.njit(cache=True, nogil=True, parallel=True)
def parallel(vals: np.ndarray, lens: np.ndarray, cols: np.ndarray, dst: np.ndarray,
             status: np.ndarray, end: np.ndarray, initial: int,
             out: np.ndarray) -> None:  # pragma: no cover - compiled
    """Every trace of the batch, over numba's threads."""
    for b in numba.prange(vals.shape[0]):
        _walk(vals, lens, cols, dst, status, end, initial, b, out)
