"""Spot's LTL scanner, re-implemented as a Lark lexer.

Spot's lexer (``spot/parsetl/scantl.ll``, flex) decides how ``GFa``, ``Fridge``, ``Uab`` or
``a Uab`` split into tokens, and that cannot be said with the regular expressions of a grammar
file.  This module replays its rules the way flex does: at each position every rule of the
current start condition is tried, the longest match wins and a tie goes to the rule written
first.  Three start conditions matter for LTL:

- ``INITIAL``: where an operand is expected.  An identifier cannot start with ``F``, ``G`` or
  ``X`` unless a digit follows (``F1`` is a name, ``Fa`` is ``F a``); a lone ``U R V W M`` is an
  operator but ``Uab`` is a name.
- ``NOT_PROP``: right after an atomic proposition or ``)``.  Now a name cannot start with
  ``F G X M R U V W`` nor have ``F G X`` second, so ``a Uab`` is ``a U ab``.
- ``SQBRACKET``: inside ``X[..]``, ``F[..]``, ``G[..]``: numbers, ``: .. , to``, ``$ inf``, ``]``
  and ``!]``.

PSL/SERE tokens (braces, ``;``, ``[*]``, ``|->``, ``##``...) are recognised only to be rejected
with a clear message: ltlkit's language is the LTL subset.  Errors raise
:class:`~ltlkit.errors.FormulaSyntaxError` with line, column and a caret.
"""
from __future__ import annotations

import re
import warnings
from collections.abc import Iterator
from typing import Any

from lark.lexer import Lexer, Token

from ltlkit.errors import FormulaSyntaxError

__all__ = ["MAX_REPETITION", "LtlWarning", "SpotLexer", "tokenize"]

MAX_REPETITION = 254  # Spot: "n exceeds maximum supported repetition (254)"


class LtlWarning(UserWarning):
    """A formula parsed, but Spot's reading of it may surprise a person (``Fridge`` is F ridge)."""


_BOX = r"\[\]|□|⬜|◻"
_DIAMOND = r"<>|◇|⋄|♢"
_ARROWL = r"-->|->|→|⟶"
_DARROWL = r"=>|⇒|⟹"
_ARROWLR = r"<-->|<->|↔"
_DARROWLR = r"<=>|⇔"
_CIRCLE = r"\(\)|○|◯"
_WS = r"[ \t\n\r]"

# Actions: ("tok", TERMINAL, next_state) with next_state None = unchanged; ("skip",);
# ("comment",); ("string",); ("psl", what); ("invalid",); ("split", TERMINAL) = flex yyless(1).
_INITIAL, _NOT_PROP, _SQBRACKET = "INITIAL", "NOT_PROP", "SQBRACKET"
_TO0 = _INITIAL

_HEAD_RULES: list[tuple[str, tuple]] = [
    (r"/\*+", ("comment",)),
    (r"\(", ("tok", "LPAR", _TO0)),
    (r"\{", ("psl", "PSL braces '{...}'")),
    (r"\)", ("tok", "RPAR", _NOT_PROP)),
    (r"\}[ \t]*!", ("psl", "PSL braces '{...}!'")),
    (r"\}", ("psl", "PSL braces '{...}'")),
    (r"1|[tT][rR][uU][eE]", ("tok", "TRUE", _TO0)),
    (r"0|[fF][aA][lL][sS][eE]", ("tok", "FALSE", _TO0)),
    (r"!|~|¬", ("tok", "NOT", _TO0)),
    (r"first_match", ("psl", "the PSL operator first_match")),
    (r"##[0-9]+|##\[\+\]|##\[\*\]|##\[", ("psl", "SVA delays '##'")),
    (rf"(?:{_BOX})(?:{_ARROWL})|\|(?:{_ARROWL})|↦", ("psl", "the PSL operator '[]->'")),
    (rf"(?:{_DIAMOND})(?:{_ARROWL})", ("psl", "the PSL operator '<>->'")),
    (rf"(?:{_BOX})(?:{_DARROWL})|\|(?:{_DARROWL})|⤇", ("psl", "the PSL operator '[]=>'")),
    (rf"(?:{_DIAMOND})(?:{_DARROWL})", ("psl", "the PSL operator '<>=>'")),
    (r";", ("psl", "SERE concatenation ';'")),
    (r":", ("psl", "SERE fusion ':'")),
    (r"\*", ("tok", "AND", _TO0)),  # Wring's and
    (r"\[\*\]|\[\+\]|\[\*|\[:\*\]|\[:\+\]|\[:\*|\[=", ("psl", "SERE repetition '[*...]'")),
    (rf"\[(?:{_ARROWL})", ("psl", "SERE goto '[->...]'")),
    (r"\|\||\||\+|\\/|∨|∪", ("tok", "OR", _TO0)),
    (r"&&|/\\|∧|∩", ("tok", "AND", _TO0)),
    (r"&", ("tok", "AND", _TO0)),
    (r"\^|xor|⊕", ("tok", "XOR", _TO0)),
    (rf"{_ARROWL}|{_DARROWL}", ("tok", "IMPLIES", _TO0)),
    (rf"{_ARROWLR}|{_DARROWLR}", ("tok", "EQUIV", _TO0)),
    (rf"X{_WS}*\[\]", ("split", "X")),
    (rf"F{_WS}*\[\]", ("split", "F")),
    (rf"G{_WS}*\[\]", ("split", "G")),
    (rf"X{_WS}*\[", ("tok", "X_BRACKET", _SQBRACKET)),
    (rf"F{_WS}*\[", ("tok", "F_BRACKET", _SQBRACKET)),
    (rf"G{_WS}*\[", ("tok", "G_BRACKET", _SQBRACKET)),
    (rf"F|{_DIAMOND}", ("tok", "F", _TO0)),
    (rf"G|{_BOX}", ("tok", "G", _TO0)),
    (r"U", ("tok", "U", _TO0)),
    (r"R|V", ("tok", "R", _TO0)),
    (rf"X|{_CIRCLE}", ("tok", "X", _TO0)),
    (r"Ⓧ", ("tok", "STRONG_X", _TO0)),
    (r"W", ("tok", "W", _TO0)),
    (r"M", ("tok", "M", _TO0)),
    (r"=0|\u0305|\u0304", ("tok", "POST_NEG", None)),
    (r"=1", ("tok", "POST_POS", None)),
    (rf"{_WS}+", ("skip",)),
]
_AP_INITIAL = [
    (r"[a-zA-EH-WYZ_.][a-zA-Z0-9_.]*", ("tok", "AP", _NOT_PROP)),
    (r"[FGX][0-9][a-zA-Z0-9_.]*", ("tok", "AP", _NOT_PROP)),
]
_AP_NOT_PROP = [
    (r"[a-zA-EH-LN-QSTYZ_.][a-zA-EH-WYZ0-9_.]*", ("tok", "AP", _NOT_PROP)),
    (r"[a-zA-EH-LN-QSTYZ_.][a-zA-EH-WYZ0-9_.][a-zA-Z0-9_.]*", ("tok", "AP", _NOT_PROP)),
]
_TAIL_RULES = [(r'"', ("string",)), (r"(?s).", ("invalid",))]
_SQ_RULES = [
    (r"/\*+", ("comment",)),
    (r"\]", ("tok", "RBRACKET", _TO0)),
    (r"!\]", ("tok", "STRONG_RBRACKET", _TO0)),
    (r"[0-9]+", ("tok", "NUMBER", None)),
    (r",|\.\.|:|to", ("tok", "SEP", None)),
    (r"\$|inf", ("tok", "UNBOUNDED", None)),
    (rf"{_WS}+", ("skip",)),
    (r"(?s).", ("invalid",)),
]
# Inside a quoted name (flex's in_STRING): Spot's <*> rules for comments and whitespace come
# first in its file, so a whitespace run that is not followed by other text is dropped.
_STRING_RULES = [
    (r"/\*+", "comment"),
    (rf"{_WS}+", "skip"),
    (r'"', "close"),
    (r"\\.", "escape"),
    (r'[^\\"\n\r]+', "text"),
    (r"(?s).", "invalid"),
]
# Inside /* ... */ (flex's in_COMMENT); comments nest.
_COMMENT_RULES = [
    (r"/\*+", "open"),
    (r"[^*/\n\r]+", "text"),
    (r"/[^*\n\r]*", "text"),
    (r"\*+[^*/\n\r]*", "text"),
    (r"\n+|\r+|(?:\n\r)+|(?:\r\n)+", "text"),
    (r"\*+/", "close"),
    (rf"{_WS}+", "text"),
    (r"(?s).", "text"),
]


def _first_chars(pattern: str) -> frozenset[str] | None:
    """The characters a match of ``pattern`` can start with, or None if unknown/any."""
    try:
        from re import _parser as sre  # type: ignore[attr-defined]
    except ImportError:  # pragma: no cover - Python 3.10
        import sre_parse as sre  # type: ignore[no-redef]
    try:
        return _first_of(list(sre.parse(pattern)), sre)
    except (AttributeError, TypeError, ValueError, IndexError):  # pragma: no cover
        return None


def _first_of(items: list, sre) -> frozenset[str] | None:
    op, arg = items[0]
    name = str(op)
    if name == "LITERAL":
        return frozenset(chr(arg))
    if name == "IN":
        chars: set[str] = set()
        for sub_op, sub_arg in arg:
            if str(sub_op) == "LITERAL":
                chars.add(chr(sub_arg))
            elif str(sub_op) == "RANGE":
                chars.update(chr(c) for c in range(sub_arg[0], sub_arg[1] + 1))
            else:
                return None
        return frozenset(chars)
    if name == "BRANCH":
        out: set[str] = set()
        for branch in arg[1]:
            first = _first_of(list(branch), sre)
            if first is None:
                return None
            out |= first
        return frozenset(out)
    if name == "SUBPATTERN":
        return None if arg[1] or arg[2] else _first_of(list(arg[3]), sre)
    if name in ("MAX_REPEAT", "MIN_REPEAT") and arg[0] >= 1:
        return _first_of(list(arg[2]), sre)
    return None


class _Rules:
    """The rules of one start condition, in file order, indexed by possible first character."""

    def __init__(self, rules: list) -> None:
        self.rules = [(re.compile(p), action, _first_chars(p)) for p, action in rules]
        self._by_char: dict[str, list] = {}

    def at(self, ch: str) -> list:
        found = self._by_char.get(ch)
        if found is None:
            found = [(rx, act) for rx, act, first in self.rules if first is None or ch in first]
            self._by_char[ch] = found
        return found


def _compile(rules: list) -> _Rules:
    return _Rules(rules)


_STATES = {
    _INITIAL: _compile(_HEAD_RULES + _AP_INITIAL + _TAIL_RULES),
    _NOT_PROP: _compile(_HEAD_RULES + _AP_NOT_PROP + _TAIL_RULES),
    _SQBRACKET: _compile(_SQ_RULES),
}
_STRING = _compile(_STRING_RULES)
_COMMENT = _compile(_COMMENT_RULES)
_FUSED = re.compile(r"[FGX][a-zA-Z_.][a-zA-Z0-9_.]*")


def _longest(rules: _Rules, text: str, pos: int) -> tuple[int, Any]:
    """flex's choice: the longest match, ties to the earliest rule.  Returns (end, action)."""
    best_end, best_action = -1, None
    for regex, action in rules.at(text[pos]):
        m = regex.match(text, pos)
        if m is not None and m.end() > best_end and m.end() > pos:
            best_end, best_action = m.end(), action
    return best_end, best_action


def _where(text: str, pos: int) -> tuple[int, int]:
    line = text.count("\n", 0, pos) + 1
    column = pos - (text.rfind("\n", 0, pos) + 1) + 1
    return line, column


def _error(message: str, text: str, pos: int, expected: tuple[str, ...] = ()) -> FormulaSyntaxError:
    line, column = _where(text, pos)
    return FormulaSyntaxError(message, text=text, line=line, column=column, expected=expected)


class _Scanner:
    """One pass over one text; yields Lark tokens."""

    def __init__(self, text: str) -> None:
        self.text = text
        self.pos = 0
        self._seen, self._line, self._line_start = 0, 1, 0
        self.state = _INITIAL

    def _locate(self, pos: int) -> tuple[int, int]:
        """(line, column) of ``pos``; positions are asked for in increasing order."""
        newlines = self.text.count("\n", self._seen, pos)
        if newlines:
            self._line += newlines
            self._line_start = self.text.rfind("\n", self._seen, pos) + 1
        self._seen = pos
        return self._line, pos - self._line_start + 1

    def _token(self, kind: str, value: str, start: int, end: int) -> Token:
        line, column = self._locate(start)
        end_line, end_column = self._locate(end)
        return Token(kind, value, start_pos=start, line=line, column=column,
                     end_line=end_line, end_column=end_column, end_pos=end)

    def tokens(self) -> Iterator[Token]:
        text = self.text
        while self.pos < len(text):
            start = self.pos
            if self.state == _INITIAL:
                self._warn_fused(start)
            end, action = _longest(_STATES[self.state], text, start)
            kind = action[0]
            if kind == "tok":
                self.pos = end
                if action[2] is not None:
                    self.state = action[2]
                yield self._tok_checked(action[1], text[start:end], start, end)
            elif kind == "split":  # X[]a is X []a: keep only the operator letter
                self.pos = start + 1
                self.state = _INITIAL
                yield self._token(action[1], text[start], start, start + 1)
            elif kind == "skip":
                self.pos = end
            elif kind == "comment":
                self.pos = self._skip_comment(start, end)
            elif kind == "string":
                yield self._string(start)
            elif kind == "psl":
                raise _error(f"{action[1]} not supported (ltlkit reads the LTL subset of "
                             "Spot's syntax)", text, start)
            else:
                raise _error(f"invalid character {text[start]!r}", text, start)

    def _tok_checked(self, kind: str, value: str, start: int, end: int) -> Token:
        if kind == "NUMBER" and int(value) > MAX_REPETITION:
            raise _error(f"{int(value)} exceeds the maximum supported repetition "
                         f"({MAX_REPETITION})", self.text, start)
        return self._token(kind, value, start, end)

    def _skip_comment(self, start: int, pos: int) -> int:
        level, text = 1, self.text
        while pos < len(text):
            end, action = _longest(_COMMENT, text, pos)
            pos = end
            if action == "open":
                level += 1
            elif action == "close":
                level -= 1
                if level == 0:
                    return pos
        raise _error("unclosed comment", text, start)

    def _string(self, start: int) -> Token:
        text, pos, parts = self.text, start + 1, list[str]()
        while pos < len(text):
            end, action = _longest(_STRING, text, pos)
            if action == "close":
                self.pos, self.state = end, _NOT_PROP
                return self._token("QUOTED_AP", "".join(parts), start, end)
            if action == "escape":
                parts.append(text[pos + 1])
            elif action == "text":
                parts.append(text[pos:end])
            elif action == "comment":
                raise _error("'/*' at the start of a quoted name opens a comment in Spot; "
                             "escape it as '\\/*'", text, pos)
            elif action == "invalid":
                raise _error("a backslash in a quoted name must escape a character on the "
                             "same line", text, pos)
            pos = end
        raise _error("unclosed string (a quoted name needs a closing '\"')", text, start)

    def _warn_fused(self, start: int) -> None:
        m = _FUSED.match(self.text, start)
        if m is None or (start > 0 and re.match(r"[a-zA-Z0-9_.]", self.text[start - 1])):
            return
        word = m.group()
        i = 0  # Spot takes F/G/X off the front while the letter is not followed by a digit
        while i < len(word) and word[i] in "FGX" and not word[i + 1:i + 2].isdigit():
            i += 1
        rest = word[i:]
        if len(rest) >= 3 and rest[0].islower() and not re.fullmatch(r"(?i)true|false", rest):
            spaced = " ".join(word[:i]) + " " + rest
            warnings.warn(
                f"{word!r} is read as {spaced!r}: Spot splits a leading F, G or X off an "
                f"identifier; write \"{word}\" in double quotes for a proposition named {word}",
                LtlWarning, stacklevel=2)


def tokenize(text: str) -> list[Token]:
    """The tokens Spot's scanner produces for ``text`` (terminal names of ``ltl.lark``)."""
    return list(_Scanner(text).tokens())


class SpotLexer(Lexer):
    """Lark lexer class (``Lark(..., lexer=SpotLexer)``) running :class:`_Scanner`."""

    def __init__(self, lexer_conf: object) -> None:
        self.lexer_conf = lexer_conf

    def lex(self, data: str) -> Iterator[Token]:  # type: ignore[override]
        return _Scanner(data).tokens()
