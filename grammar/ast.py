"""The immutable LTL syntax tree.

Nodes are frozen dataclasses, hashable and comparable; operators are stored as their canonical
spelling (the one :mod:`ltlkit.grammar.printer` emits)::

    Const(value)                       true / false
    Atom(name)                         an atomic proposition
    Unary(op, arg)                     op in UNARY_OPS: "!", "X", "X[!]", "F", "G"
    Binary(op, left, right)            op in BINARY_OPS: "&", "|", "xor", "->", "<->",
                                       "U", "R", "W", "M"
    NextN(n, arg, strong=False)        X[n] arg  (X[n!] when strong)
    Bounded(op, lo, hi, arg, strong)   F[lo:hi] / G[lo:hi]; hi None = unbounded ($);
                                       strong uses X[!] steps (F[lo:hi!])

Spot expands ``X[n]`` and ``F[lo:hi]`` into nested ``X``; ltlkit keeps the sugar as written.
"""
from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass, fields
from typing import Literal

from ltlkit.errors import FormulaError

__all__ = [
    "BINARY_OPS",
    "MAX_REPETITION",
    "TEMPORAL_OPS",
    "UNARY_OPS",
    "Atom",
    "Binary",
    "Bounded",
    "Const",
    "NextN",
    "Node",
    "Unary",
    "atoms",
    "children",
    "is_temporal",
    "walk",
]

MAX_REPETITION = 254  # Spot's limit for X[n], F[n:m], G[n:m]

UnaryOp = Literal["!", "X", "X[!]", "F", "G"]
BinaryOp = Literal["&", "|", "xor", "->", "<->", "U", "R", "W", "M"]
UNARY_OPS: tuple[str, ...] = ("!", "X", "X[!]", "F", "G")
BINARY_OPS: tuple[str, ...] = ("&", "|", "xor", "->", "<->", "U", "R", "W", "M")
TEMPORAL_OPS = frozenset({"X", "X[!]", "F", "G", "U", "R", "W", "M"})


def _check_count(value: object, what: str) -> None:
    if not isinstance(value, int) or isinstance(value, bool) or not (
            0 <= value <= MAX_REPETITION):
        raise FormulaError(f"{what} must be an integer in 0..{MAX_REPETITION}, got {value!r}")


def _check_flag(value: object) -> None:
    if not isinstance(value, bool):
        raise FormulaError(f"strong must be a bool, got {value!r}")


def _check_node(value: object, what: str) -> None:
    if not isinstance(value, _NODE_TYPES):
        raise FormulaError(f"{what} must be an LTL node, got {type(value).__name__}")


class _Base:
    """Hash cached at construction (children first, so O(1) and no recursion) and an
    iterative ``==``: trees thousands of operators deep compare and hash safely."""

    __slots__ = ("_hash",)
    _hash: int

    def _fields(self) -> tuple:
        raise NotImplementedError

    def _seal(self) -> None:
        kids = tuple(c._hash for c in children(self))  # type: ignore[arg-type]
        object.__setattr__(self, "_hash", hash((type(self).__name__, self._fields(), kids)))

    def __hash__(self) -> int:
        return self._hash

    def __reduce__(self) -> tuple:
        # rebuild through __init__ (validation, cached hash); the dataclass default would
        # drop the _hash slot
        return (type(self), tuple(getattr(self, f.name) for f in fields(self)))  # type: ignore[arg-type]

    def __eq__(self, other: object) -> bool:
        if self is other:
            return True
        if not isinstance(other, _Base):
            return NotImplemented
        stack: list[tuple[_Base, _Base]] = [(self, other)]
        while stack:
            a, b = stack.pop()
            if a is b:
                continue
            if type(a) is not type(b) or a._hash != b._hash or a._fields() != b._fields():
                return False
            stack.extend(zip(children(a), children(b), strict=False))  # type: ignore[arg-type]
        return True


@dataclass(frozen=True, slots=True, eq=False)
class Const(_Base):
    """The constant ``true`` or ``false``."""

    value: bool

    def __post_init__(self) -> None:
        if not isinstance(self.value, bool):
            raise FormulaError(f"Const value must be a bool, got {self.value!r}")
        self._seal()

    def _fields(self) -> tuple:
        return (self.value,)


@dataclass(frozen=True, slots=True, eq=False)
class Atom(_Base):
    """An atomic proposition.  Any name without a line break (Spot drops those)."""

    name: str

    def __post_init__(self) -> None:
        if not isinstance(self.name, str):
            raise FormulaError(f"Atom name must be a str, got {self.name!r}")
        if "\n" in self.name or "\r" in self.name:
            raise FormulaError(f"atomic proposition names cannot contain line breaks: "
                               f"{self.name!r}")
        self._seal()

    def _fields(self) -> tuple:
        return (self.name,)


@dataclass(frozen=True, slots=True, eq=False)
class Unary(_Base):
    """``op arg`` for op in ``! X X[!] F G``."""

    op: UnaryOp
    arg: Node

    def __post_init__(self) -> None:
        if self.op not in UNARY_OPS:
            raise FormulaError(f"unknown unary operator {self.op!r}; expected one of "
                               f"{', '.join(UNARY_OPS)}")
        _check_node(self.arg, f"the operand of {self.op}")
        self._seal()

    def _fields(self) -> tuple:
        return (self.op,)


@dataclass(frozen=True, slots=True, eq=False)
class Binary(_Base):
    """``left op right`` for op in ``& | xor -> <-> U R W M``."""

    op: BinaryOp
    left: Node
    right: Node

    def __post_init__(self) -> None:
        if self.op not in BINARY_OPS:
            raise FormulaError(f"unknown binary operator {self.op!r}; expected one of "
                               f"{', '.join(BINARY_OPS)}")
        _check_node(self.left, f"the left operand of {self.op}")
        _check_node(self.right, f"the right operand of {self.op}")
        self._seal()

    def _fields(self) -> tuple:
        return (self.op,)


@dataclass(frozen=True, slots=True, eq=False)
class NextN(_Base):
    """``X[n] arg`` (n nested next operators; ``X[n!]`` strong when ``strong``)."""

    n: int
    arg: Node
    strong: bool = False

    def __post_init__(self) -> None:
        _check_count(self.n, "X[n]: n")
        _check_node(self.arg, "the operand of X[n]")
        _check_flag(self.strong)
        self._seal()

    def _fields(self) -> tuple:
        return (self.n, self.strong)


@dataclass(frozen=True, slots=True, eq=False)
class Bounded(_Base):
    """``F[lo:hi] arg`` or ``G[lo:hi] arg``; ``hi`` None is unbounded (``F[lo:$]``)."""

    op: Literal["F", "G"]
    lo: int
    hi: int | None
    arg: Node
    strong: bool = False

    def __post_init__(self) -> None:
        if self.op not in ("F", "G"):
            raise FormulaError(f"bounded operator must be F or G, got {self.op!r}")
        _check_count(self.lo, f"{self.op}[lo:hi]: lo")
        if self.hi is not None:
            _check_count(self.hi, f"{self.op}[lo:hi]: hi")
            if self.hi < self.lo:
                raise FormulaError(f"{self.op}[{self.lo}:{self.hi}]: hi must be >= lo")
        _check_node(self.arg, f"the operand of {self.op}[..]")
        _check_flag(self.strong)
        self._seal()

    def _fields(self) -> tuple:
        return (self.op, self.lo, self.hi, self.strong)


Node = Const | Atom | Unary | Binary | NextN | Bounded
_NODE_TYPES = (Const, Atom, Unary, Binary, NextN, Bounded)


def children(node: Node) -> tuple[Node, ...]:
    """The direct subformulas of ``node`` (left to right)."""
    if isinstance(node, Binary):
        return (node.left, node.right)
    if isinstance(node, (Unary, NextN, Bounded)):
        return (node.arg,)
    return ()


def walk(node: Node) -> Iterator[Node]:
    """Every node of the tree, parents before children (iterative: deep trees are fine)."""
    stack = [node]
    while stack:
        current = stack.pop()
        yield current
        stack.extend(reversed(children(current)))


def atoms(node: Node) -> tuple[str, ...]:
    """The sorted, unique atomic proposition names in ``node``."""
    return tuple(sorted({n.name for n in walk(node) if isinstance(n, Atom)}))


def is_temporal(node: Node) -> bool:
    """True if ``node`` contains a temporal operator (X, F, G, U, R, W, M or a bracket form)."""
    return any(isinstance(n, (NextN, Bounded)) or getattr(n, "op", None) in TEMPORAL_OPS
               for n in walk(node))
