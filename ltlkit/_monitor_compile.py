"""A monitor's formula compiled to tables, once per (formula, semantics, propositions, cache
folder) in a process (:func:`compile_formula`), and the tables the compiled kernels walk
(:func:`kernel_tables`, :func:`word_tables`), derived once per compiled formula."""
from __future__ import annotations

import functools
from typing import TYPE_CHECKING

import numpy as np

from ltlkit._monitor_run import SATISFIED, VIOLATED, dense_successors, loop_accepts
from ltlkit._types import Semantics
from ltlkit.errors import FormulaError

if TYPE_CHECKING:  # pragma: no cover
    from ltlkit._spot.automata import Tables
    from ltlkit._spot.tables import TableKind

__all__ = ["compile_formula", "end_table", "kernel_tables", "monitor_aps", "word_tables"]


@functools.lru_cache(maxsize=256)
def compile_formula(text: str, semantics: Semantics, aps: tuple[str, ...] | None,
             folder: str | None = None) -> tuple[Tables, tuple[str, ...], np.ndarray]:
    from ltlkit._spot.automata import compile_tables, formula_aps

    aps = monitor_aps(text, formula_aps(text), aps)
    kind: TableKind = "finite" if semantics == "finite" else "parity"
    if folder is None:
        tables = compile_tables(text, kind)
    else:
        from pathlib import Path

        from ltlkit._monitor_cache import cached_tables

        tables = cached_tables(text, kind, Path(folder), compile_tables)
    cols = np.array([aps.index(a) for a in tables.aps], dtype=np.int64)
    return tables, aps, cols


def monitor_aps(text: str, own: tuple[str, ...], aps: tuple[str, ...] | None
                ) -> tuple[str, ...]:
    """The columns of a check of ``text``: ``aps``, or the formula's own propositions
    ``own`` (sorted) when None; FormulaError if ``aps`` lacks one of ``own`` or repeats one."""
    if aps is None:
        return own
    missing = [a for a in own if a not in aps]
    if missing:
        raise FormulaError(f"proposition {missing[0]!r} of {text!r} is not among the "
                           f"monitor's propositions {list(aps)}")
    if len(set(aps)) != len(aps):
        raise FormulaError(f"duplicate propositions in aps {list(aps)}")
    return aps


@functools.lru_cache(maxsize=256)
def kernel_tables(t: Tables, semantics: Semantics, cols: tuple[int, ...]
                   ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, int]:
    """The kernel's tables: letters coded over the ``m`` propositions the automaton reads
    (bit j = monitor column ``cols[j]``), ``dst (2^m, n)``, and ``end (2^m, n)`` int8 the
    verdict of a trace ending undecided in a state after a letter."""
    m = len(cols)
    dst, color = dense_successors(t, tuple(range(m)), m)                # (2^m, n)
    return (np.array(cols, dtype=np.int64), dst.astype(np.int32), t.status.astype(np.int8),
            end_table(t, semantics, dst, color), t.initial)


@functools.lru_cache(maxsize=256)
def word_tables(t: Tables, semantics: Semantics, cols: tuple[int, ...], k: int
                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray, int]:
    """:func:`kernel_tables` for :func:`ltlkit._monitor_kernel.run_words`: ``dst``, ``end``
    indexed by letter codes over all ``k`` monitor columns (``cols``: those the automaton
    reads), ``status``, ``initial``."""
    dst, color = dense_successors(t, cols, k)                            # (2^k, n)
    return (dst.astype(np.int32), t.status.astype(np.int8), end_table(t, semantics, dst, color),
            t.initial)


def end_table(t: Tables, semantics: Semantics, dst: np.ndarray, color: np.ndarray
               ) -> np.ndarray:
    """``(C, n)`` int8: the verdict of a walk ending undecided in a state after a letter."""
    if semantics == "finite":
        end = np.where(t.accepting, SATISFIED, VIOLATED)[None, :].repeat(dst.shape[0], 0)
    elif semantics == "rv":
        end = t.status[None, :].repeat(dst.shape[0], 0)
    else:
        end = np.where(loop_accepts(dst, color), SATISFIED, VIOLATED)
    return np.ascontiguousarray(end, dtype=np.int8)
