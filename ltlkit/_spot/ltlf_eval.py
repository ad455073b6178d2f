"""LTLf verdicts by direct evaluation of the formula over a batch, with no automaton.

A formula's finite-trace meaning (Spot's ``from_ltlf``: ``X`` weak, ``X[!]`` strong, every
other operator over the trace's own steps) is computed bottom-up over its syntax DAG: each
subformula becomes a ``(B, T)`` bool array of where it holds, the temporal operators being
reversed cumulative scans along time. ``F a``: some step from ``t`` on has ``a``; ``a U b``: the
first ``b`` from ``t`` on comes no later than the first ``!a``; ``R``, ``W``, ``M`` and ``G``
are the duals and variants. The verdict is the root's value at step 0.

Work is ``O(|f| · B · T)`` numpy operations: no translation, determinisation or
minimisation, so a few traces per formula (the baseline workload of
``benchmarks/monitor.py``) are checked for the cost of parsing the formula; a large batch is
cheaper on the compiled automaton (:class:`ltlkit.monitor.Monitor`), whose per-step cost does
not grow with the formula. Verdicts only: a deciding step (where no continuation could change
the verdict) needs the automaton's dead and accepting-forever states.

:func:`program` turns a formula into a list of instructions once (cached per text);
:func:`run` evaluates it. Formulas outside LTL (PSL, SERE) are refused by
:func:`ltlkit._spot.automata.parse` before they get here.
"""
from __future__ import annotations

import functools

import numpy as np
import spot

from ltlkit._spot.automata import parse
from ltlkit._spot.limits import MAX_LENGTH
from ltlkit.errors import TranslationError

__all__ = ["Program", "program", "run"]

#: one instruction: (op, operand registers); register i holds the i-th instruction's result.
#: ops: "ap" (operand: the proposition's column), "tt", "ff", "not", "and", "or", "xor",
#: "equiv", "implies", "X", "strong_X", "F", "G", "U", "R", "W", "M"
Instr = tuple[str, tuple[int, ...]]


class Program:
    """A formula as instructions over registers, its propositions sorted (``aps``)."""

    __slots__ = ("aps", "code")

    def __init__(self, code: tuple[Instr, ...], aps: tuple[str, ...]) -> None:
        self.code = code
        self.aps = aps


_NARY = {"And": "and", "Or": "or"}
_BINARY = {"Xor": "xor", "Equiv": "equiv", "Implies": "implies", "U": "U", "R": "R",
           "W": "W", "M": "M"}
_UNARY = {"Not": "not", "X": "X", "strong_X": "strong_X", "F": "F", "G": "G"}


@functools.lru_cache(maxsize=1024)
def program(text: str) -> Program:
    """The instructions of ``text`` (FormulaSyntaxError from :func:`parse`;
    TranslationError past :data:`~ltlkit._spot.limits.MAX_LENGTH` nodes, as for the
    automata, which bounds the work a formula can cause)."""
    formula = parse(text)
    if spot.length(formula) > MAX_LENGTH:
        raise TranslationError(f"formula too large to evaluate ({spot.length(formula)} > "
                               f"{MAX_LENGTH} nodes): {formula}")
    aps = tuple(sorted(ap.ap_name() for ap in spot.atomic_prop_collect(formula)))
    column = {name: i for i, name in enumerate(aps)}
    code: list[Instr] = []
    seen: dict[int, int] = {}  # Spot formulas are hash-consed: a shared subformula once

    def emit(f: spot.formula) -> int:
        key = f.id()
        if key in seen:
            return seen[key]
        kind = f.kindstr()
        if kind == "ap":
            instr: Instr = ("ap", (column[f.ap_name()],))
        elif kind in ("tt", "ff"):
            instr = (kind, ())
        elif kind in _UNARY:
            instr = (_UNARY[kind], (emit(f[0]),))
        elif kind in _BINARY:
            instr = (_BINARY[kind], (emit(f[0]), emit(f[1])))
        elif kind in _NARY:
            instr = (_NARY[kind], tuple(emit(child) for child in f))
        else:  # parse() admits LTL only; a new Spot operator would land here
            raise TranslationError(f"operator {kind} of {f} has no finite-trace evaluation")
        code.append(instr)
        seen[key] = len(code) - 1
        return seen[key]

    emit(formula)
    return Program(tuple(code), aps)


def _first_from(hit: np.ndarray, idx: np.ndarray, never: int) -> np.ndarray:
    """``(B, T)``: the first step ``>= t`` where ``hit`` holds (``never`` if none)."""
    marks = np.where(hit, idx, never)
    return np.minimum.accumulate(marks[:, ::-1], axis=1)[:, ::-1]


def run(prog: Program, vals: np.ndarray, alive: np.ndarray) -> np.ndarray:
    """Verdicts ``(B,)`` bool of ``prog`` over ``vals (B, T, len(prog.aps))`` bool, where
    ``alive (B, T)`` bool marks each trace's own steps (a prefix, at least one step)."""
    B, T = alive.shape
    idx = np.arange(T)
    never = T
    dead = ~alive
    regs: list[np.ndarray] = []
    for op, args in prog.code:
        if op == "ap":
            out = vals[:, :, args[0]]
        elif op == "tt":
            out = np.ones((B, T), dtype=bool)
        elif op == "ff":
            out = np.zeros((B, T), dtype=bool)
        elif op == "not":
            out = ~regs[args[0]]
        elif op == "and":
            out = regs[args[0]] & regs[args[1]]
            for k in args[2:]:
                out = out & regs[k]
        elif op == "or":
            out = regs[args[0]] | regs[args[1]]
            for k in args[2:]:
                out = out | regs[k]
        elif op == "xor":
            out = regs[args[0]] ^ regs[args[1]]
        elif op == "equiv":
            out = ~(regs[args[0]] ^ regs[args[1]])
        elif op == "implies":
            out = ~regs[args[0]] | regs[args[1]]
        elif op in ("X", "strong_X"):
            weak = op == "X"
            out = np.empty((B, T), dtype=bool)
            nxt = regs[args[0]][:, 1:]
            out[:, :-1] = (nxt | dead[:, 1:]) if weak else (nxt & alive[:, 1:])
            out[:, -1] = weak
        elif op == "F":
            hit = regs[args[0]] & alive
            out = np.logical_or.accumulate(hit[:, ::-1], axis=1)[:, ::-1]
        elif op == "G":
            ok = regs[args[0]] | dead
            out = np.logical_and.accumulate(ok[:, ::-1], axis=1)[:, ::-1]
        else:
            a, b = regs[args[0]], regs[args[1]]
            if op == "U":    # the first b comes before or at the first !a
                goal = _first_from(b & alive, idx, never)
                out = (goal < never) & (goal <= _first_from(~a & alive, idx, never))
            elif op == "W":  # ... or neither comes (a to the end)
                out = _first_from(b & alive, idx, never) <= _first_from(~a & alive, idx, never)
            elif op == "R":  # the first !b comes after the first a, or never
                breaks = _first_from(~b & alive, idx, never)
                out = (_first_from(a & alive, idx, never) < breaks) | (breaks == never)
            else:            # M: b U (a & b)
                goal = _first_from(a & b & alive, idx, never)
                out = (goal < never) & (goal <= _first_from(~b & alive, idx, never))
        regs.append(out)
    return regs[-1][:, 0].copy()
