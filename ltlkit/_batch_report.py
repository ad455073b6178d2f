"""The report of :func:`ltlkit.check_many` (and of :func:`ltlkit.generate_many`, with its own
:class:`Schema`): one row per pair, JSON Lines or CSV, appended as batches finish and read back
by a re-run, which skips the pairs already done.

Columns (:data:`COLUMNS`): ``key`` (the pair's id: ``<pairs file>:<row>``, or the index of
a pair given in Python), ``digest`` (of the formula, the source and the options: a re-run
skips a key only when its digest is the same), ``formula``, ``source`` (the path, or
``(inline)``), ``verdict``, ``ok``, ``semantics``, ``step``, ``valuation``, ``reason``,
``length``, ``loop``, ``lap``, ``warnings`` and ``error`` (why the pair could not be
checked; empty when it was). In CSV, ``valuation`` and ``warnings`` are JSON lists and empty
cells are None. Rows are in the order their batches finished, not the pairs' order.

Resuming: a row with an error is not done (it is checked again, the file may have been fixed);
a last line cut short by a crash (no final newline, or not parseable) is dropped and its pair
checked again; when the file holds rows to drop it is first rewritten atomically with only the
rows kept. Then new rows are appended, flushed (and fsynced) once per batch.
"""
from __future__ import annotations

import csv
import io
import json
import os
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import IO, Any

from ltlkit import _io
from ltlkit.errors import DataError

__all__ = ["CHECK", "COLUMNS", "REPORT_SUFFIXES", "Report", "Schema", "collect"]

COLUMNS = ("key", "digest", "formula", "source", "verdict", "ok", "semantics", "step",
           "valuation", "reason", "length", "loop", "lap", "warnings", "error")
REPORT_SUFFIXES = (".jsonl", ".csv")


@dataclass(frozen=True)
class Schema:
    """A report's columns (``key``, ``digest`` and ``error`` among them) and how a CSV cell
    reads back: ``ints``, ``floats``, ``bools`` (``true``/``false``) and ``json`` columns
    (lists or objects, JSON text in a cell); the other columns are text."""

    columns: tuple[str, ...]
    ints: tuple[str, ...] = ()
    floats: tuple[str, ...] = ()
    bools: tuple[str, ...] = ()
    json: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        missing = {"key", "digest", "error"} - set(self.columns)
        typed = {*self.ints, *self.floats, *self.bools, *self.json}
        if missing or not typed <= set(self.columns):
            raise DataError(f"internal: a report schema needs key, digest and error "
                            f"(missing {sorted(missing)}) and types only for its columns")


#: the columns of :func:`ltlkit.check_many`'s report
CHECK = Schema(COLUMNS, ints=("step", "length", "loop", "lap"), bools=("ok",),
               json=("valuation", "warnings"))


class Report:
    """An append-only report file (``.jsonl`` or ``.csv``); :meth:`load` the rows done, then
    :meth:`append` batches, then :meth:`close`."""

    def __init__(self, path: str | Path, schema: Schema = CHECK) -> None:
        self.path = Path(path)
        self.schema = schema
        suffix = self.path.suffix.lower()
        if suffix not in REPORT_SUFFIXES:
            raise DataError(f"{self.path}: a report must be .jsonl or .csv, not "
                            f"{suffix or 'no suffix'!r}")
        self.csv = suffix == ".csv"
        self._fh: IO[str] | None = None

    def load(self) -> dict[str, dict[str, Any]]:
        """The rows already done, by key (the last row of a key wins; error rows and a cut
        last line left out); rewrites the file first when it holds rows to drop."""
        if not self.path.exists():
            _io.atomic_write(self.path, self._header(), error=DataError)
            return {}
        text = _io.read_text(self.path, DataError)
        rows, dropped = self._parse(text)
        done = {r["key"]: r for r in rows}
        kept = {k: r for k, r in done.items() if r.get("error") in (None, "")}
        if dropped or len(kept) != len(rows):
            _io.atomic_write(self.path, self._header() + self._lines(kept.values()),
                             error=DataError)
        elif text and not text.endswith("\n"):  # pragma: no cover - _parse drops such a line
            raise DataError(f"{self.path}: internal error: unterminated line kept")
        return kept

    def done(self, items: Sequence[Any], what: str, options: str) -> dict[str, dict[str, Any]]:
        """The rows already done for ``items`` (objects with ``key``, ``digest`` and
        ``error``), by key; DataError when a row was written for another item (same key,
        another digest): ``what`` names an item ("pair"), ``options`` what the digest holds."""
        rows = self.load()
        done = {}
        for item in items:
            row = rows.get(item.key)
            if row is None or item.error is not None:
                continue
            if row.get("digest") != item.digest:
                raise DataError(f"{self.path}: row {item.key!r} was written for another {what} "
                                f"or other options ({options}): give another report, or "
                                "remove this one to run again")
            done[item.key] = row
        return done

    def append(self, rows: Sequence[dict[str, Any]]) -> None:
        """Append ``rows`` and flush them to disk (one batch)."""
        if not rows:
            return
        if self._fh is None:
            try:
                self._fh = open(self.path, "a", encoding="utf-8", newline="")
            except OSError as exc:
                raise _io.cannot_write(self.path, exc, DataError) from None
        self._fh.write(self._lines(rows))
        self._fh.flush()
        os.fsync(self._fh.fileno())

    def close(self) -> None:
        if self._fh is not None:
            self._fh.close()
            self._fh = None

    # -- formats -----------------------------------------------------------------------------
    def _header(self) -> str:
        return ",".join(self.schema.columns) + "\r\n" if self.csv else ""

    def _lines(self, rows: Iterable[dict[str, Any]]) -> str:
        columns = self.schema.columns
        if not self.csv:
            return "".join(json.dumps({c: r.get(c) for c in columns}) + "\n" for r in rows)
        out = io.StringIO()
        writer = csv.writer(out)
        for r in rows:
            writer.writerow([_cell(self.schema, c, r.get(c)) for c in columns])
        return out.getvalue()

    def _parse(self, text: str) -> tuple[list[dict[str, Any]], bool]:
        """The complete rows, and whether a cut last line was dropped."""
        cut = bool(text) and not text.endswith("\n")
        body = text[:text.rfind("\n") + 1] if cut else text
        rows = _csv_rows(self.path, body, self.schema) if self.csv \
            else _json_rows(self.path, body)
        return rows, cut


def collect(batches: Iterable[Sequence[dict[str, Any]]], sink: Report | None,
            results: dict[str, dict[str, Any]], bar: Any) -> None:
    """Record each batch of rows as it finishes: appended to the report ``sink`` (when
    given), into ``results`` by key, ``bar`` (a progress bar) advanced; the report is closed
    at the end, also when a batch raises."""
    try:
        with bar:
            for rows in batches:
                if sink is not None:
                    sink.append(rows)
                results.update((r["key"], r) for r in rows)
                bar.update(len(rows))
    finally:
        if sink is not None:
            sink.close()


def _cell(schema: Schema, column: str, value: Any) -> str:
    if value is None:
        return ""
    if column in schema.json:
        return json.dumps(value)
    if isinstance(value, bool):
        return "true" if value else "false"
    return str(value).replace("\r", " ").replace("\n", " ")  # one record per line


def _json_rows(path: Path, text: str) -> list[dict[str, Any]]:
    rows = []
    lines = text.splitlines()
    for number, line in enumerate(lines, start=1):
        if not line.strip():
            continue
        try:
            doc = _io.loads_json(line, DataError)
        except DataError as exc:
            if number == len(lines):  # a last line cut mid-way, then a newline: redo it
                continue
            raise DataError(f"{path} line {number}: not a report row ({exc}); use another "
                            "--report or remove the file") from None
        if not isinstance(doc, dict) or not isinstance(doc.get("key"), str):
            raise DataError(f"{path} line {number}: not a report row (no 'key'); use another "
                            "--report or remove the file")
        rows.append(doc)
    return rows


def _csv_rows(path: Path, text: str, schema: Schema) -> list[dict[str, Any]]:
    records = [(n, r) for n, r in _io.csv_records(text, DataError) if r]
    if not records:
        return []
    columns = schema.columns
    if tuple(records[0][1]) != columns:
        raise DataError(f"{path}: not a report (its header is not {','.join(columns)}); use "
                        "another --report or remove the file")
    rows = []
    for i, (number, cells) in enumerate(records[1:], start=2):
        if len(cells) != len(columns):
            if i == len(records):  # a cut last record: redo it
                continue
            raise DataError(f"{path} line {number}: {len(cells)} fields, a report row has "
                            f"{len(columns)}")
        try:
            rows.append(_typed(schema, dict(zip(columns, cells, strict=True))))
        except (ValueError, DataError) as exc:
            raise DataError(f"{path} line {number}: not a report row ({exc})") from None
    return rows


def _typed(schema: Schema, row: dict[str, Any]) -> dict[str, Any]:
    """A CSV row with the JSON types back (ints, floats, bools, lists, None for empty
    cells)."""
    out: dict[str, Any] = {}
    for column, cell in row.items():
        if cell == "":
            out[column] = None
        elif column in schema.ints:
            out[column] = int(cell)
        elif column in schema.floats:
            out[column] = float(cell)
        elif column in schema.bools:
            out[column] = cell == "true"
        elif column in schema.json:
            out[column] = _io.loads_json(cell, DataError)
        else:
            out[column] = cell
    return out
