"""``Formula``: a parsed LTL formula, its canonical Spot-syntax text and Spot-backed queries.

>>> f = parse("G(request -> F grant)")
>>> str(f), f.aps, f.classification
('G(request -> F grant)', ('grant', 'request'), 'recurrence')

Text is Spot's infix syntax (see ``grammar/ltl.lark``); ``str(f)`` is canonical text that
``spot.formula`` reads back as the same formula.  Under finite-trace semantics (ltlkit's
default for checking) ``X`` is the weak next (true at the last step) and ``X[!]`` the strong
next, as in Spot's LTLf.

:func:`parse` bounds its work: text over :data:`MAX_TEXT_LENGTH` characters, trees over
:data:`MAX_NODES` nodes or nested over :data:`MAX_DEPTH` operators deep raise
:class:`~ltlkit.errors.FormulaError` naming the limit (real specifications are far smaller).
"""
from __future__ import annotations

import functools
import warnings
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

from ltlkit._spot.limits import MAX_TEXT_LENGTH, check_text
from ltlkit.errors import FormulaError
from ltlkit.grammar.ast import (
    Atom,
    Binary,
    Bounded,
    Const,
    NextN,
    Node,
    Unary,
    atoms,
    children,
    walk,
)
from ltlkit.grammar.lexer import LtlWarning
from ltlkit.grammar.parser import parse_with_warnings
from ltlkit.grammar.printer import to_text

if TYPE_CHECKING:  # pragma: no cover
    from ltlkit._types import Logic

__all__ = ["MAX_DEPTH", "MAX_NODES", "MAX_TEXT_LENGTH", "NEXT_NOTE", "Formula", "LtlWarning",
           "parse"]

#: :func:`parse` refuses formulas nested deeper than this (operators inside operators)
MAX_DEPTH = 1_000
#: :func:`parse` refuses formulas whose syntax tree has more nodes than this
MAX_NODES = 5_000

NEXT_NOTE = ("under finite-trace semantics X is the weak next (true at the last step) and "
             "X[!] the strong next (false at the last step)")

_NODE_TYPES = (Const, Atom, Binary, Unary, NextN, Bounded)


@dataclass(frozen=True, repr=False)
class Formula:
    """An LTL formula: an immutable AST (``node``) with canonical text and Spot queries.

    Build one with :func:`parse` or :meth:`coerce`; two formulas are equal when their trees
    are (use :meth:`equivalent` for semantic equality).  ``warnings`` holds the parse-time
    notes (an identifier Spot split into operators) and does not take part in equality.
    """

    node: Node
    warnings: tuple[str, ...] = field(default=(), compare=False, repr=False)

    def __post_init__(self) -> None:
        if not isinstance(self.node, _NODE_TYPES):
            raise FormulaError(f"Formula.node must be an AST node, got "
                               f"{type(self.node).__name__}")

    @classmethod
    def coerce(cls, value: str | Formula | Node) -> Formula:
        """``value`` if it is a Formula, ``parse(value)`` for text, a Formula for an AST node."""
        if isinstance(value, Formula):
            return value
        if isinstance(value, str):
            return parse(value)
        if isinstance(value, _NODE_TYPES):
            return cls(value)
        raise FormulaError(f"expected an LTL formula (str or Formula), got "
                           f"{type(value).__name__}")

    def __str__(self) -> str:
        return self.text

    def __repr__(self) -> str:
        return f"Formula({self.text!r})"

    @functools.cached_property
    def text(self) -> str:
        """Canonical Spot-syntax text (same as ``str(self)``)."""
        return to_text(self.node)

    @property
    def aps(self) -> tuple[str, ...]:
        """Sorted, unique atomic proposition names."""
        return atoms(self.node)

    @property
    def has_next(self) -> bool:
        """True if the formula uses a next step (X, X[!], X[n], F[n:m], G[n:m])."""
        return any(isinstance(n, (NextN, Bounded)) or getattr(n, "op", None) in ("X", "X[!]")
                   for n in walk(self.node))

    # --- Spot bridge -------------------------------------------------------------------
    def to_spot(self) -> Any:
        """The equivalent ``spot.formula`` (built from the tree with Spot's constructors)."""
        from ltlkit._spot import formulas
        return formulas.node_to_spot(self.node)

    @classmethod
    def from_spot(cls, spot_formula: Any) -> Formula:
        """A Formula from a ``spot.formula`` (or anything whose ``str`` is Spot syntax).

        Spot's own printing is read without LtlWarnings (it fuses ``F ridge`` as ``Fridge``
        on purpose); a ``spot.formula`` is printed fully parenthesised first.
        """
        if hasattr(spot_formula, "to_str"):
            from ltlkit._spot import formulas
            text = formulas.spot_text(spot_formula, full_parens=True)
        else:
            text = str(spot_formula)
        return cls(_parse_bounded(text)[0])

    def to_spot_text(self, syntax: str = "spot") -> str:
        """Spot's own printing of this formula: ``syntax`` is ``"spot"``, ``"spin"`` or
        ``"lbt"``.  (Spot normalises: ``a & a`` prints ``a``.)"""
        from ltlkit._spot import formulas
        if syntax not in ("spot", "spin", "lbt"):
            raise FormulaError(f"syntax must be 'spot', 'spin' or 'lbt', got {syntax!r}")
        return formulas.spot_text(self.to_spot(), syntax)  # type: ignore[arg-type]

    def equivalent(self, other: str | Formula, *, semantics: Logic = "infinite") -> bool:
        """True if both formulas have the same models (``"infinite"`` words, Spot's default,
        or ``"finite"`` traces, LTLf)."""
        from ltlkit._spot import formulas
        return formulas.equivalent(self.text, Formula.coerce(other).text, semantics)

    def implies(self, other: str | Formula, *, semantics: Logic = "infinite") -> bool:
        """True if every model of this formula is a model of ``other``."""
        from ltlkit._spot import formulas
        return formulas.implies(self.text, Formula.coerce(other).text, semantics)

    @property
    def classification(self) -> str:
        """Manna-Pnueli class as Spot reports it (``spot.mp_class``), the most specific of:
        ``"safety guarantee"`` (both), ``"safety"``, ``"guarantee"`` (co-safety),
        ``"obligation"``, ``"persistence"``, ``"recurrence"``, ``"reactivity"``."""
        from ltlkit._spot import formulas
        return formulas.classification(self.text)

    @property
    def classes(self) -> tuple[str, ...]:
        """Every class the formula belongs to, most specific first (e.g. ``G a``:
        safety, obligation, persistence, recurrence, reactivity)."""
        from ltlkit._spot import formulas
        return formulas.classes(self.text)

    # --- construction sugar --------------------------------------------------------------
    def negate(self) -> Formula:
        """``!self`` (a double negation is removed)."""
        if isinstance(self.node, Unary) and self.node.op == "!":
            return Formula(self.node.arg)
        return Formula(Unary("!", self.node))

    def __invert__(self) -> Formula:
        return self.negate()

    def __and__(self, other: str | Formula) -> Formula:
        return Formula(Binary("&", self.node, Formula.coerce(other).node))

    def __rand__(self, other: str | Formula) -> Formula:
        return Formula(Binary("&", Formula.coerce(other).node, self.node))

    def __or__(self, other: str | Formula) -> Formula:
        return Formula(Binary("|", self.node, Formula.coerce(other).node))

    def __ror__(self, other: str | Formula) -> Formula:
        return Formula(Binary("|", Formula.coerce(other).node, self.node))

    def implies_formula(self, other: str | Formula) -> Formula:
        """The formula ``self -> other`` (compare :meth:`implies`, which decides it)."""
        return Formula(Binary("->", self.node, Formula.coerce(other).node))


def parse(text: str) -> Formula:
    """Parse Spot-syntax LTL ``text`` into a :class:`Formula`.

    Spot is the reference: precedences, fused operators (``GFa`` is ``G F a``), constants
    (``true false 1 0``), ``X[n]``, ``F[n:m]``, ``X[!]`` and quoted names all read as Spot reads
    them.  Raises :class:`~ltlkit.errors.FormulaSyntaxError` (line, column, expected tokens,
    caret) on bad input; issues an :class:`LtlWarning` where Spot's reading may surprise
    (``Fridge`` is ``F ridge``). Raises :class:`~ltlkit.errors.FormulaError` for formulas over
    :data:`MAX_TEXT_LENGTH` characters, :data:`MAX_NODES` nodes or :data:`MAX_DEPTH` levels.
    """
    if isinstance(text, Formula):
        return text
    if not isinstance(text, str):
        raise FormulaError(f"expected LTL text (str), got {type(text).__name__}")
    node, notes = _parse_bounded(text)
    for note in notes:
        warnings.warn(note, LtlWarning, stacklevel=2)
    return Formula(node, warnings=notes)


def _parse_bounded(text: str) -> tuple[Node, tuple[str, ...]]:
    """:func:`parse_with_warnings` within the limits (text length first, so that the parse
    itself is bounded; then the tree's size and depth)."""
    check_text(text)
    node, notes = parse_with_warnings(text)
    nodes, depth = _size(node)
    if nodes > MAX_NODES:
        raise FormulaError(f"formula too large: {nodes:,} syntax-tree nodes (limit MAX_NODES = "
                           f"{MAX_NODES:,})")
    if depth > MAX_DEPTH:
        raise FormulaError(f"formula nested too deeply: {depth:,} levels of operators (limit "
                           f"MAX_DEPTH = {MAX_DEPTH:,})")
    return node, notes


def _size(node: Node) -> tuple[int, int]:
    """Number of nodes and operator nesting depth of ``node`` (an atom: 0, ``F a``: 1). As in
    Spot, whose ``&`` and ``|`` are n-ary, a chain ``a & b & c`` is one level, not two."""
    nodes = depth = 0
    stack: list[tuple[Node, int, str | None]] = [(node, 0, None)]  # (node, its level, parent op)
    while stack:
        current, level, parent = stack.pop()
        nodes += 1
        kids = children(current)
        if not kids:
            continue
        op = current.op if isinstance(current, Binary) and current.op in ("&", "|") else None
        if op is None or op != parent:  # a new level (not the same & / | chain continued)
            level += 1
        depth = max(depth, level)
        stack.extend((child, level, op) for child in kids)
    return nodes, depth
