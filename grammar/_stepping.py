"""One LALR step for a batch of stacks, in numpy (private helper of
:mod:`ltlkit.grammar.constraint`; the compiled kernels in :mod:`ltlkit.grammar._mask_numba`
compute the same).

A stack is a row of ``states``, ``sids`` and ``ctx`` (B, C) with its top at a column; the
signature table gives the stepping tables (unit-reduction chains folded in) and the
signature look-ups. :func:`step` feeds one terminal per row: one vectorised pass for every
row, then the rows that reduce go on pass by pass or, when few, row by row; finally the
summary ids and packed contexts of the new tops and the nodes under them are looked up.
"""
from __future__ import annotations

import numpy as np

from ltlkit.errors import InternalError
from ltlkit.grammar._lalr import SignatureTable

__all__ = ["SCALAR_ROWS", "step"]

SCALAR_ROWS = 96  # at most this many rows still reducing: step them in Python (tuned on
#                   benchmarks/masks.py's batches of 256: 96-128 beat 32 by a few per cent)


def step(table: SignatureTable, states: np.ndarray, sids: np.ndarray, ctx: np.ndarray,
         b: np.ndarray, cols: np.ndarray, term: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Feed ``term`` (N,) to rows ``b`` (N,) of the stacks whose tops are at ``cols`` (N,),
    in place: one pass (unit chains folded in) for every row; the rows that reduce then
    go on in :func:`_reduce_passes` or, when few, :func:`_reduce_rows`, until each shifts
    (flat indices into ``states``). Returns the new top columns and mask rows."""
    C = states.shape[1]
    S, T = table.n_states, table.n_terms
    flat = states.reshape(-1)  # a view: writes land in ``states``
    start = b * C
    pos = start + cols  # (N,) flat position of each top
    key = table.pair_row[flat[pos - 1] * S + flat[pos]] * T + term  # the first pass, all rows
    flat[pos] = table.chain_rows_state_flat[key]
    code = table.chain_rows_code_flat[key]
    shift = code >= 0
    if shift.all():  # most steps: a shift after unit reductions only
        pos += 1
        flat[pos] = code
        return _signatures_at(table, states, sids, ctx, pos)
    if (code == -1).any():
        raise InternalError("internal error: a masked-in token failed to shift")
    red, go = np.flatnonzero(~shift), np.flatnonzero(shift)  # (n,) rows that reduce first
    at = pos[go] + 1  # integer indices: cheaper than boolean ones at these sizes
    flat[at] = code[go]
    pos[go] = at
    if len(red) > SCALAR_ROWS:  # many rows reduce: one reduction per pass for all
        _reduce_passes(table, flat, pos, red, code[red], term[red])
    else:
        _reduce_rows(table, flat, pos, red, code[red], term[red])
    return _signatures_at(table, states, sids, ctx, pos)


def _signatures_at(store: SignatureTable, states: np.ndarray, sids: np.ndarray,
                   ctx: np.ndarray, pos: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Write the summary ids of the new tops at flat positions ``pos`` and of the nodes
    under them, and the tops' packed contexts (in place); returns the tops' columns and
    mask rows. The node under a top keeps its context (nothing below it changed)."""
    C = states.shape[1]
    flat_states, flat_sids, flat_ctx = states.reshape(-1), sids.reshape(-1), ctx.reshape(-1)
    p = pos - 1  # (N,) the node under each top
    below = flat_ctx[p]
    under = store.sid_packed(flat_states[p], below)
    flat_sids[p] = under
    packed = store.pack_under(under, below)
    flat_ctx[pos] = packed
    sid, row = store.lookup_packed(flat_states[pos], packed)
    flat_sids[pos] = sid
    return pos % C, row


def _reduce_passes(table: SignatureTable, flat: np.ndarray, pos: np.ndarray,
                   live: np.ndarray, code: np.ndarray, t: np.ndarray) -> None:
    """Finish rows ``live`` of :func:`step` whose tops (at ``pos[live]``) reduce by
    ``code`` on terminals ``t``: one reduction per pass for all of them, in place, until
    few are left for :func:`_reduce_rows`."""
    S, T, N = table.n_states, table.n_terms, table.goto.shape[1]
    p = pos[live]
    while True:
        rule = -2 - code
        p = p - table.rule_size[rule] + 1  # pop the top and size - 1 more; push the goto
        below = flat[p - 1]
        goto = table.goto_flat[below * N + table.rule_origin[rule]]
        key = table.pair_row[below * S + goto] * T + t
        flat[p] = table.chain_rows_state_flat[key]
        code = table.chain_rows_code_flat[key]
        if (code == -1).any():
            raise InternalError("internal error: a masked-in token failed to shift")
        shift = code >= 0
        flat[p[shift] + 1] = code[shift]
        pos[live[shift]] = p[shift] + 1
        red = ~shift
        if not red.any():
            return
        live, p, t, code = live[red], p[red], t[red], code[red]
        if len(live) <= SCALAR_ROWS:  # a few long reduction chains: cheaper row by row
            pos[live] = p
            _reduce_rows(table, flat, pos, live, code, t)
            return


def _reduce_rows(store: SignatureTable, flat: np.ndarray, pos: np.ndarray,
                 live: np.ndarray, code: np.ndarray, t: np.ndarray) -> None:
    """:func:`_reduce_passes` one row at a time (Python ints, chain entries memoized)."""
    chain, (goto, origin, size) = store.chain, store.small_lists()
    S = store.n_states
    item = flat.item
    ends: list[int] = []  # each row's new top (written to ``pos`` at once)
    for q, c, term in zip(pos[live].tolist(), code.tolist(), t.tolist(), strict=True):
        while True:
            rule = -2 - c
            q -= size[rule] - 1
            below = item(q - 1)
            pair = below * S + goto[below][origin[rule]]
            states, codes = chain.get(pair) or store.chain_pair(pair)
            flat[q], c = states[term], codes[term]
            if c >= 0:
                flat[q + 1] = c
                ends.append(q + 1)
                break
            if c == -1:
                raise InternalError("internal error: a masked-in token failed to shift")
    pos[live] = ends
