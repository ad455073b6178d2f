"""Formula-level calls into Spot: conversion, equivalence, implication, classification.

Functions take and return Spot-syntax text (or ``spot.formula`` objects where named so), so
the rest of ltlkit never touches the ``spot`` module.  Semantics: ``"infinite"`` is LTL over
infinite words (Spot's own); ``"finite"`` is LTLf, through ``spot.from_ltlf`` with a fresh
helper proposition (:func:`fresh_ap`: ``alive``, or ``_alive``, ... when the formula has one).
"""
from __future__ import annotations

import functools
import logging
from typing import Literal

import spot

from ltlkit._spot.limits import IN_PROCESS_LENGTH, MAX_LENGTH, TIME_LIMIT, check_text, run_limited
from ltlkit._types import Logic
from ltlkit.errors import ConfigError, FormulaSyntaxError, TranslationError
from ltlkit.grammar.ast import Atom, Binary, Bounded, Const, NextN, Node, Unary, children

__all__ = [
    "CLASS_NAMES",
    "Logic",
    "classes",
    "classification",
    "equivalent",
    "fresh_ap",
    "implies",
    "infix_reading",
    "mp_class",
    "spot_text",
    "to_spot",
]

log = logging.getLogger(__name__)


# spot.mp_class letters (Manna-Pnueli hierarchy) -> ltlkit's names
CLASS_NAMES = {
    "B": "safety guarantee",  # both a safety and a guarantee (co-safety) property
    "S": "safety",
    "G": "guarantee",
    "O": "obligation",
    "P": "persistence",
    "R": "recurrence",
    "T": "reactivity",
}
_WIDE_NAMES = {"S": "safety", "G": "guarantee", "O": "obligation", "P": "persistence",
               "R": "recurrence", "T": "reactivity"}


@functools.lru_cache(maxsize=4096)
def to_spot(text: str) -> spot.formula:
    """The ``spot.formula`` for Spot-syntax ``text`` (infix only, errors not recovered; text
    longer than :data:`~ltlkit._spot.limits.MAX_TEXT_LENGTH` raises FormulaError)."""
    check_text(text)
    parsed = spot.parse_infix_psl(text)
    if parsed.errors or parsed.f is None:
        raise FormulaSyntaxError("Spot cannot parse this formula", text=text)
    return parsed.f


_F = spot.formula
_STRONG_X = spot.formula("X[!]p").kind()  # the Python bindings do not export op::strong_X
_UNARY = {"!": _F.Not, "X": _F.X, "F": _F.F, "G": _F.G,
          "X[!]": lambda f: _F.unop(_STRONG_X, f)}
_BINARY = {"xor": _F.Xor, "->": _F.Implies, "<->": _F.Equiv,
           "U": _F.U, "R": _F.R, "W": _F.W, "M": _F.M}
_NARY = {"&": _F.And, "|": _F.Or}  # built from a whole chain of operands at once


def _operands(node: Node) -> tuple[Node, ...]:
    """The subformulas Spot builds ``node`` from: its children, or for a chain of ``&`` (or
    ``|``) all the chain's operands, left to right. One n-ary ``And`` of n operands is linear;
    n nested binary ones are quadratic (Spot copies and sorts the flattened operands at every
    link: 43 s for ``p0 & ... & p4999``)."""
    if not (isinstance(node, Binary) and node.op in _NARY):
        return children(node)
    out: list[Node] = []
    stack: list[Node] = [node]
    while stack:
        current = stack.pop()
        if isinstance(current, Binary) and current.op == node.op:
            stack.extend((current.right, current.left))
        else:
            out.append(current)
    return tuple(out)


def _build(node: Node, kids: list[spot.formula]) -> spot.formula:
    if isinstance(node, Const):
        return _F.tt() if node.value else _F.ff()
    if isinstance(node, Atom):
        return _F.ap(node.name)
    if isinstance(node, Binary):
        if node.op in _NARY:
            return _NARY[node.op](kids)
        return _BINARY[node.op](kids[0], kids[1])
    if isinstance(node, Unary):
        return _UNARY[node.op](kids[0])
    step = _STRONG_X if node.strong else spot.op_X  # type: ignore[union-attr]
    if isinstance(node, NextN):
        return _F.nested_unop_range(step, spot.op_Or, node.n, node.n, kids[0])
    assert isinstance(node, Bounded)
    hi = _F.unbounded() if node.hi is None else node.hi
    join = spot.op_Or if node.op == "F" else spot.op_And
    return _F.nested_unop_range(step, join, node.lo, hi, kids[0])


def node_to_spot(node: Node) -> spot.formula:
    """The ``spot.formula`` of an ltlkit AST, built with Spot's constructors (no text)."""
    done: list[spot.formula] = []
    stack: list[tuple[Node, bool]] = [(node, False)]
    while stack:
        current, ready = stack.pop()
        kids = _operands(current)
        if kids and not ready:
            stack.append((current, True))
            stack.extend((child, False) for child in reversed(kids))
            continue
        args = done[len(done) - len(kids):] if kids else []
        del done[len(done) - len(kids):]
        done.append(_build(current, args))
    return done[0]


def infix_reading(text: str) -> str | None:
    """Spot's reading of ``text`` in its infix syntax (its ``str``), or None if Spot reports
    any error (Spot recovers from some errors; ltlkit counts those as rejections). Text longer
    than :data:`~ltlkit._spot.limits.MAX_TEXT_LENGTH` raises FormulaError."""
    check_text(text)
    parsed = spot.parse_infix_psl(text)
    if parsed.errors or parsed.f is None:
        return None
    return str(parsed.f)


def spot_text(formula: spot.formula, syntax: Literal["spot", "spin", "lbt"] = "spot", *,
              full_parens: bool = False) -> str:
    """Spot's printing of ``formula`` in one of its syntaxes.

    With ``full_parens`` every operand is parenthesised: ``F(ridge)``, where plain Spot
    printing fuses ``F ridge`` into ``Fridge``, which reads back the same but looks like a name.
    """
    return formula.to_str(syntax, full_parens)


#: base name of the helper proposition ``spot.from_ltlf`` adds (made fresh by :func:`fresh_ap`)
HELPER_AP = "alive"


def fresh_ap(*formulas: spot.formula, base: str = HELPER_AP) -> str:
    """A proposition name that occurs in none of ``formulas``: ``base``, else ``base`` with
    as many leading underscores as needed (``_alive``, ``__alive``, ...).

    Every helper proposition ltlkit hands to Spot (the ``alive`` of ``spot.from_ltlf`` and
    ``spot.to_finite``) goes through here, so a user's proposition of the same name keeps its
    meaning.
    """
    used: set[str] = set()
    for f in formulas:
        used.update(ap.ap_name() for ap in spot.atomic_prop_collect(f))
    name = base
    while name in used:
        name = "_" + name
    return name


def _under(semantics: Logic, *formulas: spot.formula) -> list[spot.formula]:
    if semantics == "infinite":
        return list(formulas)
    if semantics == "finite":
        alive = fresh_ap(*formulas)
        return [spot.from_ltlf(f, alive) for f in formulas]
    raise ConfigError(f"semantics must be 'infinite' or 'finite', got {semantics!r}")


def equivalent(a: str, b: str, semantics: Logic = "infinite") -> bool:
    """True if the two formulas have the same models under ``semantics``."""
    fa, fb = _under(semantics, to_spot(a), to_spot(b))
    return bool(spot.are_equivalent(fa, fb))


def implies(a: str, b: str, semantics: Logic = "infinite") -> bool:
    """True if every model of ``a`` is a model of ``b`` under ``semantics``."""
    fa, fb = _under(semantics, to_spot(a), to_spot(b))
    return bool(spot.language_containment_checker().contained(fa, fb))


# every class a formula of the most specific class (the letter) belongs to, most specific first
_WIDER = {"B": "GSOPRT", "S": "SOPRT", "G": "GOPRT", "O": "OPRT", "P": "PT", "R": "RT",
          "T": "T"}


@functools.lru_cache(maxsize=1024)
def mp_class(text: str) -> str:
    """Spot's Manna-Pnueli class letter: B S G O P R T (``spot.mp_class``).

    Spot classifies by building deterministic automata, exponential in the formula for some
    (``F p0 & ... & F p11``: 2^12 states), so the work is bounded: TranslationError for a
    formula over :data:`~ltlkit._spot.limits.MAX_LENGTH` nodes, or when Spot needs more than
    :data:`~ltlkit._spot.limits.TIME_LIMIT` seconds.
    """
    formula = to_spot(text)
    length = spot.length(formula)
    if length > MAX_LENGTH:
        raise TranslationError(f"formula too large to classify ({length} > {MAX_LENGTH} nodes, "
                               "MAX_LENGTH)")
    letter = run_limited(lambda: str(spot.mp_class(formula)).encode(), "classify the formula",
                         TIME_LIMIT, in_process=length <= IN_PROCESS_LENGTH).decode()
    if letter not in _WIDER:
        raise TranslationError(f"unexpected class {letter!r} from spot.mp_class")
    return letter


def classification(text: str) -> str:
    """The most specific class name, as Spot reports it (see :data:`CLASS_NAMES`)."""
    return CLASS_NAMES[mp_class(text)]


def classes(text: str) -> tuple[str, ...]:
    """Every class of the hierarchy the formula belongs to, most specific first (derived from
    :func:`mp_class`: the hierarchy is fixed, so Spot need not classify twice)."""
    return tuple(_WIDE_NAMES[c] for c in _WIDER[mp_class(text)])


def simplify(formula: spot.formula) -> spot.formula:
    """Spot's default LTL simplification (``tl_simplifier``): an equivalent formula, often
    shorter (``G !a & G !b`` → ``G(!a & !b)``)."""
    return spot.tl_simplifier().simplify(formula)
