"""The compiled side of :mod:`ltlkit.monitor`: one numba pass per trace computing its verdict
and deciding step, reading the bool valuations directly (no letter-code or class arrays).

Per trace the kernel walks the dense successor table ``dst (2^m, n)`` indexed by the code of a
letter over the ``m`` propositions the automaton reads (bit j = column ``cols[j]`` of the
valuations), from the initial state. Good (every continuation satisfies) and dead (none does)
states are absorbing, so the walk stops at the first one: the verdict is its status and the
deciding step the letter that reached it (step 0 when the initial state is already decided).
A walk that reaches the end of its trace undecided ends in state ``s`` after the last letter
``c``; its verdict is ``end[c, s]``: finite acceptance (``finite``), the status (``rv``: 0),
or whether reading ``c`` forever from ``s`` is accepted (``lasso`` without a loop).

This is exactly what the numpy path (:mod:`ltlkit._monitor_run`) computes; the tests compare
the two, and both with Spot, on random batches. Lassos with an explicit loop and automata
reading more than ``MAX_BITS`` propositions stay on the numpy path.

numba is imported by :func:`kernel` only (``import ltlkit`` and small CLI checks never pay for
it); the compiled code is cached on disk by numba (``cache=True``), so a process loads it
instead of compiling it again.
"""
from __future__ import annotations

import functools
import os
import sys
from collections.abc import Callable
from typing import Any

import numpy as np

from ltlkit.errors import ConfigError

__all__ = ["MAX_BITS", "WORD_COLUMNS", "available", "kernel", "loaded", "run", "run_words"]

#: the dense table has 2^MAX_BITS rows at most (the automaton reads at most this many aps)
MAX_BITS = 10
#: batches of at least this many steps (B * T) run on numba's threads, when it has several
PARALLEL_MIN_STEPS = 1 << 17
#: valuations with this many columns are read a word (of k bool bytes) per letter
WORD_COLUMNS = (1, 2, 4)
_WORDS = {1: np.uint8, 2: np.uint16, 4: np.uint32}


def available() -> bool:
    """True when numba can be imported (without importing it; looked up once a process)."""
    return "numba" in sys.modules or _findable()


@functools.cache
def _findable() -> bool:
    import importlib.util

    return importlib.util.find_spec("numba") is not None


def loaded() -> bool:
    """True when the kernel is already loaded in this process (it costs no start-up)."""
    return kernel.cache_info().currsize > 0


@functools.cache
def kernel(parallel: bool = False, words: bool = False) -> Callable[..., None]:
    """The compiled batch walk (serial, or over numba's threads; reading bool columns, or
    ``words`` of them, see :func:`run_words`); imports numba."""
    from ltlkit import _monitor_numba

    if words:
        return _monitor_numba.words_parallel if parallel else _monitor_numba.words_serial
    return _monitor_numba.parallel if parallel else _monitor_numba.serial


def run(vals: np.ndarray, lens: np.ndarray, cols: np.ndarray, dst: np.ndarray,
        status: np.ndarray, end: np.ndarray,
        initial: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Verdict ``codes (B,)`` int8, deciding ``steps (B,)`` int64 and ``decided (B,)`` bool of
    ``vals (B, T, k)`` bool with ``lens (B,)``; ``cols (m,)`` the columns the automaton reads,
    ``dst (2^m, n)`` its dense successors, ``status (n,)`` and ``end (2^m, n)`` int8 the
    verdict of a walk that ends undecided (see the module docstring)."""
    B, T = vals.shape[:2]
    out = np.empty((B, 3), dtype=np.int64)                               # (B, 3)
    args: tuple[Any, ...] = (
        np.ascontiguousarray(vals), lens.astype(np.int64, copy=False),
        cols.astype(np.int64, copy=False), np.ascontiguousarray(dst, dtype=np.int32),
        status.astype(np.int8, copy=False), np.ascontiguousarray(end, dtype=np.int8),
        int(initial), out)
    parallel = B * T >= PARALLEL_MIN_STEPS and B > 1 and _threads() > 1
    kernel(parallel)(*args)
    return out[:, 0].astype(np.int8), out[:, 1].copy(), out[:, 2].astype(bool)


def run_words(vals: np.ndarray, lens: np.ndarray, dst: np.ndarray, status: np.ndarray,
              end: np.ndarray, initial: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """:func:`run` for ``vals (B, T, k)`` bool with ``k`` in :data:`WORD_COLUMNS`, each letter
    read as one k-byte word (its code: one multiply, as :func:`ltlkit._monitor_run.letter_codes`
    computes it); ``dst``, ``end (2^k, n)`` are indexed by codes over all k columns."""
    B, T, k = vals.shape
    word = _WORDS[k]
    words = np.ascontiguousarray(vals).view(word).reshape(B, T)         # (B, T)
    out = np.empty((B, 3), dtype=np.int64)                               # (B, 3)
    magic = word(sum(1 << (7 * i) for i in range(k)))
    parallel = B * T >= PARALLEL_MIN_STEPS and B > 1 and _threads() > 1
    kernel(parallel, words=True)(words, lens.astype(np.int64, copy=False),
                                 np.ascontiguousarray(dst, dtype=np.int32),
                                 status.astype(np.int8, copy=False),
                                 np.ascontiguousarray(end, dtype=np.int8), int(initial), magic,
                                 word(7 * (k - 1)), word((1 << k) - 1), out)
    return out[:, 0].astype(np.int8), out[:, 1].copy(), out[:, 2].astype(bool)


def _threads() -> int:
    """Whether the walk may go parallel (> 1) or stays serial (1): ``$LTLKIT_MONITOR_THREADS``
    (1 forces the serial walk; more allows numba's threads, as many as numba is configured
    for), else numba's thread count when the machine has a core to spare (1-minute load
    average at most ``cores - 1.5``; on a busy machine threads wait on each other and the walk
    gets slower, not faster)."""
    env = os.environ.get("LTLKIT_MONITOR_THREADS", "").strip()
    if env:
        if not env.isdigit():
            raise ConfigError(f"LTLKIT_MONITOR_THREADS must be a positive integer, got {env!r}")
        return int(env)
    import numba

    cores = int(getattr(numba.config, "NUMBA_NUM_THREADS", 1))
    try:
        load = os.getloadavg()[0]
    except OSError:  # pragma: no cover - not on this platform
        return 1
    return cores if load <= cores - 1.5 else 1
