"""Trace readers and writers (JSON, CSV); see :mod:`ltlkit.trajectory`. Steps count from 0."""
from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from ltlkit import _io
from ltlkit.errors import TraceError
from ltlkit.trajectory import Trace, check_ap_name

__all__ = ["from_csv", "from_json", "write"]


def from_json(doc: Any) -> Trace:
    """A trace from a parsed JSON document (list of lists, or {aps, trace})."""
    aps = None
    if isinstance(doc, dict):
        unknown = sorted(set(doc) - {"aps", "trace"})
        if unknown:
            raise TraceError(f"unknown field {_io.short(unknown[0])} (expected 'aps' and 'trace')")
        if "trace" not in doc:
            raise TraceError("missing field 'trace'")
        aps = doc.get("aps")
        if aps is not None and not isinstance(aps, list):
            raise TraceError("field 'aps' must be a list of proposition names")
        doc = doc["trace"]
    if not isinstance(doc, list):
        raise TraceError("expected a list of lists of true propositions")
    return Trace.from_sets(doc, aps=aps)


_TRUE = {"1", "true", "t", "yes"}
_FALSE = {"0", "false", "f", "no", ""}


def from_csv(text: str) -> Trace:
    """A trace from CSV text: a header of propositions, rows of 0/1."""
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
    return Trace(tuple(aps), vals)


def write(trace: Trace, path: Path) -> None:
    """Write ``.json`` (``{"aps", "trace"}``) or ``.csv`` (0/1 columns) by suffix; raises
    :class:`TraceError` ``"<path>: cannot write (<reason>)"`` when the file cannot be written.
    The file is replaced atomically: a failed write leaves an earlier file intact."""
    suffix = path.suffix.lower()
    if suffix == ".json":
        doc = {"aps": list(trace.aps), "trace": [sorted(s) for s in trace.sets()]}
        text = json.dumps(doc) + "\n"
    elif suffix == ".csv":
        lines = [",".join(trace.aps)]
        lines += [",".join("1" if v else "0" for v in row) for row in trace.valuations]
        text = "\n".join(lines) + "\n"
    else:
        raise TraceError(f"{path}: unsupported trace format (use .json or .csv)")
    _io.write_text(path, text, TraceError)
