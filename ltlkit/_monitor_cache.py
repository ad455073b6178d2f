"""On-disk cache of compiled monitor tables, so a formula is translated once per machine.

Off unless a folder is given (``Monitor(..., cache_dir=...)``) or ``$LTLKIT_CACHE_DIR`` is set
(tables then go to its ``monitor/`` subfolder). One file per (formula text, table kind): the
``finite`` DFA serves ``semantics="finite"``, the parity automaton ``lasso`` and ``rv``; the
monitor's propositions only choose columns, so they are not part of the file.

Files are NPZ read with ``allow_pickle=False``: the arrays of :class:`Tables` (the dense letter
tables too, when the export made them: :mod:`ltlkit._spot.dense`) and a JSON header
(as bytes) holding the key and a SHA-256 of the arrays. The key includes the Spot version and a
hash of the source of the modules that build tables, so a Spot upgrade or a code change misses
and rebuilds. A file that cannot be read, whose header or checksum does not match, or whose
arrays are not a well-formed automaton is rebuilt and replaced (atomically), never trusted.
"""
from __future__ import annotations

import functools
import hashlib
import json
import logging
import os
import zipfile
from collections.abc import Callable
from pathlib import Path

import numpy as np

from ltlkit._io import atomic_path, source_hash
from ltlkit._spot.tables import TableKind, Tables, spot_version
from ltlkit.errors import DataError

__all__ = ["FORMAT", "cache_folder", "cache_path", "cached_tables"]

log = logging.getLogger(__name__)

FORMAT = 2  # 2: the dense letter tables of small automata saved too
_ARRAYS = ("node_var", "node_low", "node_high", "guard_root", "edge_guard", "edge_dst",
           "edge_color", "accepting", "dead", "good")
_LETTERS = ("letter_dst", "letter_color")  # saved when the tables have them
_SOURCES = ("_spot/tables.py", "_spot/dense.py", "_spot/automata.py", "_spot/formulas.py",
            "_spot/limits.py",
            "_monitor_cache.py")


@functools.cache
def code_hash() -> str:
    """SHA-256 over the Spot version and the source of the modules that build tables."""
    return source_hash(Path(__file__).resolve().parent, _SOURCES,
                       f"format {FORMAT}; spot {spot_version()}")


def cache_folder(cache_dir: str | os.PathLike[str] | None) -> Path | None:
    """The folder to use: ``cache_dir``, else ``$LTLKIT_CACHE_DIR/monitor``, else None (off)."""
    if cache_dir is not None:
        return Path(cache_dir)
    env = os.environ.get("LTLKIT_CACHE_DIR")
    return Path(env) / "monitor" if env else None


def _key(text: str, kind: TableKind) -> dict[str, object]:
    return {"format": FORMAT, "formula": text, "kind": kind, "code": code_hash()}


def cache_path(folder: Path, text: str, kind: TableKind) -> Path:
    """The file of ``(text, kind)`` in ``folder``."""
    name = hashlib.sha256(json.dumps(_key(text, kind), sort_keys=True).encode()).hexdigest()
    return folder / f"{name[:32]}.npz"


def _checksum(arrays: dict[str, np.ndarray]) -> str:
    digest = hashlib.sha256()
    for name in (*_ARRAYS, *_LETTERS):
        if name not in arrays:
            continue
        a = np.ascontiguousarray(arrays[name])
        digest.update(f"{name} {a.dtype.str} {a.shape}".encode())
        digest.update(a.tobytes())
    return digest.hexdigest()


def _save(path: Path, tables: Tables) -> None:
    arrays = {name: getattr(tables, name) for name in _ARRAYS}
    if tables.letter_dst is not None and tables.letter_color is not None:
        arrays.update(letter_dst=tables.letter_dst, letter_color=tables.letter_color)
    header = dict(_key(tables.formula, tables.kind), aps=list(tables.aps),
                  initial=tables.initial, sink=tables.sink, checksum=_checksum(arrays))
    raw = np.frombuffer(json.dumps(header, sort_keys=True).encode(), dtype=np.uint8)
    path.parent.mkdir(parents=True, exist_ok=True)
    with atomic_path(path) as tmp, open(tmp, "wb") as fh:
        np.savez(fh, header=raw, **arrays)


def _load(path: Path, text: str, kind: TableKind) -> Tables:
    """The tables in ``path``; DataError (a ValueError) when anything about the file is not as
    written."""
    with np.load(path, allow_pickle=False) as npz:
        header = json.loads(bytes(npz["header"].astype(np.uint8)).decode())
        arrays = {name: np.array(npz[name]) for name in (*_ARRAYS, *_LETTERS)
                  if name in _ARRAYS or name in npz.files}
    if not isinstance(header, dict) or any(header.get(k) != v
                                           for k, v in _key(text, kind).items()):
        raise DataError("header does not match the formula, kind or code version")
    if header.get("checksum") != _checksum(arrays):
        raise DataError("checksum mismatch")
    tables = Tables(kind=kind, formula=text, aps=tuple(str(a) for a in header["aps"]),
                    initial=int(header["initial"]), sink=int(header["sink"]), **arrays)
    _validate(tables)
    return tables


def _validate(t: Tables) -> None:
    """DataError unless ``t`` is a well-formed automaton (indices in range, shapes agree)."""
    n, K, G = t.n_states, t.node_var.shape[0], t.guard_root.shape[0]
    ints = (t.node_var, t.node_low, t.node_high, t.guard_root, t.edge_guard, t.edge_dst,
            t.edge_color)
    if any(a.dtype.kind != "i" for a in ints) or any(
            a.dtype != np.bool_ or a.shape != (n,) for a in (t.accepting, t.dead, t.good)):
        raise DataError("bad dtypes or shapes")
    if K < 2 or t.edge_guard.shape != t.edge_dst.shape or t.edge_dst.shape != t.edge_color.shape:
        raise DataError("bad table shapes")
    inner = np.arange(2, K)
    if ((t.node_var[2:] < 0) | (t.node_var[2:] >= max(len(t.aps), 1))).any() or (
            (t.node_low[2:] >= inner) | (t.node_high[2:] >= inner)
            | (t.node_low[2:] < 0) | (t.node_high[2:] < 0)).any():
        raise DataError("bad BDD nodes")
    if ((t.guard_root < 0) | (t.guard_root >= K)).any() or (
            (t.edge_guard < -1) | (t.edge_guard >= G)).any():
        raise DataError("bad guards")
    if ((t.edge_dst < 0) | (t.edge_dst >= n)).any() or not 0 <= t.initial < n or not (
            -1 <= t.sink < n) or (t.edge_color < 0).any():
        raise DataError("bad states")
    if (t.letter_dst is None) != (t.letter_color is None):
        raise DataError("letter tables: one without the other")
    if t.letter_dst is not None and t.letter_color is not None:
        shape = (1 << len(t.aps), n)
        if (t.letter_dst.shape != shape or t.letter_color.shape != shape
                or t.letter_dst.dtype.kind != "i" or t.letter_color.dtype.kind != "i"
                or ((t.letter_dst < 0) | (t.letter_dst >= n)).any()
                or (t.letter_color < 0).any()):
            raise DataError("bad letter tables")


def cached_tables(text: str, kind: TableKind, folder: Path,
                  build: Callable[[str, TableKind], Tables]) -> Tables:
    """The tables of ``(text, kind)`` from ``folder``, else ``build(text, kind)`` saved there.

    A damaged or mismatched file is logged, rebuilt and replaced; a folder that cannot be
    written only costs the cache (logged), never the result.
    """
    path = cache_path(folder, text, kind)
    if path.is_file():
        try:
            return _load(path, text, kind)
        except (OSError, ValueError, KeyError, TypeError, EOFError, zipfile.BadZipFile) as exc:
            log.warning("monitor cache %s: %s; rebuilding it", path, exc)
    tables = build(text, kind)
    try:
        _save(path, tables)
    except OSError as exc:
        log.warning("monitor cache %s: cannot write (%s)", path, exc)
    return tables
