"""Trace readers and writers (JSON, CSV, Spot words); see :mod:`ltlkit.trajectory`.

Steps count from 0. A loop (``Trace.loop``) travels as ``"loop": k`` in JSON, a ``# loop: k``
comment line in CSV (as in trajectory CSV), and as ``cycle{...}`` in Spot's word syntax
(``a & !b; !a & b; cycle{c; d}``: the steps before ``cycle`` are the prefix, the steps inside
repeat forever). In a word a step is a conjunction of literals; propositions a step does not
name are false there (a trace has one valuation per step, where a Spot letter may leave some
open). Text without ``cycle{...}`` is a finite trace (no loop), which Spot itself does not read.
"""
from __future__ import annotations

import json
import re
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from ltlkit import _io
from ltlkit._names import check_ap_name
from ltlkit._trajectory_io import csv_loop, loop_header
from ltlkit.errors import TraceError

if TYPE_CHECKING:  # pragma: no cover
    from ltlkit.trajectory import Trace

__all__ = ["from_csv", "from_json", "from_word", "to_word", "write"]

#: the suffix of trace files holding one Spot word
WORD_SUFFIX = ".word"


def from_json(doc: Any, cls: type[Trace]) -> Trace:
    """A trace (a ``cls``: the Trace class, passed in so this module sits below the type it
    builds) from a parsed JSON document: a list of lists of true propositions, a Spot word (a
    string), or ``{"aps": [...], "trace": <list or word>, "loop": k}``."""
    aps = None
    loop = None
    if isinstance(doc, dict):
        unknown = sorted(set(doc) - {"aps", "trace", "loop"})
        if unknown:
            raise TraceError(f"unknown field {_io.short(unknown[0])} (expected 'aps', 'trace' "
                             "and 'loop')")
        if "trace" not in doc:
            raise TraceError("missing field 'trace'")
        aps = doc.get("aps")
        if aps is not None and not isinstance(aps, list):
            raise TraceError("field 'aps' must be a list of proposition names")
        loop = doc.get("loop")
        if loop is not None and (not isinstance(loop, int) or isinstance(loop, bool)):
            raise TraceError(f"field 'loop' must be a step number (0-based) or null, got "
                             f"{_io.short(loop)}")
        doc = doc["trace"]
    if isinstance(doc, str):
        if loop is not None:
            raise TraceError("field 'loop' given with a Spot word: the word's cycle{...} is "
                             "its loop; give one of them")
        return from_word(doc, cls, aps=aps)
    if not isinstance(doc, list):
        raise TraceError("expected a list of lists of true propositions (or a Spot word)")
    return cls.from_sets(doc, aps=aps, loop=loop)


_TRUE = {"1", "true", "t", "yes"}
_FALSE = {"0", "false", "f", "no", ""}


def from_csv(text: str, cls: type[Trace]) -> Trace:
    """A trace (a ``cls``) from CSV text: a header of propositions, rows of 0/1, maybe a
    ``# loop: k`` line."""
    rows = _io.csv_rows(text, TraceError)
    if not rows:
        raise TraceError("empty file")
    header_line, header = rows[0]
    aps = [h.strip() for h in header]
    for ap in aps:
        why = check_ap_name(ap)
        if why:
            raise TraceError(f"header (line {header_line}): {why}")
    vals = np.zeros((len(rows) - 1, len(aps)), dtype=bool)  # (T, n_ap)
    for t, (line, row) in enumerate(rows[1:]):
        if len(row) != len(aps):
            raise TraceError(f"step {t} (line {line}): ragged row: expected {len(aps)} "
                             f"values, got {len(row)}")
        for j, cell in enumerate(row):
            c = cell.strip().lower()
            if c in _TRUE:
                vals[t, j] = True
            elif c not in _FALSE or c == "":
                raise TraceError(f"step {t} (line {line}), proposition {aps[j]!r}: "
                                 f"expected 0 or 1, got {_io.short(cell)}")
    if vals.shape[0] == 0:
        raise TraceError("empty trace: no steps after the header")
    return cls(tuple(aps), vals, loop=csv_loop(text, vals.shape[0], TraceError))


# ----------------------------------------------------------------------------- Spot words

_TOKEN = re.compile(r"\s*(?:(?P<name>[A-Za-z_][A-Za-z0-9_]*|[01](?![A-Za-z0-9_]))"
                    r"|(?P<op>[!&;{}()|])|(?P<other>\S))")


def _tokens(text: str) -> list[tuple[str, str, int]]:
    """``(kind, text, column)`` tokens; kind is ``name``, ``op`` or ``other``; columns from 1."""
    out: list[tuple[str, str, int]] = []
    pos = 0
    while True:
        match = _TOKEN.match(text, pos)
        if match is None:  # only blanks are left
            return out
        kind = match.lastgroup or "other"
        out.append((kind, match.group(kind), match.start(kind) + 1))
        pos = match.end()


class _WordReader:
    """A recursive-descent reader of ``step; ...; cycle{step; ...}``, one step a conjunction
    of literals (``a``, ``!a``, ``1``/``true``, parenthesised)."""

    def __init__(self, text: str) -> None:
        self.text = text
        self.tokens = _tokens(text)
        self.i = 0

    def fail(self, why: str, column: int | None = None) -> TraceError:
        if column is None:
            column = self.tokens[self.i][2] if self.i < len(self.tokens) else len(self.text) + 1
        return TraceError(f"Spot word, column {column}: {why}: {_io.short(self.text)}")

    def peek(self) -> str | None:
        return self.tokens[self.i][1] if self.i < len(self.tokens) else None

    def take(self, want: str) -> None:
        if self.peek() != want:
            got = self.peek()
            raise self.fail(f"expected {want!r}" + ("" if got is None else f", got {got!r}"))
        self.i += 1

    def word(self) -> tuple[list[dict[str, bool]], int | None]:
        steps: list[dict[str, bool]] = []
        loop = None
        while True:
            if self.peek() == "cycle" and self.i + 1 < len(self.tokens) \
                    and self.tokens[self.i + 1][1] == "{":
                self.i += 2
                loop = len(steps)
                steps.append(self.step())
                while self.peek() == ";":
                    self.i += 1
                    steps.append(self.step())
                self.take("}")
                if self.peek() is not None:
                    raise self.fail("nothing may follow cycle{...}")
                return steps, loop
            steps.append(self.step())
            if self.peek() is None:
                return steps, loop
            self.take(";")

    def step(self) -> dict[str, bool]:
        literals: dict[str, bool] = {}
        self.conjunction(literals)
        return literals

    def conjunction(self, literals: dict[str, bool]) -> None:
        self.literal(literals)
        while self.peek() == "&":
            self.i += 1
            self.literal(literals)
        if self.peek() == "|":
            raise self.fail("a trace step is one valuation: use & and ! only, not |")

    def literal(self, literals: dict[str, bool]) -> None:
        if self.i >= len(self.tokens):
            raise self.fail("expected a proposition")
        kind, text, column = self.tokens[self.i]
        self.i += 1
        if text == "(":
            self.conjunction(literals)
            self.take(")")
            return
        value = True
        if text == "!":
            if self.i >= len(self.tokens) or self.tokens[self.i][0] != "name":
                raise self.fail("! applies to a proposition here")
            kind, text, column = self.tokens[self.i]
            self.i += 1
            value = False
        if kind != "name":
            raise self.fail(f"expected a proposition, got {text!r}", column)
        if text in ("1", "true", "0", "false"):
            if (text in ("1", "true")) != value:
                raise self.fail("a step cannot be false", column)
            return
        why = check_ap_name(text)
        if why:
            raise self.fail(why, column)
        if literals.get(text, value) != value:
            raise self.fail(f"{text!r} is both true and false in one step", column)
        literals[text] = value


def from_word(text: str, cls: type[Trace], aps: Sequence[str] | None = None) -> Trace:
    """A trace (a ``cls``) from Spot's word syntax (``a; !a & b; cycle{c; d}``); ``aps`` fixes
    the columns (default: every proposition the word names, sorted). TraceError with the
    column."""
    if not isinstance(text, str):
        raise TraceError(f"a Spot word must be text, got {type(text).__name__}")
    text = text.strip()
    reader = _WordReader(text)
    if not reader.tokens:
        raise TraceError("empty trace: the Spot word has no steps")
    steps, loop = reader.word()
    names = sorted({a for s in steps for a in s}) if aps is None else list(aps)
    index = {a: j for j, a in enumerate(names)}
    vals = np.zeros((len(steps), len(names)), dtype=bool)  # (T, n_ap)
    for t, literals in enumerate(steps):
        for ap, value in literals.items():
            j = index.get(ap)
            if j is None:
                raise TraceError(f"Spot word, step {t}: proposition {ap!r} is not one of the "
                                 f"declared aps {names}")
            vals[t, j] = value
    return cls(tuple(names), vals, loop=loop)


def to_word(trace: Trace) -> str:
    """The trace in Spot's word syntax, every proposition of ``trace.aps`` named in every step
    (``1`` for a trace without propositions). With a loop the text is a word Spot reads
    (``spot.parse_word``); without one it has no ``cycle{...}`` (a finite trace: for the lasso
    reading write ``trace.with_loop(trace.T - 1)``)."""
    steps = [" & ".join(a if v else f"!{a}" for a, v in zip(trace.aps, row, strict=True)) or "1"
             for row in trace.valuations]
    if trace.loop is None:
        return "; ".join(steps)
    cycle = "cycle{" + "; ".join(steps[trace.loop:]) + "}"
    return "; ".join([*steps[:trace.loop], cycle])


def write(trace: Trace, path: Path) -> None:
    """Write ``.json`` (``{"aps", "trace"[, "loop"]}``), ``.csv`` (0/1 columns, a ``# loop: k``
    line first when there is a loop) or ``.word`` (:func:`to_word`) by suffix; raises
    :class:`TraceError` ``"<path>: cannot write (<reason>)"`` when the file cannot be written.
    The file is replaced atomically: a failed write leaves an earlier file intact."""
    suffix = path.suffix.lower()
    if suffix == ".json":
        doc: dict[str, Any] = {"aps": list(trace.aps),
                               "trace": [sorted(s) for s in trace.sets()]}
        if trace.loop is not None:
            doc["loop"] = trace.loop
        text = json.dumps(doc) + "\n"
    elif suffix == ".csv":
        lines = [*loop_header(trace.loop), ",".join(trace.aps)]
        lines += [",".join("1" if v else "0" for v in row) for row in trace.valuations]
        text = "\n".join(lines) + "\n"
    elif suffix == WORD_SUFFIX:
        text = to_word(trace) + "\n"
    else:
        raise TraceError(f"{path}: unsupported trace format (use .json, .csv or .word)")
    _io.write_text(path, text, TraceError)
