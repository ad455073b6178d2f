"""Formula-level calls into Spot: conversion, equivalence, implication, classification.

Functions take and return Spot-syntax text (or ``spot.formula`` objects where named so), so
the rest of ltlkit never touches the ``spot`` module.  Semantics: ``"infinite"`` is LTL over
infinite words (Spot's own); ``"finite"`` is LTLf, through ``spot.from_ltlf`` with a fresh
``alive`` proposition.
"""
from __future__ import annotations

import functools
import logging
from typing import Literal

import spot

from ltlkit.errors import FormulaSyntaxError
from ltlkit.grammar.ast import Atom, Binary, Bounded, Const, NextN, Node, Unary, children

__all__ = [
    "CLASS_NAMES",
    "Semantics",
    "classes",
    "classification",
    "equivalent",
    "implies",
    "infix_reading",
    "mp_class",
    "spot_text",
    "to_spot",
]

log = logging.getLogger(__name__)

Semantics = Literal["infinite", "finite"]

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
    """The ``spot.formula`` for Spot-syntax ``text`` (infix only, errors not recovered)."""
    parsed = spot.parse_infix_psl(text)
    if parsed.errors or parsed.f is None:
        raise FormulaSyntaxError("Spot cannot parse this formula", text=text)
    return parsed.f


_F = spot.formula
_STRONG_X = spot.formula("X[!]p").kind()  # the Python bindings do not export op::strong_X
_UNARY = {"!": _F.Not, "X": _F.X, "F": _F.F, "G": _F.G,
          "X[!]": lambda f: _F.unop(_STRONG_X, f)}
_BINARY = {"&": lambda a, b: _F.And([a, b]), "|": lambda a, b: _F.Or([a, b]),
           "xor": _F.Xor, "->": _F.Implies, "<->": _F.Equiv,
           "U": _F.U, "R": _F.R, "W": _F.W, "M": _F.M}


def _build(node: Node, kids: list[spot.formula]) -> spot.formula:
    if isinstance(node, Const):
        return _F.tt() if node.value else _F.ff()
    if isinstance(node, Atom):
        return _F.ap(node.name)
    if isinstance(node, Binary):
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
        kids = children(current)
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
    any error (Spot recovers from some errors; ltlkit counts those as rejections)."""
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


def _fresh_alive(*formulas: spot.formula) -> str:
    used: set[str] = set()
    for f in formulas:
        used.update(ap.ap_name() for ap in spot.atomic_prop_collect(f))
    name = "alive"
    while name in used:
        name = "_" + name
    return name


def _under(semantics: Semantics, *formulas: spot.formula) -> list[spot.formula]:
    if semantics == "infinite":
        return list(formulas)
    if semantics == "finite":
        alive = _fresh_alive(*formulas)
        return [spot.from_ltlf(f, alive) for f in formulas]
    raise ValueError(f"semantics must be 'infinite' or 'finite', got {semantics!r}")


def equivalent(a: str, b: str, semantics: Semantics = "infinite") -> bool:
    """True if the two formulas have the same models under ``semantics``."""
    fa, fb = _under(semantics, to_spot(a), to_spot(b))
    return bool(spot.are_equivalent(fa, fb))


def implies(a: str, b: str, semantics: Semantics = "infinite") -> bool:
    """True if every model of ``a`` is a model of ``b`` under ``semantics``."""
    fa, fb = _under(semantics, to_spot(a), to_spot(b))
    return bool(spot.language_containment_checker().contained(fa, fb))


@functools.lru_cache(maxsize=1024)
def mp_class(text: str) -> str:
    """Spot's Manna-Pnueli class letter: B S G O P R T (``spot.mp_class``)."""
    return str(spot.mp_class(to_spot(text)))


def classification(text: str) -> str:
    """The most specific class name, as Spot reports it (see :data:`CLASS_NAMES`)."""
    return CLASS_NAMES[mp_class(text)]


def classes(text: str) -> tuple[str, ...]:
    """Every class of the hierarchy the formula belongs to, most specific first."""
    letters = str(spot.mp_class(to_spot(text), "w"))
    return tuple(_WIDE_NAMES[c] for c in letters if c in _WIDE_NAMES)
