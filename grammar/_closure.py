"""Eager evaluation of the stack signatures a decode can reach (private helper of
:mod:`ltlkit.grammar.constraint`).

:func:`close` walks every token sequence the masks allow, breadth first by length, and
evaluates the signature of every stack position those sequences create (the same
:meth:`SignatureTable.signature` calls :meth:`GrammarConstraint.advance` makes), so that
decoding later only looks rows up. Stacks are deduplicated by the states of their top
``window`` positions and the summary ids of the top ``window + extra`` (reached first by the
shortest prefix, so with the most budget left). That key is a heuristic, not an exact
quotient of the stack (deeper positions resurface after long reductions); with the defaults
10,000 random walks of the kitchen vocabulary at ``max_len=64`` miss no signature (tested).
The signature space is finite (summaries saturate at the length cap), but to keep
construction bounded the walk stops after ``limit`` signatures; whatever it did not reach is
evaluated lazily, and counted as a miss.
"""
from __future__ import annotations

import logging
from collections import deque

from ltlkit.errors import InternalError
from ltlkit.grammar._lalr import SignatureTable

log = logging.getLogger(__name__)

__all__ = ["close"]


def _feed(table: SignatureTable, states: list[int], sids: list[int],
          term: int) -> int | None:
    """Feed ``term`` to the stack (in place, as :func:`ltlkit.grammar._stepping.step` does);
    returns the mask row of the new top, or None when the grammar refuses the token."""
    chain_state, chain_code, goto, origin, size = table.lists()
    depth = table.depth
    q = len(states) - 1
    while True:
        s, u = states[q], states[q - 1]
        code = chain_code[u][s][term]
        states[q] = chain_state[u][s][term]
        if code >= 0:
            break
        if code == -1:
            return None
        rule = -2 - code
        q -= size[rule] - 1
        states[q] = goto[states[q - 1]][origin[rule]]
    del states[q + 1:], sids[q + 1:]
    sids[q] = table.signature(states[q], tuple(sids[q - 1 - j] for j in range(depth)))[0]
    states.append(code)
    sid, row = table.signature(code, tuple(sids[q - j] for j in range(depth)))
    sids.append(sid)
    return row


def close(table: SignatureTable, start_state: int, max_len: int, *, window: int = 1,
          extra: int = 3, limit: int = 200_000) -> bool:
    """Evaluate the signatures reachable within ``max_len`` (``<sos>`` and ``<eos>``
    included) from ``start_state``. True when the closure completed, False when it stopped
    at ``limit`` signatures (the rest stay lazy)."""
    depth, bottom = table.depth, table.bottom
    states = [bottom] * depth + [start_state]
    sids = [0] * depth + [table.root_sid]
    todo = deque([(states, sids, table.root_row, 1)])  # (stack, summary ids, row, length)
    seen = {(tuple(states[-window:]), tuple(sids[-window - extra:]))}
    n_terms = table.n_terms
    while todo:
        states, sids, row, length = todo.popleft()
        remaining = max_len - 1 - length  # formula tokens left before <eos>
        need = table.need_rows[row]
        for term in range(n_terms):
            if need[term] > remaining:
                continue
            st, sd = states.copy(), sids.copy()
            new_row = _feed(table, st, sd, term)
            if new_row is None:
                raise InternalError("internal error: a masked-in token failed to shift")
            key = (tuple(st[-window:]), tuple(sd[-window - extra:]))
            if key not in seen:
                seen.add(key)
                todo.append((st, sd, new_row, length + 1))
        if len(table.need_rows) > limit:
            log.warning("signature closure stopped at %d signatures (limit %d); the rest are "
                        "evaluated lazily", len(table.need_rows), limit)
            table.flush()
            return False
    table.flush()
    log.info("signature closure: %d signatures, %d windows", len(table.need_rows), len(seen))
    return True
