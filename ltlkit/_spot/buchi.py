"""A (possibly non-deterministic) Büchi automaton for the lasso planner, as numpy tables.

``spot.translate(f, 'buchi', 'small')`` gives transition-based Büchi acceptance (marks on
edges, usually the smaller automaton); with ``'sbacc'`` the acceptance is state-based. Spot
stores state-based acceptance as the same mark on every edge leaving an accepting state, so
both export the same way: one flag per edge, and a run is accepting iff it takes flagged edges
infinitely often. Guards are shared BDD nodes over the propositions the automaton reads, as in
:mod:`ltlkit._spot.tables`, evaluated vectorized on the label classes of a workspace.
"""
from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np
import spot

from ltlkit._spot.automata import _XARGS, MAX_STATES, TIME_LIMIT, _check_length, _limited, parse
from ltlkit._spot.tables import _bdd_nodes
from ltlkit._types import ACCEPTANCES, Acceptance
from ltlkit.errors import ConfigError, TranslationError

__all__ = ["BuchiTables", "buchi_tables"]


@dataclass(frozen=True, eq=False)
class BuchiTables:
    """Edges ``src -> dst`` with a guard and an acceptance flag, ``(M,)`` each (no Spot inside).

    Guard ``g`` holds on a letter when BDD node ``guard_root[g]`` evaluates to true: node 0 is
    false, node 1 true, node ``k >= 2`` reads ``aps[node_var[k]]`` and goes to ``node_high[k]``
    when it is true, ``node_low[k]`` when false; children precede parents.
    """

    formula: str
    acceptance: Acceptance
    aps: tuple[str, ...]  # the propositions the guards read, sorted
    n_states: int
    initial: int
    edge_src: np.ndarray  # (M,) int
    edge_dst: np.ndarray  # (M,) int
    edge_guard: np.ndarray  # (M,) guard ids
    edge_acc: np.ndarray  # (M,) bool: the edge carries the Büchi mark
    node_var: np.ndarray  # (K,) int
    node_low: np.ndarray  # (K,) int
    node_high: np.ndarray  # (K,) int
    guard_root: np.ndarray  # (G,) node ids
    guard_text: tuple[str, ...]  # (G,) each guard as Spot prints it, for messages

    def guards_on(self, letters: np.ndarray) -> np.ndarray:
        """Truth of every guard on ``letters (U, len(aps))`` bool -> ``(G, U)`` bool."""
        value = np.empty((self.node_var.shape[0], letters.shape[0]), dtype=bool)  # (K, U)
        value[0] = False
        value[1] = True
        for k in range(2, self.node_var.shape[0]):
            value[k] = np.where(letters[:, self.node_var[k]], value[self.node_high[k]],
                                value[self.node_low[k]])
        return value[self.guard_root]

    def edges_on(self, letters: np.ndarray) -> np.ndarray:
        """``(M, U)`` bool: edge ``m`` can read letter ``u`` (columns of ``letters`` in
        :attr:`aps` order)."""
        return self.guards_on(letters)[self.edge_guard]


def _translate(text: str, acceptance: Acceptance) -> spot.twa_graph:
    formula = parse(text)
    _check_length(formula)
    options = ("buchi", "small") + (("sbacc",) if acceptance == "state" else ())
    return spot.translate(formula, *options, xargs=_XARGS)


@functools.lru_cache(maxsize=256)
def buchi_tables(text: str, acceptance: Acceptance = "transition",
                 time_limit: float = TIME_LIMIT) -> BuchiTables:
    """The Büchi automaton of ``text`` (ω-words) exported to :class:`BuchiTables`.

    Raises TranslationError past ``time_limit`` seconds or :data:`MAX_STATES` states.
    """
    if acceptance not in ACCEPTANCES:
        raise ConfigError(f"acceptance must be 'transition' or 'state', got {acceptance!r}")
    parse(text)  # syntax errors here, not in a worker
    aut = _limited(functools.partial(_translate, acceptance=acceptance), text, time_limit)
    if aut.num_states() > MAX_STATES:
        raise TranslationError(f"Büchi automaton for {text} has {aut.num_states()} states "
                               f"(limit {MAX_STATES})")
    if aut.num_sets() > 1:  # "buchi" asks Spot for one acceptance set; guard the assumption
        raise TranslationError(f"unexpected acceptance {aut.get_acceptance()} for {text}")
    guard_ids: dict[int, int] = {}
    guards: list = []
    src, dst, gid, acc = [], [], [], []
    for e in aut.edges():
        g = guard_ids.setdefault(e.cond.id(), len(guards))
        if g == len(guards):
            guards.append(e.cond)
        src.append(int(e.src))
        dst.append(int(e.dst))
        gid.append(g)
        acc.append(bool(list(e.acc.sets())))
    aps, var, low, high, roots = _bdd_nodes(aut, guards)
    bdd_dict = aut.get_dict()
    text_of = tuple(str(spot.bdd_format_formula(bdd_dict, g)) for g in guards)
    ints = functools.partial(np.array, dtype=np.int64)
    return BuchiTables(formula=text, acceptance=acceptance, aps=aps,
                       n_states=int(aut.num_states()), initial=int(aut.get_init_state_number()),
                       edge_src=ints(src), edge_dst=ints(dst), edge_guard=ints(gid),
                       edge_acc=np.array(acc, dtype=bool), node_var=var, node_low=low,
                       node_high=high, guard_root=ints(roots), guard_text=text_of)
