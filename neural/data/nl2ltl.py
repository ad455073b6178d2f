"""Loader for instruction→LTL pairs beyond the kitchen (the Lang2LTL "symbolic" CSV layout).

The file has columns ``pattern_type,props,utterance,ltl_formula``; formulas are in prefix
(LBT) notation (``& F a F b``, ``G i a F b``; ``i`` implies, ``e`` equivalence, ``M`` strong
release). :func:`load_nl2ltl` converts each to infix, parses it with :func:`ltlkit.parse` and
returns the pairs with a report of rows that failed (and why).
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from ltlkit import _io
from ltlkit.errors import DataError, LtlkitError

__all__ = ["COLUMNS", "NL2LTLPair", "NL2LTLReport", "load_nl2ltl", "prefix_to_infix"]

COLUMNS = ("pattern_type", "props", "utterance", "ltl_formula")
_UNARY = {"F": "F", "G": "G", "X": "X", "!": "!"}
_BINARY = {"&": "&", "|": "|", "U": "U", "M": "M", "R": "R", "W": "W", "i": "->", "e": "<->"}


@dataclass(frozen=True, eq=False)
class NL2LTLPair:
    """One utterance and its formula."""

    utterance: str
    formula: object  # ltlkit.Formula
    pattern_type: str
    props: tuple[str, ...]
    row: int  # 1-based data row in the file


@dataclass(frozen=True)
class NL2LTLReport:
    """Rows read, parsed and failed (row, reason) for one file."""

    path: str
    rows_read: int
    parsed: int
    failed: tuple[tuple[int, str], ...] = field(default=())

    def to_dict(self) -> dict[str, object]:
        """JSON-ready summary."""
        return {"path": self.path, "rows_read": self.rows_read, "parsed": self.parsed,
                "failed": [list(f) for f in self.failed]}


def prefix_to_infix(text: str) -> str:
    """``"& F a F b"`` → ``"(F a & F b)"``; raises :class:`DataError` on malformed input."""
    tokens = text.split()
    pos = 0

    def term() -> str:
        nonlocal pos
        if pos >= len(tokens):
            raise DataError(f"prefix formula {text!r} ends early (operand missing)")
        tok = tokens[pos]
        pos += 1
        if tok in _UNARY:
            return f"{_UNARY[tok]}({term()})"
        if tok in _BINARY:
            left = term()
            return f"({left} {_BINARY[tok]} {term()})"
        if tok in ("true", "false", "t", "f") or tok.isidentifier():
            return {"t": "true", "f": "false"}.get(tok, tok)
        raise DataError(f"prefix formula {text!r}: unexpected token {tok!r}")

    out = term()
    if pos != len(tokens):
        raise DataError(f"prefix formula {text!r}: {len(tokens) - pos} tokens left over")
    return out


def _find(path: str | Path) -> Path:
    p = Path(path)
    if p.is_dir():
        found = sorted(p.rglob("*.csv"))
        if not found:
            raise DataError(f"{p}: no CSV file with NL->LTL pairs found")
        return found[0]
    if not p.is_file():
        raise DataError(f"{p}: NL->LTL file not found")
    return p


def load_nl2ltl(path: str | Path) -> tuple[list[NL2LTLPair], NL2LTLReport]:
    """Read pairs from a CSV (or the first CSV under a directory such as ``../shared/nl2ltl``)."""
    from ltlkit.formula import parse

    file = _find(path)
    header, rows = _io.read_csv_dicts(file, DataError)
    if header[:4] != COLUMNS:
        raise DataError(f"{file}: header must start with {','.join(COLUMNS)}, got "
                        f"{','.join(header)}")
    pairs, failed = [], []
    for n, row in enumerate(rows, start=1):
        utt, ltl = (row.get("utterance") or "").strip(), (row.get("ltl_formula") or "").strip()
        if not utt or not ltl:
            failed.append((n, "empty utterance or formula"))
            continue
        try:
            formula = parse(prefix_to_infix(ltl))
        except LtlkitError as exc:
            failed.append((n, f"{ltl!r}: {str(exc).splitlines()[0]}"))
            continue
        props = tuple(p.strip(" '\"") for p in (row.get("props") or "").strip("[]").split(",")
                      if p.strip(" '\""))
        pairs.append(NL2LTLPair(utt, formula, (row.get("pattern_type") or "").strip(), props, n))
    return pairs, NL2LTLReport(str(file), len(rows), len(pairs), tuple(failed))
