"""Spot translations for the monitor, exported to explicit numpy tables.

Two deterministic automata serve the three semantics of :class:`ltlkit.monitor.Monitor`:

- ``finite`` (LTLf): ``spot.from_ltlf(f, alive)`` rewrites ``f`` over an extra ``alive``
  proposition (a fresh name, :func:`~ltlkit._spot.formulas.fresh_ap`, when ``f`` has its own);
  the rewritten formula is an obligation, so WDBA minimisation (``spot.minimize_wdba`` of
  Spot's tableau ``ltl_to_tgba_fm``; ``spot.translate(..., 'deterministic', 'sbacc')`` when the
  tableau is large and non-deterministic) gives the minimal weak deterministic Büchi
  automaton, and ``spot.to_finite`` drops ``alive`` and makes
  the states with a ``!alive`` exit accepting: a DFA over finite words. As in Spot, ``X`` is the
  weak next (true at the last step) and ``X[!]`` the strong next. Chosen over a lazy subset
  construction because Spot's determinisation and minimisation happen once, at compile time;
  Spot 2.13's ``ltlf_to_mtdfa`` is not exposed by every build of the Python bindings.
- ``lasso`` and ``rv``: ``spot.translate(f, 'deterministic', 'complete', 'parity min even',
  'colored')``: every edge carries exactly one colour and a run is accepting iff the least
  colour seen infinitely often is even. On a deterministic complete automaton the language
  from a state is empty iff no accepting SCC is reachable, and universal iff the automaton
  with the complemented acceptance is empty there.

The export to numpy (:class:`~ltlkit._spot.tables.Tables`) lives in :mod:`ltlkit._spot.tables`,
and for LTLf DFAs over few propositions in :mod:`ltlkit._spot.dense` (same tables, a fraction of
the cost).
"""
from __future__ import annotations

import functools
import logging
import time
from collections.abc import Callable
from typing import Any, Literal

import spot

from ltlkit._spot.dense import bfs_ids, export_finite
from ltlkit._spot.formulas import HELPER_AP, fresh_ap, node_to_spot
from ltlkit._spot.limits import (
    IN_PROCESS_LENGTH,
    MAX_LENGTH,
    MAX_TEXT_LENGTH,
    TIME_LIMIT,
    check_text,
    run_limited,
)
from ltlkit._spot.tables import TableKind, Tables, export
from ltlkit.errors import ConfigError, FormulaSyntaxError, TranslationError

__all__ = ["IN_PROCESS_LENGTH", "MAX_LENGTH", "MAX_STATES", "MAX_TEXT_LENGTH", "TIME_LIMIT",
           "Tables", "compile_tables", "formula_aps", "parse", "render", "uses_next"]

log = logging.getLogger(__name__)

#: automata larger than this (states) are refused with TranslationError; the limits on
#: formulas (MAX_TEXT_LENGTH, MAX_LENGTH, TIME_LIMIT) are in :mod:`ltlkit._spot.limits`
MAX_STATES = 5000
#: non-deterministic LTLf tableaux up to this many states are determinised by WDBA
#: minimisation directly (at most 2^this subsets); larger ones go through spot.translate
_POWERSET_STATES = 14
#: limit handed to Spot's determinisation (spot-x: det-max-states / det-max-edges)
_XARGS = f"det-max-states={MAX_STATES},det-max-edges={20 * MAX_STATES}"


def parse(text: str) -> spot.formula:
    """Parse LTL text in Spot's infix syntax.

    The fast path is Spot's own infix parser (never its LBT prefix fallback, so ``& a b`` is
    rejected as by :func:`ltlkit.parse`); anything it does not accept cleanly goes through
    ltlkit's Lark grammar, which agrees with Spot on what is a formula (tested
    differentially) and raises :class:`FormulaSyntaxError` with the expected tokens and a
    caret, or returns the Spot reading of a lone word such as ``FG``. Text longer than
    :data:`MAX_TEXT_LENGTH` raises FormulaError before Spot reads it. Not cached: Spot's
    ``translate`` rewrites the formula object it is given in place (``F X a`` becomes ``X F a``,
    equal over infinite words only), so every caller gets an object of its own.
    """
    check_text(text)
    parsed = spot.parse_infix_psl(text)
    formula = parsed.f
    if parsed.errors or formula is None or "{" in text:  # braces: PSL, or a quoted name
        # the Lark grammar (a quarter of a second to import) only for text Spot refuses
        from ltlkit.grammar.parser import parse_with_warnings

        formula = node_to_spot(parse_with_warnings(text)[0])
    if not formula.is_ltl_formula():
        raise FormulaSyntaxError("not an LTL formula (PSL/SERE operators are not supported)",
                                 text=text)
    return formula


def formula_aps(text: str) -> tuple[str, ...]:
    """The atomic propositions of a formula, sorted."""
    return _facts(text)[0]


@functools.lru_cache(maxsize=1024)
def _facts(text: str) -> tuple[tuple[str, ...], int]:
    """The sorted propositions of ``text`` and its Spot length (nodes), from one parse: plain
    values, so caching them shares no Spot object (see :func:`parse`)."""
    formula = parse(text)
    aps = tuple(sorted(ap.ap_name() for ap in spot.atomic_prop_collect(formula)))
    return aps, int(spot.length(formula))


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
    return _bfs_numbered(_finite_dfa(text)[0])


# twice compile_tables' 512: the tables of a formula are built from this entry, so it outlives
# them unless 1,024 other formulas are translated meanwhile (a re-translation after eviction
# may number the states otherwise, and a drawing would then disagree with cached tables)
@functools.lru_cache(maxsize=1024)
def _finite_dfa(text: str) -> tuple[spot.twa_graph, bool]:
    """The minimal LTLf DFA of ``text`` as Spot numbers its states (see :func:`_finite_aut`),
    and whether it comes from WDBA minimisation, whose ``merge_edges`` lists each state's
    edges by ascending destination, one per destination.

    Cached, and shared by the monitor's tables and the drawn automaton, so that both number
    the states alike: Spot's numbering follows the order of the BDD variables, which depends
    on the automata alive in the process."""
    user = parse(text)
    # a user proposition named "alive" keeps its meaning; text without the word (and without
    # escapes) has no proposition of that name, which spares collecting its propositions
    alive = HELPER_AP if HELPER_AP not in text and "\\" not in text else fresh_ap(user)
    formula = spot.from_ltlf(user, alive)
    _check_length(formula)
    # The rewritten formula is always an obligation (a DFA's language followed by !alive^ω),
    # so the minimal WDBA of any automaton for it is the minimal deterministic one: Spot's
    # plain tableau (no formula simplification, the costly part of spot.translate) then
    # WDBA minimisation. The powerset inside can blow up and takes no size limit from
    # Python, so a non-deterministic tableau over _POWERSET_STATES goes through translate.
    tableau = spot.ltl_to_tgba_fm(formula, spot._bdd_dict)
    if tableau.num_states() <= _POWERSET_STATES or tableau.is_deterministic():
        aut = spot.minimize_wdba(tableau)
        if aut.num_states() > MAX_STATES:
            raise TranslationError(f"automaton for {formula} has {aut.num_states()} states "
                                   f"(limit {MAX_STATES})")
        return spot.to_finite(aut, alive), True
    aut = _translate(formula, "deterministic", "sbacc")
    return spot.to_finite(aut, alive), False


def _bfs_numbered(aut: spot.twa_graph) -> spot.twa_graph:
    """``aut`` with its states numbered in breadth-first order from the initial state (as
    spot.translate numbers them; WDBA minimisation numbers them otherwise), so that drawings
    and monitor states read in the order of the formula."""
    n = aut.num_states()
    new_id = bfs_ids(aut)  # minimize_wdba lists edges in the reverse of translate's order
    if new_id == list(range(n)):
        return aut
    out = spot.make_twa_graph(aut.get_dict())
    out.copy_ap_of(aut)
    out.copy_acceptance_of(aut)
    out.prop_copy(aut, spot.twa_prop_set.all())
    out.new_states(n)
    out.set_init_state(0)
    for s in sorted(range(n), key=new_id.__getitem__):
        for e in reversed(list(aut.out(s))):
            out.new_edge(new_id[s], new_id[e.dst], e.cond, e.acc)
    return out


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


def finite_automaton(text: str, time_limit: float = TIME_LIMIT) -> spot.twa_graph:
    """The LTLf DFA (state-based finite acceptance, possibly incomplete) for ``text``.

    Cached per (text, time limit) however the limit is passed, so the monitor's tables and a
    drawing share one translation (two translations may number the states apart)."""
    return _finite_automaton(text, float(time_limit))


@functools.lru_cache(maxsize=256)
def _finite_automaton(text: str, time_limit: float) -> spot.twa_graph:
    parse(text)  # syntax errors are raised here, not in the worker
    return _limited(_finite_aut, text, time_limit)


def parity_automaton(text: str, time_limit: float = TIME_LIMIT) -> spot.twa_graph:
    """The deterministic complete colored parity-min-even automaton for ``text`` (ω-words),
    cached per (text, time limit) as :func:`finite_automaton` is."""
    return _parity_automaton(text, float(time_limit))


@functools.lru_cache(maxsize=256)
def _parity_automaton(text: str, time_limit: float) -> spot.twa_graph:
    parse(text)
    return _limited(_parity_aut, text, time_limit)


@functools.lru_cache(maxsize=512)
def compile_tables(text: str, kind: TableKind, time_limit: float = TIME_LIMIT) -> Tables:
    """Translate once and export to :class:`Tables` (cached per formula text, kind, limit).

    Raises TranslationError when Spot needs more than ``time_limit`` seconds or the automaton
    exceeds :data:`MAX_STATES`.
    """
    if kind == "finite":
        if _facts(text)[1] <= IN_PROCESS_LENGTH:  # as _limited would: in-process
            dfa, merged = _finite_dfa(text)
            tables = export_finite(dfa, text, None if merged else bfs_ids(dfa))
            return tables if tables is not None else export(_bfs_numbered(dfa), text, kind)
        aut = finite_automaton(text, time_limit)
        tables = export_finite(aut, text, list(range(aut.num_states())))
        if tables is not None:
            return tables
    elif kind == "parity":
        aut = parity_automaton(text, time_limit)
    else:
        raise ConfigError(f"kind must be one of 'finite', 'parity', got {kind!r}")
    return export(aut, text, kind)


def _limited(work: Callable[[str], spot.twa_graph], text: str,
             time_limit: float) -> spot.twa_graph:
    """``work(text)`` (a translation) under a wall-clock limit (:func:`run_limited`: a forked
    child that sends the automaton back as HOA). Formulas of at most
    :data:`IN_PROCESS_LENGTH` nodes, which Spot translates in milliseconds, run in-process:
    the fork would cost more than the translation.
    """
    if _facts(text)[1] <= IN_PROCESS_LENGTH:
        return work(text)
    hoa = run_limited(lambda: str(work(text).to_str("hoa")).encode(), f"translate {text}",
                      time_limit)
    return spot.automaton(hoa.decode())


Render = Literal["hoa", "dot", "text"]


def _bad_kind(kind: object) -> str:
    return f"kind must be one of 'finite', 'monitor', 'buchi', got {kind!r}"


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
        raise ConfigError(_bad_kind(kind))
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
        raise ConfigError(_bad_kind(kind))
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
