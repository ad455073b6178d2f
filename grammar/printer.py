"""Print an AST as canonical Spot-syntax text that Spot (and ltlkit) parse back identically.

Canonical spellings: ``true false ! & | xor -> <-> U R W M X X[!] F G X[n] X[n!] F[lo:hi]
G[lo:hi] F[lo:$]`` (``!]`` closes strong forms).  Parentheses are the fewest that keep the tree
under Spot's precedences (low to high: ``-> <->`` right-assoc; ``|``; ``xor``; ``&``; ``U R W M``
right-assoc; prefix operators), so ``parse(to_text(n)) == n``.  Unary letters are followed by a
space (``F a``, ``G F a``) or directly by ``(`` (``G(a -> F b)``); ``!`` attaches (``!a``).
Propositions Spot would read differently (``Fa``, ``true``, ``U``, ``a b``) are double-quoted.
"""
from __future__ import annotations

import re

from ltlkit.grammar.ast import Atom, Binary, Bounded, Const, NextN, Node, Unary, children

__all__ = ["CANONICAL", "PRECEDENCE", "is_bare_ap", "quote_ap", "to_text"]

# terminal of ltl.lark -> the one spelling the printer emits (AP, QUOTED_AP, NUMBER vary)
CANONICAL: dict[str, str] = {
    "NOT": "!", "AND": "&", "OR": "|", "XOR": "xor", "IMPLIES": "->", "EQUIV": "<->",
    "U": "U", "R": "R", "W": "W", "M": "M", "X": "X", "F": "F", "G": "G",
    "X_BRACKET": "X[", "F_BRACKET": "F[", "G_BRACKET": "G[", "SEP": ":", "UNBOUNDED": "$",
    "RBRACKET": "]", "STRONG_RBRACKET": "!]", "LPAR": "(", "RPAR": ")",
    "TRUE": "true", "FALSE": "false", "POST_NEG": "=0", "POST_POS": "=1",
}

# binary operator -> (level, right-associative)
PRECEDENCE: dict[str, tuple[int, bool]] = {
    "->": (1, True), "<->": (1, True),
    "|": (2, False), "xor": (3, False), "&": (4, False),
    "U": (5, True), "R": (5, True), "W": (5, True), "M": (5, True),
}
_UNARY_LEVEL = 6
_ATOM_LEVEL = 7
_BARE = re.compile(r"[a-zA-EH-WYZ_.][a-zA-Z0-9_.]*|[FGX][0-9][a-zA-Z0-9_.]*")
_KEYWORD = re.compile(r"(?i:true|false)|xor|first_match|[URVWM]")


def is_bare_ap(name: str) -> bool:
    """True if Spot's lexer reads ``name`` unquoted, where an operand is expected, as itself."""
    return _BARE.fullmatch(name) is not None and _KEYWORD.fullmatch(name) is None


def quote_ap(name: str) -> str:
    """``name`` as Spot syntax: bare when safe, else double-quoted with escapes.

    Inside quotes Spot drops a whitespace run that starts a lexeme and is not followed by
    other text, and reads ``/*`` there as a comment; such characters are backslash-escaped.
    """
    if is_bare_ap(name):
        return name
    out, at_start = ['"'], True
    for i, ch in enumerate(name):
        special = ch in '\\"' or (at_start and (ch in " \t" or name.startswith("/*", i)))
        if special:
            out.append("\\" + ch)
            at_start = True
        else:
            out.append(ch)
            at_start = False
    out.append('"')
    return "".join(out)


def _level(node: Node) -> int:
    if isinstance(node, Binary):
        return PRECEDENCE[node.op][0]
    if isinstance(node, (Unary, NextN, Bounded)):
        return _UNARY_LEVEL
    return _ATOM_LEVEL


def _wrap(text: str, wrap: bool) -> str:
    return f"({text})" if wrap else text


def _prefix(node: Node) -> str:
    if isinstance(node, Unary):
        return node.op
    if isinstance(node, NextN):
        return f"X[{node.n}{'!' if node.strong else ''}]"
    assert isinstance(node, Bounded)
    hi = "$" if node.hi is None else str(node.hi)
    return f"{node.op}[{node.lo}:{hi}{'!' if node.strong else ''}]"


def to_text(node: Node) -> str:
    """Canonical Spot-syntax text of ``node`` (iterative: any depth)."""
    done: list[str] = []  # texts of finished subtrees, left to right
    stack: list[tuple[Node, bool]] = [(node, False)]
    while stack:
        current, ready = stack.pop()
        if isinstance(current, Const):
            done.append("true" if current.value else "false")
        elif isinstance(current, Atom):
            done.append(quote_ap(current.name))
        elif not ready:
            stack.append((current, True))
            stack.extend((child, False) for child in reversed(children(current)))
        elif isinstance(current, Binary):
            right_text = done.pop()
            done.append(_binary(current, done.pop(), right_text))
        else:
            done.append(_unary(current, done.pop()))
    return done[0]


def _binary(node: Binary, left_text: str, right_text: str) -> str:
    level, right_assoc = PRECEDENCE[node.op]
    left, right = _level(node.left), _level(node.right)
    left_text = _wrap(left_text, left < level or (left == level and right_assoc))
    right_text = _wrap(right_text, right < level or (right == level and not right_assoc))
    return f"{left_text} {node.op} {right_text}"


def _unary(node: Node, inner: str) -> str:
    op = _prefix(node)
    if _level(node.arg) < _UNARY_LEVEL:  # type: ignore[union-attr]
        return f"{op}({inner})"
    if op == "!":
        return f"!{inner}"
    return f"{op} {inner}"
