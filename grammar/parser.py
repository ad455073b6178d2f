"""Parse LTL text (Spot's infix syntax) into the immutable AST of :mod:`ltlkit.grammar.ast`.

The Lark LALR parser is built from ``ltl.lark`` once, on first use (:func:`lalr_parser`), with
:class:`~ltlkit.grammar.lexer.SpotLexer` replaying Spot's scanner and an inline transformer that
builds AST nodes while parsing.  :func:`parse_node` is the entry point; errors are
:class:`~ltlkit.errors.FormulaSyntaxError` with line, column, expected tokens in words and a
caret.
"""
from __future__ import annotations

import functools
import hashlib
import os
import re
import warnings
from importlib import resources

import lark
from lark import Lark, Token, Transformer
from lark.exceptions import UnexpectedInput, UnexpectedToken

from ltlkit.errors import FormulaError, FormulaSyntaxError
from ltlkit.grammar.ast import Atom, Binary, Bounded, Const, NextN, Node, Unary
from ltlkit.grammar.lexer import LtlWarning, SpotLexer

__all__ = [
    "BINARY_TERMINALS",
    "OPERAND_STARTERS",
    "TERMINAL_WORDS",
    "grammar_text",
    "lalr_parser",
    "parse_node",
    "parse_with_warnings",
]

TERMINAL_WORDS = {
    "AP": "an atomic proposition", "QUOTED_AP": "a quoted proposition",
    "TRUE": "'true'", "FALSE": "'false'", "LPAR": "'('", "RPAR": "')'",
    "NOT": "'!'", "X": "'X'", "STRONG_X": "'X[!]'", "F": "'F'", "G": "'G'",
    "X_BRACKET": "'X['", "F_BRACKET": "'F['", "G_BRACKET": "'G['",
    "AND": "'&'", "OR": "'|'", "XOR": "'xor'", "IMPLIES": "'->'", "EQUIV": "'<->'",
    "U": "'U'", "R": "'R'", "W": "'W'", "M": "'M'",
    "NUMBER": "a number", "SEP": "':'", "UNBOUNDED": "'$'", "RBRACKET": "']'",
    "STRONG_RBRACKET": "'!]'", "POST_NEG": "'=0'", "POST_POS": "'=1'",
    "$END": "the end of the formula",
}
OPERAND_STARTERS = frozenset({"AP", "QUOTED_AP", "TRUE", "FALSE", "LPAR", "NOT", "X",
                              "STRONG_X", "F", "G", "X_BRACKET", "F_BRACKET", "G_BRACKET"})
BINARY_TERMINALS = frozenset({"AND", "OR", "XOR", "IMPLIES", "EQUIV", "U", "R", "W", "M"})
_LBT_WORD = re.compile(r"[ \t\n\r]*([a-zA-Z._][a-zA-Z0-9._]*)[ \t\n\r]*")


def grammar_text() -> str:
    """The text of ``ltl.lark`` (shipped as package data)."""
    return _grammar_text()


@functools.cache
def _grammar_text() -> str:
    beside = os.path.join(os.path.dirname(__file__), "ltl.lark")
    if os.path.isfile(beside):  # an ordinary install: no importlib.resources machinery
        with open(beside, encoding="utf-8") as fh:
            return fh.read()
    return resources.files("ltlkit.grammar").joinpath("ltl.lark").read_text(encoding="utf-8")


class _Build(Transformer):
    """Inline callbacks: Lark calls these during the LALR parse, children already built."""

    def start(self, c): return c[0]
    def implies(self, c): return Binary("->", c[0], c[2])
    def equiv(self, c): return Binary("<->", c[0], c[2])
    def or_(self, c): return Binary("|", c[0], c[2])
    def xor(self, c): return Binary("xor", c[0], c[2])
    def and_(self, c): return Binary("&", c[0], c[2])
    def until(self, c): return Binary("U", c[0], c[2])
    def release(self, c): return Binary("R", c[0], c[2])
    def weak_until(self, c): return Binary("W", c[0], c[2])
    def strong_release(self, c): return Binary("M", c[0], c[2])
    def not_(self, c): return Unary("!", c[-1])
    def next(self, c): return Unary("X", c[-1])
    def strong_next(self, c): return Unary("X[!]", c[-1])
    def finally_(self, c): return Unary("F", c[-1])
    def globally(self, c): return Unary("G", c[-1])
    def next_n(self, c): return NextN(int(c[1]), c[3])
    def strong_next_n(self, c): return NextN(int(c[1]), c[3], strong=True)
    def finally_range(self, c): return Bounded("F", *c[1], c[3])
    def strong_finally_range(self, c): return Bounded("F", *c[1], c[3], strong=True)
    def globally_range(self, c): return Bounded("G", *c[1], c[3])
    def strong_globally_range(self, c): return Bounded("G", *c[1], c[3], strong=True)
    def unbounded_range(self, c): return (int(c[0]), None)
    def post_neg(self, c): return Unary("!", c[0])
    def post_pos(self, c): return c[0]
    def true(self, c): return Const(True)
    def false(self, c): return Const(False)
    def ap(self, c): return Atom(str(c[0]))
    def atom(self, c): return c[1]  # ( formula )

    def bounded_range(self, c):
        lo, hi = int(c[0]), int(c[2])
        return (lo, hi) if lo <= hi else (hi, lo)  # Spot swaps a reversed range


def _cache_file(grammar: str) -> str | bool:
    """Where Lark may cache its grammar analysis: a private per-user directory
    (``$LTLKIT_CACHE_DIR``, else ``$XDG_CACHE_HOME/ltlkit``, else ``~/.cache/ltlkit``), or
    False (no cache) when that directory cannot be made or is not private to this user."""
    root = os.environ.get("LTLKIT_CACHE_DIR") or os.path.join(
        os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache"),
        "ltlkit")
    try:
        os.makedirs(root, mode=0o700, exist_ok=True)
        info = os.stat(root)
    except OSError:
        return False
    getuid = getattr(os, "getuid", None)
    if (getuid is not None and info.st_uid != getuid()) or info.st_mode & 0o022:
        return False  # someone else could plant a pickle there
    digest = hashlib.sha256(grammar.encode("utf-8")).hexdigest()[:16]
    return os.path.join(root, f"ltl-lalr-{lark.__version__}-{digest}.cache")


@functools.cache
def lalr_parser() -> Lark:
    """The Lark LALR parser for ``ltl.lark`` (built once; ``parse_interactive`` works on it).

    It builds AST nodes directly (inline transformer).  A decoder stepping through the table
    can use ``lalr_parser().parse_interactive("")`` and ``feed_token(Token(name, text))``.
    Lark's grammar analysis is cached on disk (see :func:`_cache_file`) so the CLI starts fast.
    """
    grammar = grammar_text()
    return Lark(grammar, parser="lalr", lexer=SpotLexer, transformer=_Build(),
                maybe_placeholders=True, cache=_cache_file(grammar))


def _describe(token: Token) -> str:
    if token.type == "$END":
        return "end of formula"
    if token.type in ("AP", "QUOTED_AP"):
        return f"atomic proposition {str(token)!r}"
    return f"{str(token)!r}"


def _expected_words(expected: set[str]) -> tuple[str, ...]:
    words, rest = [], set(expected)
    if OPERAND_STARTERS - {"STRONG_X"} <= rest:
        words.append("an operand (a proposition, true, false, '(' or a unary operator "
                     "! X F G)")
        rest -= OPERAND_STARTERS
    if BINARY_TERMINALS <= rest:
        words.append("a binary operator (& | xor -> <-> U R W M)")
        rest -= BINARY_TERMINALS
    if {"AP", "QUOTED_AP"} <= rest:
        rest.discard("QUOTED_AP")
    order = list(TERMINAL_WORDS)
    words += [TERMINAL_WORDS.get(t, t) for t in sorted(rest, key=lambda t: (
        order.index(t) if t in order else len(order), t)) if t != "STRONG_X"]
    return tuple(words)


def _hint(err: UnexpectedToken, expected: set[str], prev: str | None) -> str:
    if expected == {"SEP"} and err.token.type in ("RBRACKET", "STRONG_RBRACKET"):
        return " (F[n:m] and G[n:m] take two bounds, as in F[1:3] or F[2:$])"
    if err.token.type == "SEP" and prev == "NUMBER" and "RBRACKET" in expected:
        return " (X[n] takes a single number)"
    return ""


def _syntax_error(text: str, err: UnexpectedInput, prev: str | None) -> FormulaSyntaxError:
    """``prev``: the terminal before the error, "node" after a subformula, None at the start."""
    token = getattr(err, "token", None)
    expected = set(getattr(err, "accepts", None) or getattr(err, "expected", None) or ())
    if isinstance(token, Token) and token.type == "$END":
        if prev is None:  # nothing before the end: no tokens at all
            return FormulaSyntaxError("empty formula", text=text, line=1, column=1,
                                      expected=_expected_words(expected))
        pos = len(text)
        line = text.count("\n") + 1
        column = pos - (text.rfind("\n") + 1) + 1
        message = "unexpected end of formula"
    else:
        line, column = getattr(err, "line", 1), getattr(err, "column", 1)
        message = f"unexpected {_describe(token)}" if isinstance(token, Token) else "syntax error"
    hint = _hint(err, expected, prev) if isinstance(err, UnexpectedToken) else ""
    return FormulaSyntaxError(message + hint, text=text, line=max(line, 1),
                              column=max(column, 1), expected=_expected_words(expected))


def _parse_strict(text: str) -> Node:
    try:
        return lalr_parser().parse(text)
    except UnexpectedInput as err:
        prev: str | None = "node"
        if isinstance(err, UnexpectedToken) and err.interactive_parser is not None:
            stack = err.interactive_parser.parser_state.value_stack
            if not stack:
                prev = None
            elif isinstance(stack[-1], Token):
                prev = stack[-1].type
        raise _syntax_error(text, err, prev) from None


@functools.lru_cache(maxsize=4096)
def _parse_cached(text: str) -> tuple[Node, tuple[str, ...]]:
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", LtlWarning)
        try:
            node = _parse_strict(text)
        except FormulaSyntaxError:
            word = _LBT_WORD.fullmatch(text)
            if word is None or len(word.group(1)) < 2:
                raise
            # spot.formula falls back to LBT syntax, where a lone word is a proposition: FG.
            name = word.group(1)
            note = (f"{name!r} alone is read as a proposition named {name} (as spot.formula "
                    "does); Spot's infix syntax would split it into operators with no operand")
            return Atom(name), (note,)
    notes = tuple(str(w.message) for w in caught if issubclass(w.category, LtlWarning))
    return node, notes


def parse_with_warnings(text: str) -> tuple[Node, tuple[str, ...]]:
    """Parse ``text``; return the AST and the LtlWarning messages, without issuing them."""
    if not isinstance(text, str):
        raise FormulaError(f"an LTL formula must be a str, got {type(text).__name__}")
    return _parse_cached(text)


def parse_node(text: str) -> Node:
    """Parse ``text`` (Spot's infix LTL syntax) into an AST node.

    Raises FormulaSyntaxError on bad input; issues an :class:`LtlWarning` when Spot's reading
    is likely to surprise (an identifier split into operators, like ``Fridge``).
    """
    node, notes = parse_with_warnings(text)
    for note in notes:
        warnings.warn(note, LtlWarning, stacklevel=2)
    return node
