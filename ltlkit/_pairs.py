"""Pairs of a formula and a trajectory or trace, as ``ltlkit check --pairs`` and
:func:`ltlkit.check_many` read them, and the loader that tells trace files from trajectory
files by their content.

A *pairs file* is a CSV file (a header row) or a JSON Lines file (``.jsonl``, ``.ndjson``,
``.json``: one JSON object a line) whose rows have ``formula`` (Spot syntax) and either
``trajectory`` (a path to a trajectory or trace file, relative to the pairs file's folder) or
``trace`` (inline: a JSON list of lists of true propositions, or a Spot word such as
``a; !a & b; cycle{c}``). Other columns are ignored. Rows are numbered from 1: CSV rows after
the header, JSON Lines by line (blank lines skipped). A *pairs folder* holds pairs files: every
``*.csv``, ``*.jsonl`` and ``*.ndjson`` file directly in it (not in subfolders), in name order.
"""
from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Any

from ltlkit import _io
from ltlkit.errors import DataError, TraceError, TrajectoryError

if TYPE_CHECKING:  # pragma: no cover
    from ltlkit.trajectory import Trace, Trajectory

__all__ = ["PAIRS_SUFFIXES", "is_trace_doc", "load_source", "pair_formula", "pair_source",
           "pairs_files", "read_pairs", "where"]

#: the suffixes of the pairs files of a pairs folder
PAIRS_SUFFIXES = (".csv", ".jsonl", ".ndjson")


def pairs_files(path: Path) -> list[Path]:
    """``[path]`` for a pairs file; the pairs files of a pairs folder, in name order
    (DataError when it has none, or when ``path`` does not exist)."""
    if path.is_dir():
        files = sorted(p for p in path.iterdir()
                       if p.is_file() and p.suffix.lower() in PAIRS_SUFFIXES)
        if not files:
            raise DataError(f"{path}: a pairs folder with no pairs file "
                            f"({', '.join('*' + s for s in PAIRS_SUFFIXES)})")
        return files
    if not path.exists():
        raise DataError(f"{path}: no such pairs file or folder")
    return [path]


def where(path: Path, number: int) -> str:
    """``"<path> row N"`` (CSV) or ``"<path> line N"`` (JSON Lines): how messages name a row."""
    return f"{path} {'line' if path.suffix.lower() != '.csv' else 'row'} {number}"


def load_source(path: Path) -> Trace | Trajectory:
    """A Trace (trace files) or Trajectory (trajectory files), told apart by content."""
    from ltlkit.trajectory import Trace, Trajectory

    if not path.is_file():
        raise TrajectoryError(f"{path}: no such file")
    suffix = path.suffix.lower()
    if suffix == ".json":
        try:
            doc = _io.loads_json(_io.read_text(path, TrajectoryError), TrajectoryError)
        except TrajectoryError as exc:
            raise TrajectoryError(f"{path}: not valid JSON ({exc})") from None
        return Trace.load(path) if is_trace_doc(doc) else Trajectory.load(path)
    if suffix == ".word":
        return Trace.load(path)
    if suffix == ".csv":
        try:  # the first record that is not a comment (such as '# loop: 3'; BOM dropped:
            # Excel exports); a malformed one names its line
            text = _io.read_text(path, TrajectoryError)
            records = (cells for _, cells in _io.csv_records(text, TrajectoryError)
                       if cells and not cells[0].lstrip().startswith("#"))
            header = next(records, [])
        except TrajectoryError as exc:
            raise TrajectoryError(_io.prefixed(path, exc)) from None
        names = {h.strip().lower() for h in header}
        return Trajectory.load(path) if names and names <= {"x", "y", "z", "t"} \
            else Trace.load(path)
    return Trajectory.load(path)


def is_trace_doc(doc: Any) -> bool:
    """A trace document: ``{"trace": ...}``, a Spot word (a string), ``[]``, ``[[], ...]``, or
    a list whose elements
    (steps, and the items of list steps) hold at least as many strings as numbers -- so a
    malformed trace such as ``[["stove"], "bowl"]`` or ``[["stove"], [3]]`` reaches
    :meth:`Trace.load` and its message, while ``[[0.1, 0.1], [0.2, "y"]]`` stays a trajectory."""
    if isinstance(doc, dict):
        return "trace" in doc
    if isinstance(doc, str):
        return True
    if not isinstance(doc, list):
        return False
    leaves = [a for step in doc for a in (step if isinstance(step, list) else [step])]
    strings = sum(isinstance(a, str) for a in leaves)
    numbers = sum(isinstance(a, (int, float)) and not isinstance(a, bool) for a in leaves)
    return strings >= numbers if strings else not leaves


def read_pairs(path: Path, *, lenient: bool = False) -> list[tuple[int, Any]]:
    """Rows ``(number, fields)``: CSV rows numbered from 1 after the header, JSON Lines by
    line. A row that cannot be read (a JSON line that is not an object, a CSV row with more
    fields than the header) raises DataError naming it; when ``lenient`` it is returned as
    ``(number, DataError)`` instead, for the caller to report in that row. A file that
    cannot be read, or holds no pairs, raises either way."""
    try:
        text = path.read_text(encoding="utf-8-sig")  # a BOM (Excel export) is not a header
    except (OSError, UnicodeDecodeError) as exc:
        reason = exc.strerror if isinstance(exc, OSError) else f"not UTF-8: {exc.reason}"
        raise DataError(f"{path}: cannot read pairs file ({reason})") from None
    rows: list[tuple[int, Any]] = []
    if path.suffix.lower() in (".jsonl", ".ndjson", ".json"):
        for number, line in enumerate(text.splitlines(), start=1):
            if not line.strip():
                continue
            try:
                try:
                    doc = _io.loads_json(line, DataError)  # a key given twice is refused
                except DataError as exc:
                    raise DataError(f"{path} line {number}: not valid JSON ({exc})") from None
                if not isinstance(doc, dict):
                    raise DataError(f"{path} line {number}: expected a JSON object")
            except DataError as exc:
                if not lenient:
                    raise
                doc = exc
            rows.append((number, doc))
    else:
        rows = _csv_pairs(path, text, lenient)
    if not rows:
        raise DataError(f"{path}: no pairs")
    return rows


def _csv_pairs(path: Path, text: str, lenient: bool = False) -> list[tuple[int, Any]]:
    """CSV rows as :class:`csv.DictReader` reads them (blank lines skipped, missing fields
    None), numbered from 1 after the header; a malformed record names its line and column."""
    records = (r for _, r in _io.csv_records(text, DataError) if r)
    try:
        header = next(records, [])
        rows: list[tuple[int, Any]] = []
        for number, cells in enumerate(records, start=1):
            if len(cells) > len(header):
                bad = DataError(f"{path} row {number}: {len(cells) - len(header)} more "
                                f"field(s) than the header {header} (quote a formula with "
                                "commas)")
                if not lenient:
                    raise bad
                rows.append((number, bad))
                continue
            fields = {**dict.fromkeys(header), **dict(zip(header, cells, strict=False))}
            rows.append((number, fields))
    except DataError as exc:
        raise DataError(_io.prefixed(path, exc)) from None
    return rows


def _given(value: Any) -> bool:
    return value not in (None, "")


def pair_formula(where: str, row: dict[str, Any]) -> str:
    formula = row.get("formula")
    if not _given(formula):
        raise DataError(f"{where}: missing column 'formula'")
    if not isinstance(formula, str):
        raise DataError(f"{where}, column 'formula': not a string: {formula!r}")
    if not formula.strip():
        raise DataError(f"{where}: missing column 'formula' (the value is blank)")
    return formula


def pair_source(path: Path, where: str, row: dict[str, Any]) -> Path | list | Trace:
    trajectory, trace = row.get("trajectory"), row.get("trace")
    if _given(trajectory) and _given(trace):
        raise DataError(f"{where}: both 'trajectory' and 'trace' given (ambiguous); give one")
    if _given(trajectory):
        source = Path(str(trajectory))
        return source if source.is_absolute() else path.parent / source
    if not _given(trace):
        raise DataError(f"{where}: missing column 'trajectory' or 'trace'")
    if isinstance(trace, str):
        if not trace.lstrip().startswith(("[", "{", '"')):  # not JSON: a Spot word
            return _word(where, trace)
        try:
            trace = _io.loads_json(trace, DataError)  # nesting too deep is a DataError too
        except DataError as exc:
            raise DataError(f"{where}, column 'trace': not valid JSON ({exc})") from None
        if isinstance(trace, str):
            return _word(where, trace)
    if not isinstance(trace, list):
        raise DataError(f"{where}, column 'trace': expected a list of lists of propositions "
                        "or a Spot word")
    return trace


def _word(where: str, text: str) -> Trace:
    """A pairs row's ``trace`` given as a Spot word (``a; cycle{b}``)."""
    from ltlkit.trajectory import Trace

    try:
        return Trace.from_word(text)
    except TraceError as exc:
        raise DataError(f"{where}, column 'trace': {exc}") from None


