"""On-disk cache of the precomputed mask table of :class:`~ltlkit.grammar.GrammarConstraint`
(private helper of :mod:`ltlkit.grammar.constraint`), so its build is paid once per machine.

Off unless a folder is given (``GrammarConstraint(..., cache_dir=...)``) or
``$LTLKIT_CACHE_DIR`` is set (tables then go to its ``masks/`` subfolder). One file per
(grammar, vocabulary, ``max_len``): the key holds a SHA-256 of ``ltl.lark``, Lark's version,
the sorted terminals the constraint may emit, the tokens it may emit (the table depends on the
terminals only, so this is conservative), ``max_len`` and a SHA-256 of the source of the modules that
build the table, so a change to any of them misses and rebuilds.

Files are NPZ read with ``allow_pickle=False``: the memoized signatures, mask rows and sorted
look-up keys of a completed closure as integer arrays, and a JSON header (as bytes) holding the
key, the stack summaries and a SHA-256 of everything. A file that cannot be read, whose header
or checksum does not match, or whose arrays are inconsistent is logged, rebuilt and replaced
(atomically), never trusted.
"""
from __future__ import annotations

import functools
import hashlib
import json
import logging
import os
import zipfile
from pathlib import Path

import numpy as np

from ltlkit._io import atomic_path, source_hash
from ltlkit.errors import DataError
from ltlkit.grammar._lalr import SignatureTable, Summary

__all__ = ["FORMAT", "cache_folder", "cache_path", "load", "save"]

log = logging.getLogger(__name__)

FORMAT = 2  # 2: LALR states numbered by their kernels (1 used Lark's hash-seeded order)
_ARRAYS = ("sig_state", "sig_ctx", "sig_vals", "need", "accept", "completion", "keys", "vals")
_SOURCES = ("_lalr.py", "_closure.py", "constraint.py", "_mask_cache.py", "ltl.lark")


@functools.cache
def code_hash() -> str:
    """SHA-256 over the source of the modules that build the table (and the grammar)."""
    return source_hash(Path(__file__).resolve().parent, _SOURCES, f"format {FORMAT}")


@functools.cache
def _lark_version() -> str:
    """The installed Lark's version (its LALR analysis builds the table), read from the
    package metadata so that a cache hit never imports Lark."""
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("lark")
    except PackageNotFoundError:  # pragma: no cover - lark is a dependency
        return "unknown"


def grammar_hash(text: str) -> str:
    """SHA-256 of the grammar text."""
    return hashlib.sha256(text.encode()).hexdigest()


def cache_folder(cache_dir: str | os.PathLike[str] | None) -> Path | None:
    """The folder to use: ``cache_dir``, else ``$LTLKIT_CACHE_DIR/masks``, else None (off)."""
    if cache_dir is not None:
        return Path(cache_dir)
    env = os.environ.get("LTLKIT_CACHE_DIR")
    return Path(env) / "masks" if env else None


def _key(grammar: str, available: frozenset[str], max_len: int,
         vocab: tuple[str, ...]) -> dict[str, object]:
    return {"format": FORMAT, "grammar": grammar_hash(grammar), "lark": _lark_version(),
            "terminals": sorted(available),
            "vocabulary": list(vocab), "max_len": max_len, "code": code_hash()}


def cache_path(folder: Path, grammar: str, available: frozenset[str], max_len: int,
               vocab: tuple[str, ...]) -> Path:
    """The file of ``(grammar, available, max_len, vocab)`` in ``folder``."""
    name = hashlib.sha256(json.dumps(_key(grammar, available, max_len, vocab),
                                     sort_keys=True).encode()).hexdigest()
    return folder / f"{name[:32]}.npz"


def _checksum(arrays: dict[str, np.ndarray], summaries: list) -> str:
    digest = hashlib.sha256(json.dumps(summaries, sort_keys=True).encode())
    for name in _ARRAYS:
        a = np.ascontiguousarray(arrays[name])
        digest.update(f"{name} {a.dtype.str} {a.shape}".encode())
        digest.update(a.tobytes())
    return digest.hexdigest()


def _summaries(table: SignatureTable) -> list:
    return [[s.hc, {k: list(v) for k, v in s.gn.items()}, s.ge] for s in table._sums]


def save(path: Path, table: SignatureTable, grammar: str, available: frozenset[str],
         max_len: int, vocab: tuple[str, ...]) -> None:
    """Write a closed ``table`` to ``path`` (atomically)."""
    table.flush()
    sigs = list(table._sig.items())
    depth = table.depth
    arrays = {
        "sig_state": np.array([s for (s, _), _ in sigs], dtype=np.int64),
        "sig_ctx": np.array([c for (_, c), _ in sigs], dtype=np.int64).reshape(-1, depth),
        "sig_vals": np.array([v for _, v in sigs], dtype=np.int64).reshape(-1, 2),
        "need": np.array(table.need_rows, dtype=np.int64).reshape(-1, table.n_terms),
        "accept": np.array(table.accept_rows, dtype=bool),
        "completion": np.array(table.completion_rows, dtype=np.int64),
        "keys": table._keys.astype(np.int64), "vals": table._vals.astype(np.int64),
    }
    summaries = _summaries(table)
    header = dict(_key(grammar, available, max_len, vocab), summaries=summaries,
                  closed=bool(table.closed), root=[table.root_sid, table.root_row],
                  checksum=_checksum(arrays, summaries))
    raw = np.frombuffer(json.dumps(header, sort_keys=True).encode(), dtype=np.uint8)
    path.parent.mkdir(parents=True, exist_ok=True)
    with atomic_path(path) as tmp, open(tmp, "wb") as fh:
        np.savez(fh, header=raw, **arrays)


def _read(path: Path, grammar: str, available: frozenset[str], max_len: int,
          vocab: tuple[str, ...]) -> tuple[dict, dict[str, np.ndarray]]:
    with np.load(path, allow_pickle=False) as npz:
        header = json.loads(bytes(npz["header"].astype(np.uint8)).decode())
        arrays = {name: np.array(npz[name]) for name in _ARRAYS}
    if not isinstance(header, dict) or any(header.get(k) != v for k, v in
                                           _key(grammar, available, max_len, vocab).items()):
        raise DataError("header does not match the grammar, vocabulary, max_len or code")
    summaries = header.get("summaries")
    if not isinstance(summaries, list) or header.get("checksum") != _checksum(arrays,
                                                                               summaries):
        raise DataError("checksum mismatch")
    return header, arrays


def load(path: Path, table: SignatureTable, grammar: str, available: frozenset[str],
         max_len: int, vocab: tuple[str, ...]) -> SignatureTable:
    """Fill the fresh signature ``table`` (of these terminals and ``max_len``, nothing
    evaluated beyond its root) with the closed table in ``path`` and return it; DataError (a
    ValueError) when anything about the file is not as :func:`save` wrote it for this key
    (``table`` is then unusable: make a fresh one)."""
    header, a = _read(path, grammar, available, max_len, vocab)
    tables = table.tables
    S, R = a["sig_state"].shape[0], a["need"].shape[0]
    sums = [Summary(dict(hc), {k: tuple(v) for k, v in gn.items()}, dict(ge))
            for hc, gn, ge in header["summaries"]]
    if (a["sig_ctx"].shape != (S, table.depth) or a["sig_vals"].shape != (S, 2)
            or a["need"].shape[1:] != (table.n_terms,) or a["accept"].shape != (R,)
            or a["completion"].shape != (R,) or a["vals"].shape != (a["keys"].shape[0], 2)
            or not S or (np.diff(a["keys"]) < 0).any()):
        raise DataError("inconsistent array shapes")
    if ((a["sig_vals"][:, 1] < 0) | (a["sig_vals"][:, 1] >= R)).any() or (
            (a["sig_vals"][:, 0] < 0) | (a["sig_vals"][:, 0] >= len(sums))).any() or (
            (a["vals"][:, 1] < 0) | (a["vals"][:, 1] >= R)).any() or (
            (a["sig_state"] < 0) | (a["sig_state"] > table.bottom)).any():
        raise DataError("indices out of range")
    table._sums = sums
    table._sum_ids = {s.key(): i for i, s in enumerate(sums)}
    table._sig = {(s, tuple(c)): (v[0], v[1]) for s, c, v in
                  zip(a["sig_state"].tolist(), a["sig_ctx"].tolist(), a["sig_vals"].tolist(),
                      strict=True)}
    table.need_rows = [tuple(row) for row in a["need"].tolist()]
    table.accept_rows = a["accept"].tolist()
    table.completion_rows = a["completion"].tolist()
    table._keys, table._vals, table._pending = a["keys"], a["vals"], []
    table.closed = bool(header["closed"])
    table.root_sid, table.root_row = table.signature(tables.start_state, (0,) * table.depth)
    if [table.root_sid, table.root_row] != header["root"] or table._pending:
        raise DataError("root signature does not match")
    return table


def cached_table(folder: Path, table: SignatureTable, grammar: str, available: frozenset[str],
                 max_len: int, vocab: tuple[str, ...]) -> bool | None:
    """Fill the fresh ``table`` from ``folder``: True when done, None when there is no file,
    False when the file is damaged (logged; ``table`` may be half filled: replace it)."""
    path = cache_path(folder, grammar, available, max_len, vocab)
    if not path.is_file():
        return None
    try:
        load(path, table, grammar, available, max_len, vocab)
        return True
    except (OSError, ValueError, KeyError, TypeError, EOFError, zipfile.BadZipFile) as exc:
        log.warning("mask cache %s: %s; rebuilding it", path, exc)
        return False
