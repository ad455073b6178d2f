"""The numpy side of :mod:`ltlkit.monitor`: letter codes, runs, deciding steps.

Pure numpy over :class:`ltlkit._spot.automata.Tables` (no Spot calls): a batch's letters become
integer codes, runs are one table gather per letter (two letters per gather when the composed
table is small), and dead / accepting-forever states being absorbing makes the deciding step a
binary search.
"""
from __future__ import annotations

import functools
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:  # pragma: no cover
    from ltlkit._spot.tables import Tables

SATISFIED, INCONCLUSIVE, VIOLATED = 1, 0, -1


_WORDS = {1: np.uint8, 2: np.uint16, 4: np.uint32, 8: np.uint64}


def letter_codes(bits: np.ndarray) -> np.ndarray:
    """Integer letter codes ``(...)`` of ``bits (..., k)`` bool, k <= 64: bit j = column j."""
    k = bits.shape[-1]
    if k == 0:
        return np.zeros(bits.shape[:-1], dtype=np.intp)
    if k == 8 and bits.flags.c_contiguous:  # one packed byte per 8 bools, in one C pass
        return np.packbits(bits.reshape(-1), bitorder="little").reshape(bits.shape[:-1])
    if k in _WORDS and bits.flags.c_contiguous:
        # k bool bytes read as one k-byte word; multiplying by sum_i 2^(7i) moves byte j's bit
        # to bit 7(k-1)+j without carries (the products 8j+7i are distinct), then shift.
        word = bits.view(_WORDS[k])[..., 0]
        if k == 1:
            return word
        magic = _WORDS[k](sum(1 << (7 * i) for i in range(k)))
        return ((word * magic) >> _WORDS[k](7 * (k - 1))) & _WORDS[k]((1 << k) - 1)
    if k <= 24:  # exact in float32; a BLAS matrix-vector product
        weights = (1 << np.arange(k)).astype(np.float32)
        return (bits.astype(np.float32) @ weights).astype(np.intp)
    out = np.zeros(bits.shape[:-1], dtype=np.uint64)
    for j in range(k):
        out |= bits[..., j].astype(np.uint64) << np.uint64(j)
    return out


@functools.lru_cache(maxsize=256)
def dense_successors(tables: Tables, cols: tuple[int, ...],
                      k: int) -> tuple[np.ndarray, np.ndarray]:
    """Successors ``(2^k, n)`` indexed by the code of a letter over the monitor's k aps."""
    letters = ((np.arange(1 << k)[:, None] >> np.arange(k)) & 1).astype(bool)  # (2^k, k)
    return tables.successors(tables.guards_on(letters[:, list(cols)]))


class Run:
    """The runs of a batch from ``initial``, over letter classes ``cls (B, T)`` or over
    ``pairs (B, T/2)``: codes of two letters each (first letter in the low ``bits`` bits;
    ``dst`` then has ``2**bits`` rows), read straight from the valuation bytes.

    Letters are read two at a time through a composed table ``(C*C, n)`` when it is small, so
    the loop makes T/2 table gathers (time-major, contiguous rows); :meth:`after` recovers the
    state after any number of letters with at most one more gather.
    """

    def __init__(self, dst: np.ndarray, initial: int, *, cls: np.ndarray | None = None,
                 pairs: np.ndarray | None = None, bits: int = 0) -> None:
        C, n = dst.shape
        self.dst, self.cls, self.pairs, self.bits = dst, cls, pairs, bits
        if pairs is not None:
            self.B, self.T = pairs.shape[0], 2 * pairs.shape[1]
            self.block = 2
            self.states = _gather_run(_pair_table(dst), pairs, initial)
            return
        assert cls is not None
        self.B, self.T = cls.shape
        self.block = 2 if self.T >= 2 and C * C * n <= 1 << 18 else 1
        if self.block == 2:
            T = self.T
            pairs = cls[:, 0:T - 1:2] + cls[:, 1:T:2].astype(np.intp) * C  # (B, T//2)
            self.states = _gather_run(_pair_table(dst), pairs, initial)
        else:
            self.states = _gather_run(dst, cls, initial)                  # (T+1, B)

    def letter(self, t: np.ndarray) -> np.ndarray:
        """Class ``(B,)`` of letter ``t (B,)`` of each trace."""
        rows = np.arange(self.B)
        if self.cls is not None:
            return self.cls.ravel().take(rows * self.T + t).astype(np.intp, copy=False)
        assert self.pairs is not None
        code = self.pairs.ravel().take(rows * (self.T // 2) + t // 2).astype(np.intp)
        return (code >> (self.bits * (t % 2))) & ((1 << self.bits) - 1)

    def after(self, j: np.ndarray) -> np.ndarray:
        """States ``(B,)`` after ``j (B,)`` letters (0 <= j <= T)."""
        B = self.B
        rows = np.arange(B)
        j = np.asarray(j, dtype=np.intp)
        flat = self.states.ravel()
        if self.block == 1:
            return flat.take(j * B + rows)
        even = flat.take((j // 2) * B + rows)
        odd = j % 2 == 1
        if not odd.any():
            return even
        letter = self.letter(np.maximum(j - 1, 0))
        return np.where(odd, self.dst.ravel().take(letter * self.dst.shape[1] + even), even)


    def after_first_of(self, u: np.ndarray) -> np.ndarray:
        """States ``(B,)`` after ``2 u + 1`` letters (block 2, ``0 <= u < T // 2``): the
        stored state of block ``u`` then the block's first letter."""
        B, n = self.B, self.dst.shape[1]
        rows = np.arange(B)
        state = self.states.ravel().take(u * B + rows)
        if self.pairs is not None:
            code = self.pairs.ravel().take(rows * (self.T // 2) + u).astype(np.intp)
            first = code & ((1 << self.bits) - 1)
        else:
            assert self.cls is not None
            first = self.cls.ravel().take(rows * self.T + 2 * u).astype(np.intp)
        return self.dst.ravel().take(first * n + state)


def _pair_table(dst: np.ndarray) -> np.ndarray:
    """``(C*C, n)``: row ``c1 + C*c2`` reads letter c1 then c2."""
    C, n = dst.shape
    return dst[np.arange(C)[:, None, None], dst[None, :, :]].reshape(C * C, n)  # (c2, c1, n)


def _gather_run(table: np.ndarray, cls: np.ndarray, initial: int) -> np.ndarray:
    """States ``(T+1, B)`` reading classes ``cls (B, T)`` through ``table (C, n)``."""
    B, T = cls.shape
    n = table.shape[1]
    flat = table.ravel().astype(np.int32)                                # (C * n,)
    offsets = np.empty((T, B), dtype=np.intp)
    np.multiply(cls.T, n, out=offsets, dtype=np.intp, casting="unsafe")   # (T, B)
    run = np.empty((T + 1, B), dtype=np.int32)
    run[0] = initial
    index = np.empty(B, dtype=np.intp)
    for t in range(T):
        np.add(offsets[t], run[t], out=index)
        np.take(flat, index, out=run[t + 1])
    return run


def loop_accepts(dst: np.ndarray, color: np.ndarray) -> np.ndarray:
    """``(C, n)`` bool: reading letter class c forever from state s is accepted (least colour
    on the cycle reached is even). Pointer doubling: O(C n log n)."""
    C, n = dst.shape
    rows = np.arange(C)[:, None]
    jump, low = dst.copy(), color.copy()         # after 2^k steps: state, least colour seen
    for _ in range(max(1, int(np.ceil(np.log2(max(n, 2)))) + 1)):
        low = np.minimum(low, low[rows, jump])
        jump = jump[rows, jump]
    on_cycle = jump                              # 2^k >= n steps in: on the cycle
    return low[rows, on_cycle] % 2 == 0


def rv_codes(t: Tables, states: np.ndarray) -> np.ndarray:
    return t.status[states]


def deciding_steps(t: Tables, run: Run, final: np.ndarray, codes: np.ndarray,
                    lens: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """First step after which the verdict is certain, else the last step.

    ``run`` holds the states every ``run.block`` letters, ``final (B,)`` those after each
    trace's last step. Dead and accepting-forever states are absorbing, so along a run the
    undecided stored states come first: their count (within the trace) is the first stored
    block where the verdict is certain, then one gather places it inside its block.
    """
    status = t.status
    decided = (status[final] == codes) & (codes != INCONCLUSIVE)
    high = lens.astype(np.intp) // run.block          # the last stored state within the trace
    if t.n_open >= 0:  # undecided states are numbered first
        open_ = run.states < t.n_open                                      # (R+1, B)
    else:
        open_ = status.take(run.states) == INCONCLUSIVE
    if (high < open_.shape[0] - 1).any():
        open_ &= np.arange(open_.shape[0])[:, None] <= high
    count = np.uint8 if open_.shape[0] < 256 else np.int32
    undecided = open_.view(np.uint8).sum(axis=0, dtype=count).astype(np.intp)  # (B,)
    found = decided & (undecided <= high)             # certain at a stored state in the trace
    letters = np.where(found, np.maximum(undecided, 1) * run.block, lens)
    if run.block == 2:  # maybe already one letter earlier, inside the block
        blocks = np.clip(letters // 2 - 1, 0, max(run.T // 2 - 1, 0))
        inside = found & (status[run.after_first_of(blocks)] == codes)
        letters = np.where(inside & (letters > 1), letters - 1, letters)
    return np.where(decided, letters - 1, lens - 1).astype(np.int64), decided
