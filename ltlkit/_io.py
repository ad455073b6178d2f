"""Small file helpers shared by the workspace, trajectory and trace readers and writers."""
from __future__ import annotations

import csv
import io
import json
from pathlib import Path
from typing import Any

__all__ = ["cannot_write", "csv_rows", "prefixed", "read_json", "read_text", "write_text"]


def prefixed(path: Path, exc: Exception) -> str:
    """``"<path>: <message>"`` unless the message already names the file."""
    msg = str(exc)
    return msg if msg.startswith(str(path)) else f"{path}: {msg}"


def read_text(path: Path, error: type[Exception]) -> str:
    """The file's text, or ``error`` naming the file when it cannot be read."""
    try:
        return path.read_text(encoding="utf-8-sig")
    except FileNotFoundError:
        raise error("file not found") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise error(f"cannot read file: {exc}") from None


def cannot_write(path: Path | str, exc: OSError, error: type[Exception]) -> Exception:
    """``error("<path>: cannot write (<reason>)")`` for an OSError raised while writing."""
    return error(f"{path}: cannot write ({exc.strerror or exc})")


def write_text(path: Path, text: str, error: type[Exception]) -> None:
    """Write UTF-8 ``text`` to ``path``; an OSError becomes ``error`` naming the file."""
    try:
        path.write_text(text, encoding="utf-8")
    except OSError as exc:
        raise cannot_write(path, exc, error) from None


def read_json(path: Path, error: type[Exception]) -> Any:
    """Parsed JSON, or ``error`` naming the line and column of a syntax error."""
    text = read_text(path, error)
    if not text.strip():
        raise error("empty file")
    try:
        return json.loads(text)
    except json.JSONDecodeError as exc:
        raise error(f"invalid JSON at line {exc.lineno}, column {exc.colno}: {exc.msg}") from None


def csv_rows(text: str) -> list[tuple[int, list[str]]]:
    """Non-blank CSV rows with their 1-based line numbers; ``#`` lines are comments."""
    out = []
    reader = csv.reader(io.StringIO(text))
    for row in reader:
        line = reader.line_num
        if not row or all(not c.strip() for c in row):
            continue
        if row[0].lstrip().startswith("#"):
            continue
        out.append((line, row))
    return out
