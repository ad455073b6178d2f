"""A small LTLf DFA exported to :class:`~ltlkit._spot.tables.Tables` in a few vectorized steps.

:func:`ltlkit._spot.tables.export` walks Spot's edges and BDD nodes in Python (a few hundred
microseconds for a five-state automaton, more than Spot's translation). For an automaton over
few propositions :func:`export_finite` instead completes it with ``spot.complete`` and prints it
as HOA with *implicit labels* (``to_str("hoa", "i")``): one line per state listing the successor
of every letter in order (letter ``k`` sets proposition ``i`` iff bit ``i`` of ``k`` is set), after
``remove_unused_ap`` drops the propositions no guard reads. That text is the whole successor
table; the rest (renumbering, sorting the propositions, dead and accepting-forever states) is a
few numpy operations and a search over the successor sets.

The tables are the same automaton with the same state numbers (those of
:func:`ltlkit._spot.automata._bfs_numbered`, the added sink last): guards become one minterm per
letter, and the dense successor table :attr:`Tables.letter_dst` comes with them, so the monitor
never evaluates a guard. Verdicts, steps and states are tested identical to the general export.
"""
from __future__ import annotations

import functools
import re

import numpy as np
import spot

from ltlkit._spot.tables import Tables, dead_and_good

__all__ = ["DENSE_APS", "DENSE_CELLS", "bfs_ids", "export_finite"]

#: the dense export takes automata over at most this many propositions ...
DENSE_APS = 6
#: ... and with at most this many (state, letter) pairs, the added sink included
DENSE_CELLS = 4096


def bfs_ids(aut: spot.twa_graph) -> list[int]:
    """The number :func:`~ltlkit._spot.automata._bfs_numbered` gives each state of ``aut``:
    breadth-first from the initial state, each state's successors in the reverse of Spot's
    edge order; unreachable states (none after minimisation) after, in their order."""
    init = aut.get_init_state_number()
    order = [init]
    new_id = {init: 0}
    for s in order:
        for e in reversed(list(aut.out(s))):
            if e.dst not in new_id:
                new_id[e.dst] = len(order)
                order.append(e.dst)
    n = aut.num_states()
    if len(order) < n:
        for s in range(n):
            new_id.setdefault(s, len(new_id))
    return [new_id[s] for s in range(n)]


def export_finite(aut: spot.twa_graph, text: str, new_id: list[int] | None) -> Tables | None:
    """The ``finite`` :class:`Tables` of the DFA ``aut`` (``spot.to_finite``'s output) with its
    states renumbered by ``new_id`` (None: as :func:`bfs_ids` would, for an automaton whose
    edges Spot lists by ascending destination, one per destination, as ``merge_edges`` leaves
    them), or None when it is too large for this path (more than :data:`DENSE_APS`
    propositions or :data:`DENSE_CELLS` cells) or not in the expected form (the caller then
    uses :func:`ltlkit._spot.tables.export`)."""
    n = aut.num_states()
    if len(aut.ap()) > DENSE_APS or (n + 1) << len(aut.ap()) > DENSE_CELLS:
        return None
    complete = bool(spot.is_complete(aut))
    # a copy (complete() makes one): the propositions no guard reads are dropped from it, as
    # export() leaves them out, and the caller's automaton (maybe cached) is left as it is
    full = spot.make_twa_graph(aut, spot.twa_prop_set.all()) if complete else spot.complete(aut)
    n_total = n + (not complete)
    if full.num_states() != n_total:  # complete() reused a state as its sink
        return None
    full.remove_unused_ap()
    letters = 1 << len(full.ap())
    parsed = _parse_implicit(str(full.to_str("hoa", "i")), n_total, letters)
    if parsed is None:
        return None
    flat, marked, names = parsed                        # (n_total, 2^m) successors
    succ = [set(row) for row in flat.tolist()]
    init = aut.get_init_state_number()
    ids = _bfs_from_rows(succ, init, n) if new_id is None else new_id + [n] * (not complete)
    dead, good = dead_and_good(succ, marked)
    if ids != list(range(n_total)):
        order = sorted(range(n_total), key=ids.__getitem__)              # new -> old
        flat = np.array(ids, dtype=np.int64).take(flat.take(order, axis=0))
        marked, dead, good = ([row[s] for s in order] for row in (marked, dead, good))
    flags = np.array(marked + dead + good, dtype=bool).reshape(3, n_total)  # accepting, dead, good
    aps, dst = _sorted_aps(flat, names)                                  # (n_total, 2^m)
    sink = n if not complete else -1
    color = (dst == sink).astype(np.int64) if sink >= 0 else np.zeros_like(dst)
    var, low, high, roots = _minterms(len(aps))
    return Tables(kind="finite", formula=text, aps=aps, initial=ids[init],
                  node_var=var, node_low=low, node_high=high, guard_root=roots,
                  edge_guard=_letter_guards(n_total, letters), edge_dst=dst, edge_color=color,
                  sink=sink, accepting=flags[0], dead=flags[1], good=flags[2],
                  letter_dst=np.ascontiguousarray(dst.T),
                  letter_color=np.ascontiguousarray(color.T))


@functools.lru_cache(maxsize=64)
def _letter_guards(n: int, letters: int) -> np.ndarray:
    """``(n, letters)``: edge ``l`` of every state carries minterm guard ``l`` (shared,
    read-only)."""
    out = np.repeat(np.arange(letters)[None, :], n, axis=0)
    out.flags.writeable = False
    return out


def _bfs_from_rows(succ: list[set[int]], init: int, n: int) -> list[int]:
    """:func:`bfs_ids` (the added sink, state ``n`` when there is one, kept last) from the
    successor sets, for edges listed by ascending destination: each state's successors are
    visited in descending order."""
    order = [init]
    new_id = {init: 0}
    for s in order:
        for d in sorted(succ[s], reverse=True):
            if d not in new_id and d < n:
                new_id[d] = len(order)
                order.append(d)
    for s in range(len(succ)):
        new_id.setdefault(s, len(new_id))
    return [new_id[s] for s in range(len(succ))]


def _parse_implicit(hoa: str, n: int,
                    letters: int) -> tuple[np.ndarray, list[bool], list[str]] | None:
    """The successors ``(n, letters)``, state marks and propositions in the HOA's numbering
    (bit i of a letter = proposition i; not always ``aut.ap()``'s order) of Spot's
    implicit-label HOA for a complete deterministic automaton with state-based Büchi marks
    (one ``State:`` line and one line of successors per state); None for any other form."""
    head, sep, body = hoa.partition("--BODY--\n")
    everything = "Acceptance: 0 t" in head
    if not sep or "implicit-labels" not in head or not (everything
                                                       or "Acceptance: 1 Inf(0)" in head):
        return None
    at = head.find("\nAP: ")
    ap_line = head[at + 1:head.index("\n", at + 1)] if at >= 0 else "AP: 0"
    names = (ap_line.split('"')[1::2] if "\\" not in ap_line
             else [_unquote(q) for q in _QUOTED.findall(ap_line)])
    lines = body.split("\n")
    if len(names) != int(ap_line.split()[1]) or len(lines) < 2 * n + 1 or (
            lines[2 * n] != "--END--"):
        return None
    heads = lines[0:2 * n:2]
    if any(h != f"State: {s}" and h != f"State: {s} {{0}}" for s, h in enumerate(heads)):
        return None
    try:
        flat = np.fromstring(" ".join(lines[1:2 * n:2]), dtype=np.int64, sep=" ")
    except ValueError:  # marks on transitions
        return None
    if flat.shape[0] != n * letters:
        return None
    return flat.reshape(n, letters), [everything or h.endswith("}") for h in heads], names


_QUOTED = re.compile(r'"((?:[^"\\]|\\.)*)"')


def _unquote(text: str) -> str:
    """A HOA string's content (``\\"`` and ``\\\\`` escapes)."""
    return re.sub(r"\\(.)", r"\1", text)


def _sorted_aps(dst: np.ndarray, names: list[str]) -> tuple[tuple[str, ...], np.ndarray]:
    """The propositions sorted, and ``dst (n, 2^m)`` (bit i of a letter = ``names[i]``)
    re-indexed by letter codes over them (bit j = ``aps[j]``)."""
    aps = tuple(sorted(names))
    if list(aps) == names:
        return aps, dst
    return aps, dst[:, _letter_order(tuple(names.index(a) for a in aps))]


@functools.lru_cache(maxsize=1024)
def _letter_order(old_bit: tuple[int, ...]) -> np.ndarray:
    """``(2^m,)``: the old code of each new letter code, new bit j being old bit
    ``old_bit[j]`` (shared, read-only)."""
    m = len(old_bit)
    new = (np.arange(1 << m)[:, None] >> np.arange(m)) & 1               # (2^m, m)
    out = new @ (1 << np.array(old_bit, dtype=np.int64))
    out.flags.writeable = False
    return out


@functools.lru_cache(maxsize=DENSE_APS + 1)
def _minterms(m: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """A BDD node table whose guard ``l`` holds exactly on letter ``l`` (bit j = ap j): one
    chain of ``m`` nodes per letter, the node reading bit ``m-1`` first in the table (one table
    per ``m``, shared and read-only)."""
    letters = 1 << m
    if m == 0:
        out = np.zeros(2, dtype=np.int64), np.array([0, 1]), np.array([0, 1]), np.array([1])
        for a in out:
            a.flags.writeable = False
        return out
    ell = np.arange(letters)[:, None]                                    # (L, 1)
    j = (m - 1 - np.arange(m))[None, :]                                  # (1, m): bit read
    index = 2 + ell * m + (m - 1 - j)                                    # (L, m)
    nxt = np.where(j < m - 1, index - 1, 1)
    bit = (ell >> j) & 1
    var = np.concatenate([[0, 0], np.broadcast_to(j, index.shape).ravel()])
    low = np.concatenate([[0, 1], np.where(bit == 0, nxt, 0).ravel()])
    high = np.concatenate([[0, 1], np.where(bit == 1, nxt, 0).ravel()])
    out = var, low, high, index[:, -1].copy()
    for a in out:
        a.flags.writeable = False
    return out

