"""Small file helpers shared by the readers and writers of workspaces, trajectories, traces,
certificates and the CLI's outputs.

Writing: every file ltlkit writes goes through :func:`atomic_write` (bytes or text) or
:func:`atomic_path` (a temporary path for writers that take a file name: ``np.savez``,
``fig.savefig``, ``torch.save``). The data goes to a temporary file in the target's folder,
which is flushed to disk and then renamed over the target with :func:`os.replace`; a writer
that fails, or a process killed half-way, leaves the earlier file as it was (a kill can leave
a ``.<name>.*.tmp<suffix>`` file behind, never a truncated target).

Reading: :func:`read_text`, :func:`read_json` / :func:`loads_json` and :func:`loads_yaml`
(keys given twice refused; YAML aliases too), :func:`csv_rows` (a malformed record named by
line and column). Each raises the caller's error class.
"""
from __future__ import annotations

import contextlib
import csv
import functools
import io
import json
import os
import reprlib
import stat
import tempfile
import threading
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from ltlkit.errors import DataError

__all__ = [
    "CSV_FIELD_LIMIT",
    "atomic_path",
    "atomic_write",
    "cannot_write",
    "csv_records",
    "csv_rows",
    "loads_json",
    "loads_yaml",
    "prefixed",
    "read_json",
    "read_text",
    "short",
    "write_text",
]

#: the longest CSV field read, in characters (the csv module's limit: 128 KiB)
CSV_FIELD_LIMIT = csv.field_size_limit()

_REPR = reprlib.Repr()
_REPR.maxstring = _REPR.maxother = 60
_REPR.maxlevel, _REPR.maxlist, _REPR.maxtuple, _REPR.maxdict, _REPR.maxset = 2, 4, 4, 4, 4
_SHORT = 160  # characters at most in a short() repr


def source_hash(root: Path, names: tuple[str, ...], salt: str) -> str:
    """SHA-256 over ``salt`` and the named files under ``root`` (name and bytes each): the
    code-version key of an on-disk cache (the monitor tables, the grammar's mask table)."""
    import hashlib

    digest = hashlib.sha256(salt.encode())
    for name in names:
        digest.update(name.encode())
        digest.update((root / name).read_bytes())
    return digest.hexdigest()


def short(value: Any) -> str:
    """A ``repr`` bounded in size (nesting, items and strings cut with ``...``; at most 160
    characters), for error messages about values read from files: a huge or self-similar
    value (a YAML alias bomb) never floods one, nor takes long to print."""
    text = _REPR.repr(value)
    return text if len(text) <= _SHORT else text[:_SHORT - 3] + "..."


def prefixed(path: Path, exc: Exception) -> str:
    """``"<path>: <message>"`` unless the message already names the file."""
    msg = str(exc)
    return msg if msg.startswith(str(path)) else f"{path}: {msg}"


# -- writing -------------------------------------------------------------------------------

def cannot_write(path: Path | str, exc: OSError, error: type[Exception]) -> Exception:
    """``error("<path>: cannot write (<reason>)")`` for an OSError raised while writing."""
    return error(f"{path}: cannot write ({exc.strerror or exc})")


_UMASK_LOCK = threading.Lock()
_APPENDED = (".npz", ".npy")  # suffixes np.savez and np.save add to a name lacking them


def _umask() -> int:
    """The process umask (read from /proc where it can be, so no other thread ever sees a
    changed umask; elsewhere set and restored under a lock)."""
    with contextlib.suppress(OSError, ValueError), open("/proc/self/status") as fh:
        for line in fh:
            if line.startswith("Umask:"):
                return int(line.split()[1], 8)
    with _UMASK_LOCK:
        mask = os.umask(0o022)
        os.umask(mask)
    return mask


def _target(path: Path) -> Path:
    """Where a write to ``path`` lands: a symlink's target, as with ``open(path, "w")``, so
    the link survives and the file it points to is the one replaced."""
    return Path(os.path.realpath(path)) if path.is_symlink() else path


def _mode(target: Path) -> int:
    """Permission bits for the new file: the replaced file's, else ``0o666`` less the umask
    (what ``open`` gives a new file; ``mkstemp`` alone would give ``0o600``)."""
    try:
        return stat.S_IMODE(os.stat(target).st_mode)
    except FileNotFoundError:
        return 0o666 & ~_umask()


def _fsync(path: Path, *, folder: bool = False) -> None:
    flags = os.O_RDONLY | (getattr(os, "O_DIRECTORY", 0) if folder else 0)
    try:
        fd = os.open(path, flags)
    except OSError:
        if folder:  # some platforms cannot open a folder: the rename is still atomic
            return
        raise
    try:
        os.fsync(fd)
    except OSError:
        if not folder:
            raise
    finally:
        os.close(fd)


@contextlib.contextmanager
def atomic_path(path: str | Path, *, error: type[Exception] | None = None) -> Iterator[Path]:
    """A temporary path in ``path``'s folder to write to; on a clean exit it replaces
    ``path`` atomically, on an exception it is removed and ``path`` is left as it was.

    The temporary name ends with ``path``'s suffix, so writers that choose the format by
    suffix (``fig.savefig``) or append one (``np.savez`` adds ``.npz``, ``np.save`` ``.npy``
    to names lacking it: the file they made is the one used) behave as with ``path``. The
    new file gets the permission bits of the file it replaces, else those of a new file
    under the umask.
    A symlink at ``path`` stays; its target is replaced. A read-only ``path`` is refused as
    ``open`` would refuse it. An OSError becomes ``error("<path>: cannot write (...)")``
    when ``error`` is given. (Replacing breaks a hard link: the other name keeps the old
    content.)
    """
    target = _target(Path(path))
    try:
        if target.is_file():  # a read-only file: the OSError that open(..., "w") would raise
            os.close(os.open(target, os.O_WRONLY))
        fd, name = tempfile.mkstemp(dir=target.parent, prefix=f".{target.name[:80]}.",
                                    suffix=f".tmp{target.suffix[:20]}")
        os.close(fd)
    except OSError as exc:
        if error is None:
            raise
        raise cannot_write(path, exc, error) from None
    tmp = Path(name)
    appended = [tmp.with_name(tmp.name + s) for s in _APPENDED]  # numpy's names for tmp
    try:
        yield tmp
        written = tmp
        if tmp.stat().st_size == 0:  # the writer may have made a file of another name
            written = next((a for a in appended if a.exists()), tmp)
        os.chmod(written, _mode(target))
        _fsync(written)
        os.replace(written, target)
        _fsync(target.parent, folder=True)
    except BaseException as exc:
        if error is not None and isinstance(exc, OSError):
            raise cannot_write(path, exc, error) from None
        raise
    finally:
        for leftover in (tmp, *appended):
            with contextlib.suppress(FileNotFoundError):
                leftover.unlink()


def atomic_write(path: str | Path, data: bytes | str, *,
                 error: type[Exception] | None = None) -> Path:
    """Write ``data`` (``str`` as UTF-8) to ``path`` atomically (see :func:`atomic_path`);
    returns ``path``. An OSError becomes ``error`` naming the file when ``error`` is given."""
    raw = data.encode("utf-8") if isinstance(data, str) else bytes(data)
    with atomic_path(path, error=error) as tmp, open(tmp, "wb") as fh:
        fh.write(raw)
    return Path(path)


def write_text(path: Path, text: str, error: type[Exception]) -> None:
    """Write UTF-8 ``text`` to ``path`` atomically; an OSError becomes ``error`` naming the
    file."""
    atomic_write(path, text, error=error)


# -- reading -------------------------------------------------------------------------------

def read_text(path: Path, error: type[Exception], *, limit: int | None = None) -> str:
    """The file's text, or ``error`` naming the file when it cannot be read (or is larger
    than ``limit`` bytes, when given)."""
    try:
        if limit is not None and path.stat().st_size > limit:
            raise error(f"file too large ({path.stat().st_size:,} bytes; at most {limit:,})")
        return path.read_text(encoding="utf-8-sig")
    except FileNotFoundError:
        raise error("file not found") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise error(f"cannot read file: {exc}") from None


def _unique_keys(pairs: list[tuple[str, Any]]) -> dict[str, Any]:
    doc: dict[str, Any] = {}
    for key, value in pairs:
        if key in doc:
            raise _DuplicateKey(key)
        doc[key] = value
    return doc


class _DuplicateKey(ValueError):
    def __init__(self, key: str) -> None:
        super().__init__(key)
        self.key = key


def loads_json(text: str, error: type[Exception]) -> Any:
    """Parsed JSON; ``error`` naming the line and column of a syntax error, a key repeated in
    one object (JSON parsers differ on which value wins, so none is picked), or nesting too
    deep to read."""
    try:
        return json.loads(text, object_pairs_hook=_unique_keys)
    except json.JSONDecodeError as exc:
        raise error(f"invalid JSON at line {exc.lineno}, column {exc.colno}: {exc.msg}") from None
    except _DuplicateKey as exc:
        raise error(f"invalid JSON: key {short(exc.key)} given twice in one object") from None
    except RecursionError:
        raise error("invalid JSON: nested too deeply") from None


def read_json(path: Path, error: type[Exception]) -> Any:
    """Parsed JSON of a file (see :func:`loads_json`); ``error`` for an empty file."""
    text = read_text(path, error)
    if not text.strip():
        raise error("empty file")
    return loads_json(text, error)


@functools.cache
def _strict_yaml_loader() -> Any:
    """yaml's safe loader (the C one when built) refusing aliases and repeated keys."""
    import yaml
    from yaml.constructor import ConstructorError

    class StrictLoader(getattr(yaml, "CSafeLoader", yaml.SafeLoader)):  # type: ignore[misc]
        def construct_object(self, node: Any, deep: bool = False) -> Any:
            # the composer hands out an anchored node again for each alias of it
            if node in self.constructed_objects or node in self.recursive_objects:
                raise ConstructorError(None, None, "aliases (*name) are not allowed; write "
                                       "the value out", node.start_mark)
            return super().construct_object(node, deep=deep)

        def construct_mapping(self, node: Any, deep: bool = False) -> Any:
            if isinstance(node, yaml.MappingNode):
                seen: set[tuple[str, str]] = set()
                for key, _ in node.value:
                    if isinstance(key, yaml.ScalarNode):
                        if (key.tag, key.value) in seen:
                            raise ConstructorError(None, None, f"key {short(key.value)} given "
                                                   "twice in one mapping", key.start_mark)
                        seen.add((key.tag, key.value))
            return super().construct_mapping(node, deep=deep)

    return StrictLoader


def loads_yaml(text: str, error: type[Exception]) -> Any:
    """Parsed YAML, read with a safe loader that also refuses aliases (``*name``: a few lines
    of them expand to an exponentially large value, a "billion laughs") and a key given twice
    in one mapping (YAML would keep the last silently); ``error("invalid YAML at line L,
    column C: ...")`` for these and any syntax error, or for nesting too deep."""
    import yaml

    try:
        return yaml.load(text, Loader=_strict_yaml_loader())  # a safe loader, see above
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark else ""
        problem = getattr(exc, "problem", None) or str(exc)
        raise error(f"invalid YAML{where}: {problem}") from None
    except RecursionError:  # the pure-Python loader; libyaml stops at depth 1000 itself
        raise error("invalid YAML: nested too deeply") from None


def _oversized_column(lines: list[str], start: int) -> tuple[int, bool]:
    """The 1-based column whose field, in the record starting at ``lines[start]``, passes
    :data:`CSV_FIELD_LIMIT`, and whether that field is an unclosed quote (approximate:
    the default dialect's rules for quotes and commas)."""
    column, size, quoted, at_start = 1, 0, False, True
    text = "".join(lines[start:])
    i = 0
    while i < len(text):
        ch = text[i]
        if quoted:
            if ch == '"' and text[i + 1:i + 2] == '"':
                i += 1
            elif ch == '"':
                quoted = False
        elif ch == '"' and at_start:
            quoted = True
        elif ch == ",":
            column, size, at_start = column + 1, 0, True
            i += 1
            continue
        elif ch in "\r\n":
            break
        at_start = False
        size += 1
        if size > CSV_FIELD_LIMIT:
            return column, quoted
        i += 1
    return column, quoted


def csv_dicts(text: str, error: type[Exception] = DataError
              ) -> tuple[tuple[str, ...], list[dict[Any, Any]]]:
    """(header, rows) of a CSV with a header line, read through :func:`csv_records` (so an
    oversized field is ``error`` naming its line and column). Rows are dicts keyed by the
    header exactly as :class:`csv.DictReader` makes them: a missing field is ``None``, extra
    fields are a list under the key ``None``, so callers can reject such rows by name."""
    records = csv_records(text, error)
    first = next(records, None)
    if first is None:
        return (), []
    header = tuple(first[1])
    rows = []
    for _, values in records:
        if not values:  # a blank line, skipped as csv.DictReader does
            continue
        row: dict[Any, Any] = dict(zip(header, values, strict=False))
        for name in header[len(values):]:
            row[name] = None
        if len(values) > len(header):
            row[None] = values[len(header):]
        rows.append(row)
    return header, rows


def read_csv_dicts(path: Path, error: type[Exception], *, what: str = "file"
                   ) -> tuple[tuple[str, ...], list[dict[Any, Any]]]:
    """:func:`csv_dicts` of a UTF-8 file; every error is ``error`` naming ``path`` (``what``
    says what the file is in the message when it cannot be read)."""
    try:
        return csv_dicts(path.read_text(encoding="utf-8"), error)
    except (OSError, UnicodeDecodeError) as exc:
        raise error(f"{path}: cannot read {what}: {exc}") from None
    except error as exc:
        raise error(f"{path}: {exc}") from None


def csv_records(text: str, error: type[Exception] = DataError) -> Iterator[tuple[int, list[str]]]:
    """Every CSV record of ``text`` with the 1-based line it starts on. A field longer than
    :data:`CSV_FIELD_LIMIT` (often a quote left open, which swallows the rest of the file)
    raises ``error("line L, column C: ...")`` instead of the csv module's ``_csv.Error``."""
    lines = io.StringIO(text, newline=None).readlines()  # "\r\n" and a lone "\r" end lines too
    reader = csv.reader(lines)
    while True:
        start = reader.line_num  # lines consumed so far: the next record starts after them
        try:
            row = next(reader)
        except StopIteration:
            return
        except csv.Error as exc:
            column, quoted = _oversized_column(lines, start)
            why = (f"field longer than {CSV_FIELD_LIMIT:,} characters" if "limit" in str(exc)
                   else f"malformed CSV ({exc})")
            hint = " (a quote opened here is never closed?)" if quoted else ""
            raise error(f"line {start + 1}, column {column}: {why}{hint}") from None
        yield start + 1, row


def csv_rows(text: str, error: type[Exception] = DataError) -> list[tuple[int, list[str]]]:
    """Non-blank CSV rows with their 1-based line numbers; ``#`` lines are comments. A
    malformed record raises ``error`` naming its line and column (see :func:`csv_records`)."""
    out = []
    for line, row in csv_records(text, error):
        if not row or all(not c.strip() for c in row):
            continue
        if row[0].lstrip().startswith("#"):
            continue
        out.append((line, row))
    return out

