"""numba-compiled ``mask`` and ``advance`` of :class:`ltlkit.grammar.constraint.GrammarConstraint`
over its precomputed tables (imports numba: imported only when the compiled engine is used;
``cache=True`` keeps the machine code on disk, so a process loads it instead of compiling).

They compute exactly what the numpy path computes: :func:`mask` the ``(B, V)`` mask rows,
:func:`advance` one LALR step per open row (unit-reduction chains, reductions, the shift, the
summaries under and at the new top, looked up in the sorted signature keys). A signature that
is not in the keys (not precomputed) or an illegal token stops :func:`advance`, which says so
in its return value; the caller then takes the numpy path, which evaluates it or raises.
"""
from __future__ import annotations

import numba
import numpy as np

__all__ = ["advance", "mask"]


@numba.njit(cache=True, nogil=True)
def mask(rows: np.ndarray, done: np.ndarray, tok_need: np.ndarray, accept: np.ndarray,
         remaining: int, eos_ok: bool, eos: int, pad: int,
         out: np.ndarray) -> None:  # pragma: no cover - compiled
    """``out`` (B, V) bool: the mask of each row (see ``GrammarConstraint._mask``)."""
    B, V = out.shape
    for b in range(B):
        if done[b]:
            for v in range(V):
                out[b, v] = False
            out[b, pad] = True
            continue
        r = max(rows[b], 0)
        for v in range(V):
            out[b, v] = tok_need[r, v] <= remaining
        out[b, eos] = accept[r] and eos_ok


@numba.njit(cache=True, nogil=True)
def _lookup(s: int, packed: int, ctx_mask: np.ndarray, shift: int,
            keys: np.ndarray) -> int:  # pragma: no cover - compiled
    """Index in ``keys`` of the signature of state ``s`` over the packed context ``packed``,
    or -1 when absent."""
    key = (packed & ctx_mask[s]) | (s << shift)
    lo, hi = 0, keys.shape[0]  # binary search: the first key >= key
    while lo < hi:
        mid = (lo + hi) >> 1
        if keys[mid] < key:
            lo = mid + 1
        else:
            hi = mid
    if lo >= keys.shape[0] or keys[lo] != key:
        return -1
    return lo


@numba.njit(cache=True, nogil=True)
def advance(states: np.ndarray, sids: np.ndarray, ctx: np.ndarray, top: np.ndarray,
            rows: np.ndarray,
            done: np.ndarray, nxt: np.ndarray, remaining: int, tok_term: np.ndarray,
            tok_need: np.ndarray, accept: np.ndarray, chain_state: np.ndarray,
            chain_code: np.ndarray, goto: np.ndarray, rule_size: np.ndarray,
            rule_origin: np.ndarray, ctx_mask: np.ndarray, shift: int, bits: int,
            keys: np.ndarray, vals: np.ndarray, S: int, T: int, N: int, eos: int, pad: int,
            V: int) -> int:  # pragma: no cover - compiled
    """Step every row in place (``states``, ``sids``, ``ctx``, ``top``, ``rows``, ``done``:
    copies the caller owns). Returns -1 when done, ``b`` >= 0 for the first row whose token is
    illegal, -2 - ``b`` when row ``b`` reaches a signature not in ``keys`` or fails to
    shift."""
    B, C = states.shape
    for b in range(B):  # legality first, as the numpy path checks the whole batch
        t = nxt[b]
        if t < 0 or t >= V:
            return b
        if done[b]:
            if t != pad:
                return b
        elif t == eos:
            if not accept[max(rows[b], 0)]:
                return b
        elif tok_need[max(rows[b], 0), t] > remaining:
            return b
    flat = states.reshape(-1)
    sflat = sids.reshape(-1)
    cflat = ctx.reshape(-1)
    up = bits * (shift // bits - 1)  # where the summary id just below lands in a context
    for b in range(B):
        if done[b]:
            continue
        if nxt[b] == eos:
            rows[b] = -1
            done[b] = True
            continue
        term = tok_term[nxt[b]]
        start = b * C
        p = start + top[b]
        while True:
            key = (flat[p - 1] * S + flat[p]) * T + term
            flat[p] = chain_state[key]
            code = chain_code[key]
            if code >= 0:
                flat[p + 1] = code
                p += 1
                break
            if code == -1:
                return -2 - b
            rule = -2 - code
            p = p - rule_size[rule] + 1
            flat[p] = goto[flat[p - 1] * N + rule_origin[rule]]
        below = cflat[p - 1]
        i = _lookup(flat[p - 1], below, ctx_mask, shift, keys)
        if i < 0:
            return -2 - b
        under = vals[i, 0]
        packed = (under << up) | (below >> bits)
        i = _lookup(flat[p], packed, ctx_mask, shift, keys)
        if i < 0:
            return -2 - b
        sflat[p - 1] = under
        cflat[p] = packed
        sflat[p] = vals[i, 0]
        rows[b] = vals[i, 1]
        top[b] = p - start
    return -1
