"""A deterministic Spot automaton exported to explicit numpy tables (:class:`Tables`).

Guards are exported as one shared table of BDD nodes over the propositions the automaton
actually reads, so a formula over 20+ propositions never needs a table of all 2^n letters:
the monitor evaluates the nodes vectorized over the distinct letters of a batch. States keep
Spot's numbers (an added sink comes last), so monitor states match ``ltlkit automaton``.
"""
from __future__ import annotations

import functools
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from typing import Literal

import numpy as np
import spot
from spot import buddy

__all__ = ["TableKind", "Tables", "dead_and_good", "export", "spot_version"]

TableKind = Literal["finite", "parity"]


@dataclass(frozen=True, eq=False)
class Tables:
    """A deterministic automaton as numpy arrays (no Spot object inside).

    States are ``0 .. n_states-1``; when the Spot automaton is incomplete the ``sink`` state
    is an added rejecting one taken whenever no edge matches. Guards are BDDs over ``aps``
    stored as shared nodes: node 0 is false, node 1 true, node ``k >= 2`` reads
    ``aps[node_var[k]]`` and goes to ``node_high[k]`` when true, ``node_low[k]`` when false;
    children always precede parents. ``edge_*`` are padded with ``-1`` guards.
    """

    kind: TableKind
    formula: str
    aps: tuple[str, ...]            # the propositions the guards read, sorted
    initial: int
    node_var: np.ndarray            # (K,) int
    node_low: np.ndarray            # (K,) int
    node_high: np.ndarray           # (K,) int
    guard_root: np.ndarray          # (G,) node ids
    edge_guard: np.ndarray          # (n, E) guard ids, -1 = no edge
    edge_dst: np.ndarray            # (n, E)
    edge_color: np.ndarray          # (n, E) parity colour (0 for finite)
    sink: int                       # state taken when no edge matches (-1: automaton complete)
    accepting: np.ndarray           # (n,) bool: finite acceptance (all False for parity)
    dead: np.ndarray                # (n,) bool: no continuation from here can satisfy
    good: np.ndarray                # (n,) bool: every continuation from here satisfies
    #: (2^m, n) successor of each state on each letter coded over ``aps`` (bit j = aps[j]) and
    #: its colour, when the export computed them (:mod:`ltlkit._spot.dense`); else None
    letter_dst: np.ndarray | None = None
    letter_color: np.ndarray | None = None

    @functools.cached_property
    def status(self) -> np.ndarray:
        """(n,) int8: 1 every continuation satisfies, -1 none does, 0 undecided."""
        return np.where(self.good, 1, np.where(self.dead, -1, 0)).astype(np.int8)

    @functools.cached_property
    def undecided(self) -> np.ndarray:
        """(n,) bool: the states of status 0 (neither dead nor accepting-forever)."""
        return self.status == 0

    @functools.cached_property
    def n_open(self) -> int:
        """When the undecided states are exactly ``0 .. n_open-1`` (as in many small
        automata), their number; -1 otherwise."""
        undecided = self.status == 0
        count = int(undecided.sum())
        return count if undecided[:count].all() else -1

    @property
    def n_states(self) -> int:
        return int(self.edge_dst.shape[0])

    def guards_on(self, letters: np.ndarray) -> np.ndarray:
        """Truth of every guard on letters ``(U, len(aps))`` bool -> ``(G, U)`` bool."""
        n_nodes = self.node_var.shape[0]
        value = np.empty((n_nodes, letters.shape[0]), dtype=bool)  # (K, U)
        value[0] = False
        value[1] = True
        for k in range(2, n_nodes):
            value[k] = np.where(letters[:, self.node_var[k]], value[self.node_high[k]],
                                value[self.node_low[k]])
        return value[self.guard_root]

    def successors(self, guard_truth: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Destination and colour per (letter class, state), from guard truth ``(G, C)``.

        Returns ``dst (C, n)`` and ``color (C, n)``; a state with no matching edge goes to the
        sink with an odd (rejecting) colour.
        """
        n_guards, n_classes = guard_truth.shape
        padded = np.vstack([guard_truth, np.zeros((1, n_classes), dtype=bool)])  # (G+1, C)
        valid = self.edge_guard >= 0                                     # (n, E)
        match = padded[np.where(valid, self.edge_guard, n_guards)]       # (n, E, C)
        hit = match.any(axis=1)                                          # (n, C)
        which = match.argmax(axis=1)                                     # (n, C)
        rows = np.arange(self.n_states)[:, None]
        dst = np.where(hit, self.edge_dst[rows, which], max(self.sink, 0))
        odd = int(self.edge_color.max(initial=0)) | 1
        color = np.where(hit, self.edge_color[rows, which], odd)
        return dst.T.copy(), color.T.copy()                              # (C, n)


def spot_version() -> str:
    """The version of the Spot library that builds the tables (part of cache keys)."""
    return str(spot.version())


def _bdd_nodes(aut: spot.twa_graph, guards: list) -> tuple[tuple[str, ...], np.ndarray,
                                                           np.ndarray, np.ndarray, list[int]]:
    """Shared BDD node table for ``guards``; node var indices refer to the used APs."""
    bdd_dict = aut.get_dict()
    name_of = {bdd_dict.varnum(ap): ap.ap_name() for ap in aut.ap()}
    nodes: list[tuple[int, int, int]] = [(-1, 0, 0), (-1, 1, 1)]
    memo: dict[int, int] = {0: 0, 1: 1}  # BuDDy's ids of false and true

    def visit(b) -> int:  # iterative post-order would be longer; BDD depth <= number of APs
        key = b.id()
        found = memo.get(key)
        if found is None:
            low = visit(buddy.bdd_low(b))
            high = visit(buddy.bdd_high(b))
            nodes.append((buddy.bdd_var(b), low, high))
            found = memo[key] = len(nodes) - 1
        return found

    roots = [visit(g) for g in guards]
    used = sorted({name_of[var] for var, _, _ in nodes[2:]})
    index = {name: i for i, name in enumerate(used)}
    table = np.array(nodes, dtype=np.int64).reshape(-1, 3)                # (K, 3)
    var = np.array([index[name_of[v]] if v >= 0 else 0 for v, _, _ in nodes], dtype=np.int64)
    return tuple(used), var, table[:, 1].copy(), table[:, 2].copy(), roots


def _edges(aut: spot.twa_graph, parity: bool) -> tuple[list, list[int], list[int], list[int],
                                                        list[int]]:
    """Distinct guards and per edge: source, destination, guard id, colour."""
    guard_ids: dict[int, int] = {}
    guards: list = []
    src: list[int] = []
    dst: list[int] = []
    gid: list[int] = []
    color: list[int] = []
    for e in aut.edges():
        cond = e.cond
        key = cond.id()
        g = guard_ids.get(key)
        if g is None:
            g = guard_ids[key] = len(guards)
            guards.append(cond)
        src.append(e.src)
        dst.append(e.dst)
        gid.append(g)
        if parity:
            colors = list(e.acc.sets())
            color.append(colors[0] if colors else 0)
    return guards, src, dst, gid, color


def _partial_states(aut: spot.twa_graph) -> np.ndarray:
    """(n,) bool: states where some letter has no edge."""
    n = aut.num_states()
    if spot.is_complete(aut):
        return np.zeros(n, dtype=bool)
    covered = [buddy.bddfalse] * n
    for e in aut.edges():
        covered[e.src] = covered[e.src] | e.cond
    return np.array([c != buddy.bddtrue for c in covered], dtype=bool)


def export(aut: spot.twa_graph, text: str, kind: TableKind) -> Tables:
    """The :class:`Tables` of a deterministic automaton (finite acceptance on states for
    ``finite``, a complete colored parity-min-even one for ``parity``)."""
    n = aut.num_states()
    guards, src, dst, gid, color = _edges(aut, kind == "parity")
    partial = _partial_states(aut)
    incomplete = bool(partial.any())
    aps, var, low, high, roots = _bdd_nodes(aut, guards)
    sink = n if incomplete else -1
    n_total = n + int(incomplete)
    src_a = np.array(src, dtype=np.int64)                                 # (M,)
    order = np.argsort(src_a, kind="stable")
    counts = np.bincount(src_a, minlength=n_total)                        # (n,)
    starts = np.concatenate([[0], np.cumsum(counts)[:-1]])
    slot = np.arange(len(src)) - starts[src_a[order]]                     # (M,) column
    rows = src_a[order]
    width = max(int(counts.max(initial=0)), 1)
    edge_guard = np.full((n_total, width), -1, dtype=np.int64)
    edge_dst = np.zeros((n_total, width), dtype=np.int64)
    edge_color = np.zeros((n_total, width), dtype=np.int64)
    edge_guard[rows, slot] = np.array(gid, dtype=np.int64)[order]
    edge_dst[rows, slot] = np.array(dst, dtype=np.int64)[order]
    if color:
        edge_color[rows, slot] = np.array(color, dtype=np.int64)[order]
    accepting = np.zeros(n_total, dtype=bool)
    if kind == "finite":
        accepting[:n] = [aut.state_is_accepting(s) for s in range(n)]
        graph: list[list[int]] = [[] for _ in range(n_total)]
        for s, d in zip(src, dst, strict=True):
            graph[s].append(d)
        if incomplete:
            for state in np.flatnonzero(partial).tolist():
                graph[state].append(sink)
            graph[sink].append(sink)
        dead_list, good_list = dead_and_good(graph, accepting.tolist())
        dead, good = np.array(dead_list, dtype=bool), np.array(good_list, dtype=bool)
    else:
        dead = np.ones(n_total, dtype=bool)       # an added sink is rejecting
        good = np.zeros(n_total, dtype=bool)
        dead[:n] = ~_nonempty_states(aut, complement=False)
        good[:n] = ~_nonempty_states(aut, complement=True)
    return Tables(kind=kind, formula=text, aps=aps, initial=int(aut.get_init_state_number()),
                  node_var=var, node_low=low, node_high=high,
                  guard_root=np.array(roots, dtype=np.int64), edge_guard=edge_guard,
                  edge_dst=edge_dst, edge_color=edge_color, sink=sink, accepting=accepting,
                  dead=dead, good=good)


def dead_and_good(graph: Sequence[Iterable[int]],
                  accepting: Sequence[bool]) -> tuple[list[bool], list[bool]]:
    """Per state of a complete DFA: no accepting state is reachable from it in zero or more
    steps (dead), no rejecting one is (good); ``graph[s]``: the successors of ``s``. One
    reverse graph, one backward search from each side."""
    pred: list[list[int]] = [[] for _ in graph]
    for s, row in enumerate(graph):
        for d in row:
            pred[d].append(s)

    def unreachable(side: bool) -> list[bool]:
        stack = [s for s, a in enumerate(accepting) if a == side]
        out = [a != side for a in accepting]
        while stack:
            for p in pred[stack.pop()]:
                if out[p]:
                    out[p] = False
                    stack.append(p)
        return out

    return unreachable(True), unreachable(False)


def _nonempty_states(aut: spot.twa_graph, *, complement: bool) -> np.ndarray:
    """Per state: does some infinite word from there satisfy (or, complemented, violate)?"""
    if complement:
        aut = spot.make_twa_graph(aut, spot.twa_prop_set.all())
        aut.set_acceptance(aut.num_sets(), aut.get_acceptance().complement())
    si = spot.scc_info(aut)
    si.determine_unknown_acceptance()
    live = np.zeros(si.scc_count(), dtype=bool)
    for scc in range(si.scc_count()):  # reverse topological: successors come first
        live[scc] = si.is_accepting_scc(scc) or any(live[d] for d in si.succ(scc))
    result = np.zeros(aut.num_states(), dtype=bool)
    for s in range(aut.num_states()):
        scc = si.scc_of(s)
        result[s] = bool(live[scc]) if 0 <= scc < si.scc_count() else False
    return result
