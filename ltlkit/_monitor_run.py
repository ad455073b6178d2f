"""The numpy side of :mod:`ltlkit.monitor`: letter codes, runs, deciding steps.

Pure numpy over :class:`ltlkit._spot.automata.Tables` (no Spot calls): a batch's letters become
integer codes, runs are one table gather per letter (two letters per gather when the composed
table is small), and dead / accepting-forever states being absorbing makes the deciding step a
count of the undecided stored states and lets the walk stop once every trace is decided (on
small batches of formulas that decide early, most of the walk). Lassos ``u · v^ω``
(:func:`lasso_codes`) run the cycle lap after lap from the state reached after ``u`` until a
lap starts in a state some earlier lap started in: the laps from there on repeat forever, so
the least colour on them decides (the automaton is deterministic and complete, so this is
exact; at most ``n_states`` laps).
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
    if tables.letter_dst is not None and tables.letter_color is not None:
        if cols == tuple(range(k)):
            return tables.letter_dst, tables.letter_color
        own = _own_codes(cols, k)                                        # (2^k,)
        return tables.letter_dst.take(own, axis=0), tables.letter_color.take(own, axis=0)
    letters = ((np.arange(1 << k)[:, None] >> np.arange(k)) & 1).astype(bool)  # (2^k, k)
    return tables.successors(tables.guards_on(letters[:, list(cols)]))


@functools.lru_cache(maxsize=256)
def _own_codes(cols: tuple[int, ...], k: int) -> np.ndarray:
    """``(2^k,)``: the code over the automaton's propositions (bit j = monitor column
    ``cols[j]``) of each letter code over the monitor's k columns (shared, read-only)."""
    codes = (np.arange(1 << k)[:, None] >> np.array(cols, dtype=np.int64)) & 1  # (2^k, m)
    out = codes @ (1 << np.arange(len(cols)))
    out.flags.writeable = False
    return out


class Run:
    """The runs of a batch from ``initial``, over letter classes ``cls (B, T)`` or over
    ``pairs (B, T/2)``: codes of two letters each (first letter in the low ``bits`` bits;
    ``dst`` then has ``2**bits`` rows), read straight from the valuation bytes.

    Letters are read two at a time through a composed table ``(C*C, n)`` when it is small, so
    the loop makes T/2 table gathers (time-major, contiguous rows); :meth:`after` recovers the
    state after any number of letters with at most one more gather. With ``open_ (n,)`` bool,
    the undecided states, the walk stops early once every trace is decided (see
    :func:`_gather_run`: the stored states past that point have the true states' status).
    """

    def __init__(self, dst: np.ndarray, initial: int, *, cls: np.ndarray | None = None,
                 pairs: np.ndarray | None = None, bits: int = 0,
                 open_: np.ndarray | None = None) -> None:
        C, n = dst.shape
        self.dst, self.cls, self.pairs, self.bits = dst, cls, pairs, bits
        if pairs is not None:
            self.B, self.T = pairs.shape[0], 2 * pairs.shape[1]
            self.block = 2
            self.states = _gather_run(_pair_table(dst), pairs, initial, open_)
            return
        assert cls is not None
        self.B, self.T = cls.shape
        self.block = 2 if self.T >= 2 and C * C * n <= 1 << 18 else 1
        if self.block == 2:
            T = self.T
            pairs = cls[:, 0:T - 1:2] + cls[:, 1:T:2].astype(np.intp) * C  # (B, T//2)
            self.states = _gather_run(_pair_table(dst), pairs, initial, open_)
        else:
            self.states = _gather_run(dst, cls, initial, open_)           # (T+1, B)

    def letter(self, t: np.ndarray) -> np.ndarray:
        """Class ``(B,)`` of letter ``t (B,)`` of each trace."""
        return self.letters(np.arange(self.B), t)

    def letters(self, rows: np.ndarray, t: np.ndarray) -> np.ndarray:
        """Classes of letters ``t`` of traces ``rows`` (broadcast together, e.g. ``(R, 1)``
        rows and ``(R, m)`` steps)."""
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
    offsets = (np.arange(C) * n)[:, None, None]                         # (c2, 1, 1)
    return dst.ravel().take(dst[None, :, :] + offsets).reshape(C * C, n)  # (c2, c1, n)


def _gather_run(table: np.ndarray, cls: np.ndarray, initial: int,
                open_: np.ndarray | None = None) -> np.ndarray:
    """States ``(T+1, B)`` reading classes ``cls (B, T)`` through ``table (C, n)``.

    With ``open_ (n,)`` bool (the undecided states: the others are dead or accepting-forever,
    and every successor of such a state is one of the same status) the walk stops once no
    trace is in an undecided state, checked after 1, 2, 4, 8, ... letters, and the states
    after that are given as those where it stopped: a state of the same status as the true
    one, which is all that verdicts and deciding steps read beyond the deciding step.
    """
    B, T = cls.shape
    n = table.shape[1]
    flat = table.ravel().astype(np.int32)                                # (C * n,)
    offsets = np.empty((T, B), dtype=np.intp)
    np.multiply(cls.T, n, out=offsets, dtype=np.intp, casting="unsafe")   # (T, B)
    run = np.empty((T + 1, B), dtype=np.int32)
    run[0] = initial
    index = np.empty(B, dtype=np.intp)
    add, take = np.add, flat.take
    check = 0 if open_ is None else 1   # letters read at the next check (0: never)
    is_open = np.zeros(1, dtype=bool) if open_ is None else open_
    row = run[0]
    for t in range(T):
        add(offsets[t], row, out=index)
        row = run[t + 1]
        take(index, out=row)
        if t + 1 == check:
            if not is_open.take(row).any():  # every trace decided: nothing changes
                run[t + 2:] = row
                break
            check *= 2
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


def lasso_codes(run: Run, dst: np.ndarray, color: np.ndarray, status: np.ndarray,
                loops: np.ndarray, lens: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Verdicts of the lassos ``u · v^ω``, ``u`` the first ``loops[b]`` letters of trace b and
    ``v`` its letters ``loops[b] .. lens[b]-1``, on a deterministic complete parity-min-even
    automaton ``dst, color (C, n)`` with per-state ``status (n,)`` (1 good, -1 dead).

    Returns ``codes (B,)`` int8, and where the verdict became certain in a lap after the first
    (the letters as written are :func:`deciding_steps`' business): ``laps (B,)`` (1 for the
    second lap, ...; 0 when no later lap decided) and the step ``at (B,)`` (-1 likewise).

    A lap that starts in a good or dead state decides its row (those states are absorbing);
    the others run lap after lap until one starts where an earlier lap started. Rows are
    kept sorted by cycle length, longest first, so the rows still inside their cycle at a
    step are a leading slice (no masks).
    """
    B, n = run.B, dst.shape[1]
    order = np.argsort(-(lens - loops), kind="stable")                   # longest cycle first
    loops, lens = loops[order], lens[order]
    cycle = lens - loops                                                  # (B,) >= 1
    m = int(cycle.max(initial=1))
    pos = loops[:, None] + np.minimum(np.arange(m)[None, :], (cycle - 1)[:, None])
    letters = run.letters(order[:, None], pos) * n                        # (B, m) row offsets
    flat_dst, flat_color = dst.ravel(), color.ravel()
    big = int(color.max(initial=0)) + 1
    codes = np.zeros(B, dtype=np.int8)
    laps = np.zeros(B, dtype=np.int64)
    at = np.full(B, -1, dtype=np.int64)
    active = np.arange(B)
    state = _after_sorted(run, order, loops)
    starts: list[np.ndarray] = []        # starts[p][i]: the state lap p of row active[i] starts in
    lows: list[np.ndarray] = []          # lows[p][i]: the least colour seen on that lap
    lap = 0
    while active.size:
        known = status[state] != 0
        if known.any():                  # good or dead: the verdict holds from here on
            rows = active[known]
            codes[rows] = status[state[known]]
            if lap >= 2:                 # became certain during lap lap-1 (not the first)
                first = starts[-1][known]
                at[rows] = loops[rows] + _first_certain(letters[rows], cycle[rows], first,
                                                        flat_dst, status)
                laps[rows] = lap - 1
            keep = ~known
            active, state = active[keep], state[keep]
            starts = [s[keep] for s in starts]
            lows = [lo[keep] for lo in lows]
        if lap and active.size:          # a lap starting where an earlier one started
            seen = np.stack(starts) == state[None, :]                     # (lap, A)
            closed = seen.any(axis=0)
            if closed.any():
                period = np.stack(lows)[:, closed]                        # (lap, R)
                on = np.arange(lap)[:, None] >= seen.argmax(axis=0)[closed][None, :]
                least = np.where(on, period, big).min(axis=0)
                codes[active[closed]] = np.where(least % 2 == 0, SATISFIED, VIOLATED)
                keep = ~closed
                active, state = active[keep], state[keep]
                starts = [s[keep] for s in starts]
                lows = [lo[keep] for lo in lows]
        if not active.size:
            break
        starts.append(state)
        state, low = _lap(letters[active], cycle[active], state, flat_dst, flat_color, big)
        lows.append(low)
        lap += 1
    out_codes, out_laps, out_at = (np.empty_like(x) for x in (codes, laps, at))
    out_codes[order], out_laps[order], out_at[order] = codes, laps, at
    return out_codes, out_laps, out_at


def _after_sorted(run: Run, order: np.ndarray, loops: np.ndarray) -> np.ndarray:
    """States after ``loops[i]`` letters of trace ``order[i]``."""
    unsorted = np.empty_like(loops)
    unsorted[order] = loops
    return run.after(unsorted)[order]


def _lap(letters: np.ndarray, cycle: np.ndarray, state: np.ndarray, flat_dst: np.ndarray,
         flat_color: np.ndarray, big: int) -> tuple[np.ndarray, np.ndarray]:
    """One lap of each row's cycle (``letters (A, m)`` offsets, ``cycle (A,)`` descending) from
    ``state (A,)``: the states it ends in and the least colour seen."""
    state = state.copy()
    low = np.full(state.shape[0], big, dtype=flat_color.dtype)
    counts = np.count_nonzero(cycle[:, None] > np.arange(int(cycle.max(initial=0))), axis=0)
    for j, c in enumerate(counts.tolist()):  # rows still in their cycle: a leading slice
        index = letters[:c, j] + state[:c]
        np.minimum(low[:c], flat_color.take(index), out=low[:c])
        state[:c] = flat_dst.take(index)
    return state, low


def _first_certain(letters: np.ndarray, cycle: np.ndarray, state: np.ndarray,
                   flat_dst: np.ndarray, status: np.ndarray) -> np.ndarray:
    """The first cycle step (from 0) after which each row's state is good or dead, in a lap
    from ``state`` known to end in one."""
    state = state.copy()
    first = np.full(state.shape[0], -1, dtype=np.int64)
    for j in range(int(cycle.max(initial=0))):
        inside = j < cycle
        state = np.where(inside, flat_dst.take(letters[:, j] + state), state)
        first = np.where((first < 0) & inside & (status[state] != 0), j, first)
    return first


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
    decided = (status.take(final) == codes) & (codes != INCONCLUSIVE)
    high = lens.astype(np.intp) // run.block          # the last stored state within the trace
    if t.n_open >= 0:  # undecided states are numbered first
        open_ = run.states < t.n_open                                      # (R+1, B)
    else:
        open_ = t.undecided.take(run.states)
    if int(high.min(initial=open_.shape[0] - 1)) < open_.shape[0] - 1:
        open_ &= np.arange(open_.shape[0])[:, None] <= high
    undecided = np.count_nonzero(open_, axis=0)                            # (B,)
    found = decided & (undecided <= high)             # certain at a stored state in the trace
    letters = np.where(found, np.maximum(undecided, 1) * run.block, lens)
    if run.block == 2:  # maybe already one letter earlier, inside the block
        blocks = np.minimum(np.maximum(letters // 2 - 1, 0), max(run.T // 2 - 1, 0))
        inside = found & (status[run.after_first_of(blocks)] == codes)
        letters = np.where(inside & (letters > 1), letters - 1, letters)
    return np.where(decided, letters - 1, lens - 1).astype(np.int64), decided
