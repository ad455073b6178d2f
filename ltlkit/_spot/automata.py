"""Spot translations for the monitor, exported to explicit numpy tables.

Two deterministic automata serve the three semantics of :class:`ltlkit.monitor.Monitor`:

- ``finite`` (LTLf): ``spot.from_ltlf(f)`` rewrites ``f`` over an extra ``alive`` proposition;
  ``spot.translate(..., 'deterministic', 'sbacc')`` then gives a weak deterministic Büchi
  automaton (the rewritten formula is an obligation, so Spot's WDBA minimisation applies and
  the result is the minimal deterministic one), and ``spot.to_finite`` drops ``alive`` and makes
  the states with a ``!alive`` exit accepting: a DFA over finite words. As in Spot, ``X`` is the
  weak next (true at the last step) and ``X[!]`` the strong next. Chosen over a lazy subset
  construction because Spot's determinisation and minimisation happen once, at compile time;
  Spot 2.13's ``ltlf_to_mtdfa`` is not exposed by every build of the Python bindings.
- ``lasso`` and ``rv``: ``spot.translate(f, 'deterministic', 'complete', 'parity min even',
  'colored')``: every edge carries exactly one colour and a run is accepting iff the least
  colour seen infinitely often is even. On a deterministic complete automaton the language
  from a state is empty iff no accepting SCC is reachable, and universal iff the automaton
  with the complemented acceptance is empty there.

Guards are exported as one shared table of BDD nodes over the propositions the automaton
actually reads, so a formula over 20+ propositions never needs a table of all 2^n letters:
the monitor evaluates the nodes vectorized over the distinct letters of a batch.
"""
from __future__ import annotations

import functools
import logging
import os
import select
import signal
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
import spot
from spot import buddy

from ltlkit.errors import FormulaSyntaxError, TranslationError

__all__ = ["MAX_STATES", "Tables", "compile_tables", "formula_aps", "parse", "render", "uses_next"]

log = logging.getLogger(__name__)

Kind = Literal["finite", "parity"]
#: automata larger than this (states) are refused with TranslationError
MAX_STATES = 5000
#: formulas larger than this (Spot's length: nodes of the syntax tree) are refused
MAX_LENGTH = 400
#: seconds Spot may spend on one translation before TranslationError
TIME_LIMIT = 10.0
#: formulas up to this length translate in-process (no fork, no time limit needed)
IN_PROCESS_LENGTH = 20
#: limit handed to Spot's determinisation (spot-x: det-max-states / det-max-edges)
_XARGS = f"det-max-states={MAX_STATES},det-max-edges={20 * MAX_STATES}"


@dataclass(frozen=True, eq=False)
class Tables:
    """A deterministic automaton as numpy arrays (no Spot object inside).

    States are ``0 .. n_states-1``; when the Spot automaton is incomplete the last state is an
    added rejecting ``sink`` taken whenever no edge matches. Guards are BDDs over ``aps``
    stored as shared nodes: node 0 is false, node 1 true, node ``k >= 2`` reads
    ``aps[node_var[k]]`` and goes to ``node_high[k]`` when true, ``node_low[k]`` when false;
    children always precede parents. ``edge_*`` are padded with ``-1`` guards.
    """

    kind: Kind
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

    @functools.cached_property
    def status(self) -> np.ndarray:
        """(n,) int8: 1 every continuation satisfies, -1 none does, 0 undecided."""
        return np.where(self.good, 1, np.where(self.dead, -1, 0)).astype(np.int8)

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


def parse(text: str) -> spot.formula:
    """Parse Spot-syntax LTL text; raises FormulaSyntaxError with the column of the error."""
    try:
        formula = spot.formula(text)
    except SyntaxError as exc:  # Spot's message: ">>> text", a caret line, the reason
        lines = [line for line in str(exc).splitlines() if line.strip()]
        carets = [line for line in lines if line.lstrip().startswith("^")]
        column = len(carets[0]) - len(carets[0].lstrip()) - 3 if carets else 1
        reasons = [line for line in lines if not line.startswith(">>>") and line not in carets]
        raise FormulaSyntaxError(reasons[0] if reasons else "cannot parse formula", text=text,
                                 column=max(column, 1)) from None
    if not formula.is_ltl_formula():
        raise FormulaSyntaxError("not an LTL formula (PSL/SERE operators are not supported)",
                                 text=text)
    return formula


def formula_aps(text: str) -> tuple[str, ...]:
    """The atomic propositions of a formula, sorted."""
    return tuple(sorted(str(ap) for ap in spot.atomic_prop_collect(parse(text))))


@functools.lru_cache(maxsize=1024)
def uses_next(text: str) -> bool:
    """Whether the formula has a next operator (``X`` or ``X[!]``), whose finite-trace
    meaning (weak / strong at the last step) a verdict should mention."""
    def visit(f: spot.formula) -> bool:
        return f.kindstr() in ("X", "strong_X") or any(visit(child) for child in f)

    return visit(parse(text))


def _check_length(formula: spot.formula) -> None:
    if spot.length(formula) > MAX_LENGTH:
        raise TranslationError(f"formula too large to translate ({spot.length(formula)} > "
                               f"{MAX_LENGTH} nodes): {formula}")


def _translate(formula: spot.formula, *options: str) -> spot.twa_graph:
    _check_length(formula)
    start = time.perf_counter()
    aut = spot.translate(formula, *options, xargs=_XARGS)
    seconds = time.perf_counter() - start
    log.debug("translated %s (%s) in %.3f s: %d states", formula, options, seconds,
              aut.num_states())
    if not aut.is_deterministic():
        raise TranslationError(f"Spot could not build a deterministic automaton within "
                               f"{MAX_STATES} states for {formula}")
    if aut.num_states() > MAX_STATES:
        raise TranslationError(f"automaton for {formula} has {aut.num_states()} states "
                               f"(limit {MAX_STATES})")
    return aut


def _finite_aut(text: str) -> spot.twa_graph:
    aut = _translate(spot.from_ltlf(parse(text), "alive"), "deterministic", "sbacc")
    return spot.to_finite(aut, "alive")


def _parity_aut(text: str) -> spot.twa_graph:
    aut = _translate(parse(text), "deterministic", "complete", "parity min even", "colored")
    ok, is_max, is_odd = aut.acc().is_parity()
    if not ok or is_max or is_odd:
        raise TranslationError(f"unexpected acceptance {aut.get_acceptance()} for {text}")
    return aut


def _buchi_aut(text: str) -> spot.twa_graph:
    formula = parse(text)
    _check_length(formula)
    return spot.translate(formula, "buchi", "sbacc", "small")


@functools.lru_cache(maxsize=256)
def finite_automaton(text: str, time_limit: float = TIME_LIMIT) -> spot.twa_graph:
    """The LTLf DFA (state-based finite acceptance, possibly incomplete) for ``text``."""
    parse(text)  # syntax errors are raised here, not in the worker
    return _limited(_finite_aut, text, time_limit)


@functools.lru_cache(maxsize=256)
def parity_automaton(text: str, time_limit: float = TIME_LIMIT) -> spot.twa_graph:
    """The deterministic complete colored parity-min-even automaton for ``text`` (ω-words)."""
    parse(text)
    return _limited(_parity_aut, text, time_limit)


@functools.lru_cache(maxsize=512)
def compile_tables(text: str, kind: Kind, time_limit: float = TIME_LIMIT) -> Tables:
    """Translate once and export to :class:`Tables` (cached per formula text, kind, limit).

    Raises TranslationError when Spot needs more than ``time_limit`` seconds or the automaton
    exceeds :data:`MAX_STATES`.
    """
    if kind == "finite":
        aut = finite_automaton(text, time_limit)
    elif kind == "parity":
        aut = parity_automaton(text, time_limit)
    else:
        raise ValueError(f"unknown automaton kind {kind!r}")
    return _export(aut, text, kind)


def _limited(work: Callable[[str], spot.twa_graph], text: str,
             time_limit: float) -> spot.twa_graph:
    """``work(text)`` (a translation) under a wall-clock limit.

    Spot's C++ cannot be interrupted from Python, so on POSIX the translation runs in a forked
    child that is killed at the deadline; elsewhere it runs in-process (size limits only).
    Formulas of at most :data:`IN_PROCESS_LENGTH` nodes, which Spot translates in
    milliseconds, run in-process: the fork would cost more than the translation.
    """
    if not hasattr(os, "fork") or spot.length(parse(text)) <= IN_PROCESS_LENGTH:
        return work(text)
    read_fd, write_fd = os.pipe()
    pid = os.fork()
    if pid == 0:  # child: translate, send "ok\n<hoa>" or "error\n<message>", exit at once
        os.close(read_fd)
        try:
            payload = b"ok\n" + str(work(text).to_str("hoa")).encode()
        except BaseException as exc:  # noqa: BLE001 - reported to the parent as text
            payload = b"error\n" + str(exc).encode()
        with os.fdopen(write_fd, "wb") as pipe:
            pipe.write(payload)
        os._exit(0)
    os.close(write_fd)
    chunks: list[bytes] = []
    deadline = time.monotonic() + time_limit
    try:
        while True:
            left = deadline - time.monotonic()
            if left <= 0 or not select.select([read_fd], [], [], left)[0]:
                raise TranslationError(f"Spot did not translate {text} within {time_limit:g} s")
            data = os.read(read_fd, 1 << 16)
            if not data:
                break
            chunks.append(data)
    finally:
        os.close(read_fd)
        os.kill(pid, signal.SIGKILL)  # harmless if it has already exited (not yet reaped)
        os.waitpid(pid, 0)
    status, _, body = b"".join(chunks).partition(b"\n")
    if status != b"ok":
        raise TranslationError(body.decode() or f"Spot failed to translate {text}")
    return spot.automaton(body.decode())


def _bdd_nodes(aut: spot.twa_graph, guards: list) -> tuple[tuple[str, ...], np.ndarray,
                                                           np.ndarray, np.ndarray, list[int]]:
    """Shared BDD node table for ``guards``; node var indices refer to the used APs."""
    bdd_dict = aut.get_dict()
    name_of = {bdd_dict.varnum(ap): str(ap) for ap in aut.ap()}
    nodes: list[tuple[int, int, int]] = [(-1, 0, 0), (-1, 1, 1)]
    memo: dict[int, int] = {}

    def visit(b) -> int:  # iterative post-order would be longer; BDD depth <= number of APs
        if b == buddy.bddfalse:
            return 0
        if b == buddy.bddtrue:
            return 1
        key = b.id()
        if key not in memo:
            low = visit(buddy.bdd_low(b))
            high = visit(buddy.bdd_high(b))
            nodes.append((buddy.bdd_var(b), low, high))
            memo[key] = len(nodes) - 1
        return memo[key]

    roots = [visit(g) for g in guards]
    used = sorted({name_of[var] for var, _, _ in nodes[2:]})
    index = {name: i for i, name in enumerate(used)}
    var = np.array([index[name_of[v]] if v >= 0 else 0 for v, _, _ in nodes], dtype=np.int64)
    low = np.array([lo for _, lo, _ in nodes], dtype=np.int64)
    high = np.array([hi for _, _, hi in nodes], dtype=np.int64)
    return tuple(used), var, low, high, roots


def _export(aut: spot.twa_graph, text: str, kind: Kind) -> Tables:
    n = aut.num_states()
    guard_ids: dict[int, int] = {}
    guards: list = []
    out: list[list[tuple[int, int, int]]] = [[] for _ in range(n)]
    partial = np.zeros(n, dtype=bool)  # states where some letter has no edge
    for s in range(n):
        covered = buddy.bddfalse
        for e in aut.out(s):
            if e.cond.id() not in guard_ids:
                guard_ids[e.cond.id()] = len(guards)
                guards.append(e.cond)
            colors = list(e.acc.sets())
            out[s].append((guard_ids[e.cond.id()], e.dst, colors[0] if colors else 0))
            covered = covered | e.cond
        partial[s] = covered != buddy.bddtrue
    incomplete = bool(partial.any())
    aps, var, low, high, roots = _bdd_nodes(aut, guards)
    sink = n if incomplete else -1
    n_total = n + int(incomplete)
    width = max([len(o) for o in out] + [1])
    edge_guard = np.full((n_total, width), -1, dtype=np.int64)
    edge_dst = np.zeros((n_total, width), dtype=np.int64)
    edge_color = np.zeros((n_total, width), dtype=np.int64)
    for s, edges in enumerate(out):
        for j, (g, d, c) in enumerate(edges):
            edge_guard[s, j], edge_dst[s, j], edge_color[s, j] = g, d, c
    if kind == "finite":
        accepting = np.zeros(n_total, dtype=bool)
        accepting[:n] = [aut.state_is_accepting(s) for s in range(n)]
        graph = [[d for _, d, _ in edges] for edges in out] + ([[]] if incomplete else [])
        if incomplete:
            for state in np.flatnonzero(partial).tolist():
                graph[state].append(sink)
            graph[sink].append(sink)
        dead = ~_can_reach(graph, accepting)
        good = ~_can_reach(graph, ~accepting)
    else:
        accepting = np.zeros(n_total, dtype=bool)
        dead = ~_nonempty_states(aut, complement=False)
        good = ~_nonempty_states(aut, complement=True)
    return Tables(kind=kind, formula=text, aps=aps, initial=int(aut.get_init_state_number()),
                  node_var=var, node_low=low, node_high=high,
                  guard_root=np.array(roots, dtype=np.int64), edge_guard=edge_guard,
                  edge_dst=edge_dst, edge_color=edge_color, sink=sink, accepting=accepting,
                  dead=dead, good=good)


def _can_reach(graph: list[list[int]], target: np.ndarray) -> np.ndarray:
    """States from which some state in ``target`` is reachable (in zero or more steps)."""
    reverse: list[list[int]] = [[] for _ in graph]
    for s, succ in enumerate(graph):
        for d in succ:
            reverse[d].append(s)
    seen = target.copy()
    stack = [int(s) for s in np.flatnonzero(target)]
    while stack:
        s = stack.pop()
        for p in reverse[s]:
            if not seen[p]:
                seen[p] = True
                stack.append(p)
    return seen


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


Render = Literal["hoa", "dot", "text"]


def render(text: str, kind: Literal["buchi", "monitor", "finite"], fmt: Render) -> str:
    """The automaton of ``kind`` for ``text`` printed as HOA, Graphviz dot or plain text.

    ``finite``: the LTLf DFA of ``--semantics finite``; ``monitor``: the deterministic parity
    automaton of ``lasso`` and ``rv``; ``buchi``: a small state-based Büchi automaton.
    """
    if kind == "finite":
        aut = finite_automaton(text)
    elif kind == "monitor":
        aut = parity_automaton(text)
    elif kind == "buchi":
        parse(text)
        aut = _limited(_buchi_aut, text, TIME_LIMIT)
    else:
        raise ValueError(f"unknown automaton kind {kind!r}")
    if fmt == "hoa":
        return aut.to_str("hoa")
    if fmt == "dot":
        return aut.to_str("dot")
    return _as_text(aut, kind)


def _as_text(aut: spot.twa_graph, kind: str) -> str:
    bdd_dict = aut.get_dict()
    lines = [(f"{kind} automaton: {aut.num_states()} states, initial "
             f"{aut.get_init_state_number()}, acceptance "
             f"{'finite (marked states)' if kind == 'finite' else aut.get_acceptance()}")]
    for s in range(aut.num_states()):
        mark = " accepting" if kind == "finite" and aut.state_is_accepting(s) else ""
        lines.append(f"state {s}{mark}:")
        for e in aut.out(s):
            guard = spot.bdd_format_formula(bdd_dict, e.cond)
            colors = "" if kind == "finite" else f"  {{{','.join(map(str, e.acc.sets()))}}}"
            lines.append(f"  [{guard}] -> {e.dst}{colors}")
    return "\n".join(lines)


def graph(text: str, kind: Literal["buchi", "monitor", "finite"]) -> dict[str, Any]:
    """The automaton of ``kind`` as plain data: ``states``, ``initial``, ``accepting`` (state
    ids: finite acceptance, or Büchi-accepting states), ``acceptance`` (Spot's condition text)
    and ``edges`` as ``(src, dst, guard text, acceptance marks)``."""
    if kind == "finite":
        aut = finite_automaton(text)
    elif kind == "monitor":
        aut = parity_automaton(text)
    elif kind == "buchi":
        aut = spot.translate(parse(text), "buchi", "sbacc", "small", xargs=_XARGS)
    else:
        raise ValueError(f"unknown automaton kind {kind!r}")
    bdd_dict = aut.get_dict()
    edges = [(int(s), int(e.dst), str(spot.bdd_format_formula(bdd_dict, e.cond)),
              tuple(int(m) for m in e.acc.sets()))
             for s in range(aut.num_states()) for e in aut.out(s)]
    if kind == "finite":
        accepting = tuple(s for s in range(aut.num_states()) if aut.state_is_accepting(s))
    else:
        accepting = tuple(sorted({src for src, _, _, marks in edges if marks}))
    return {"states": int(aut.num_states()), "initial": int(aut.get_init_state_number()),
            "accepting": accepting, "acceptance": str(aut.get_acceptance()), "edges": edges}
