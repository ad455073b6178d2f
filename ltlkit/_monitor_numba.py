"""numba-compiled batch walks of :mod:`ltlkit._monitor_kernel` (imports numba: imported only by
:func:`ltlkit._monitor_kernel.kernel`). See that module for what they compute."""
from __future__ import annotations

from typing import Any

import numba
import numpy as np

__all__ = ["parallel", "serial", "words_parallel", "words_serial"]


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


@numba.njit(cache=True, nogil=True)
def _walk_words(words: np.ndarray, lens: np.ndarray, dst: np.ndarray, status: np.ndarray,
                end: np.ndarray, initial: int, magic: Any, shift: Any, mask: Any, b: int,
                out: np.ndarray) -> None:  # pragma: no cover - compiled
    """:func:`_walk` over letters read as one word of k bool bytes each (k = 1, 2, 4): the
    letter code (bit j = column j) is ``(word * magic) >> shift & mask``, and ``dst``, ``end``
    are indexed by it (all the monitor's columns)."""
    s = initial
    if status[s] != 0:
        out[b, 0] = status[s]
        out[b, 1] = 0
        out[b, 2] = 1
        return
    code = 0
    for t in range(lens[b]):
        code = np.int64(((words[b, t] * magic) >> shift) & mask)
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
def words_serial(words: np.ndarray, lens: np.ndarray, dst: np.ndarray, status: np.ndarray,
                 end: np.ndarray, initial: int, magic: Any, shift: Any, mask: Any,
                 out: np.ndarray) -> None:  # pragma: no cover - compiled
    """Every trace of the batch, in order, a word per letter."""
    for b in range(words.shape[0]):
        _walk_words(words, lens, dst, status, end, initial, magic, shift, mask, b, out)


@numba.njit(cache=True, nogil=True, parallel=True)
def words_parallel(words: np.ndarray, lens: np.ndarray, dst: np.ndarray, status: np.ndarray,
                   end: np.ndarray, initial: int, magic: Any, shift: Any, mask: Any,
                   out: np.ndarray) -> None:  # pragma: no cover - compiled
    """Every trace of the batch over numba's threads, a word per letter."""
    for b in numba.prange(words.shape[0]):
        _walk_words(words, lens, dst, status, end, initial, magic, shift, mask, b, out)
