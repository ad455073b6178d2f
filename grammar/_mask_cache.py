"""On-disk cache of the precomputed mask table of :class:`~ltlkit.grammar.GrammarConstraint`
(private helper of :mod:`ltlkit.grammar.constraint`), so its build is paid once per machine.

Off unless a folder is given (``GrammarConstraint(..., cache_dir=...)``) or
``$LTLKIT_CACHE_DIR`` is set (tables then go to its ``masks/`` subfolder). One file per
(grammar, vocabulary, ``max_len``): the key holds a SHA-256 of ``ltl.lark``, Lark's version,
the sorted terminals the constraint may emit, the tokens it may emit (the table depends on the
terminals only, so this is conservative), ``max_len`` and a version key of the modules that
build the table (:func:`code_hash`: their sizes and modification times), so a change to any of
them misses and rebuilds.

Files are raw little-endian binary, no pickle: a magic line, the length of a JSON header, the
header (the key, each array's dtype, shape and place), a CRC-32 of the header and every byte
after it, then the arrays: the stepping tables (of the chain tables only the rows of the
(below, top) pairs a stack can hold, 429 of 5,112 for ``ltl.lark``: 152 KB a file, not 432 KB),
the sorted signature keys, the mask rows, and the memoized signatures. A hit reads them with
:func:`numpy.frombuffer` and gives a table decoding can use at once, without Lark; the
summaries and signatures are
read into Python only if a decode meets a signature the table lacks. A file that cannot be
read, whose header or checksum does not match, or whose arrays are inconsistent is logged,
rebuilt and replaced (atomically), never trusted. The CRC-32 catches corruption (any burst of
up to 32 bits, and all but one in 2^32 of other damage) at under half the cost of SHA-256 (no
checksum stops a deliberate edit, which could recompute either); every index the arrays hold is
range-checked before use regardless, so even such a file cannot make a decode read out of
bounds.
"""
from __future__ import annotations

import functools
import hashlib
import json
import logging
import math
import os
import time
import zlib
from collections.abc import Callable
from pathlib import Path

import numpy as np

from ltlkit._io import atomic_path, source_hash
from ltlkit.errors import DataError, InternalError
from ltlkit.grammar._lalr import LalrTables, SignatureTable, Summary

__all__ = ["FORMAT", "cache_folder", "cache_path", "load", "save"]

log = logging.getLogger(__name__)

FORMAT = 5  # 2: LALR states numbered by their kernels; 3: raw arrays, stepping tables kept;
#            4: a CRC-32 instead of a SHA-256; 5: the chain tables' rows of adjacent pairs only
MAGIC = b"ltlkit-masks\n"
_DECODE = ("chain_pairs", "chain_state_rows", "chain_code_rows", "goto", "rule_origin",
           "rule_size", "reach", "weights", "keys", "vals", "need", "accept", "completion")
_STEPPING = ("chain_state", "chain_code", "goto", "rule_origin", "rule_size", "reach", "weights")
_ARRAYS = (*_DECODE, "sig_state", "sig_ctx", "sig_vals", "summaries")
_NARROW = ("chain_state_rows", "chain_code_rows", "need")  # stay in the file's dtype (views)
_SOURCES = ("_lalr.py", "_closure.py", "constraint.py", "_mask_cache.py", "ltl.lark")


_RECENT_S = 2.0  # a source modified this recently (or in the future) is hashed by its bytes


@functools.cache
def code_hash() -> str:
    """The version key of the modules that build the table (and the grammar): a SHA-256 over
    each source's name, size and modification time in nanoseconds (five ``stat`` calls, where
    hashing their 75 KB costs a cold process ten times as much: Python decides by the same
    size and mtime whether a module's source changed), so an edit, a checkout or a reinstall
    misses (a reinstall of the same code too: one rebuild). A source modified in the last
    two seconds, or stamped in the future, may share its timestamp with an edit still to come
    (a coarse clock, git's "racy" entries): the key is then a SHA-256 of the bytes instead."""
    root = os.path.dirname(os.path.abspath(__file__))
    salt = f"format {FORMAT}"
    stats = [os.stat(os.path.join(root, name)) for name in _SOURCES]
    now = time.time()
    if any(now - s.st_mtime < _RECENT_S for s in stats):
        return "bytes " + source_hash(Path(root), _SOURCES, salt)
    digest = hashlib.sha256(salt.encode())
    for name, s in zip(_SOURCES, stats, strict=True):
        digest.update(f"{name} {s.st_size} {s.st_mtime_ns}\n".encode())
    return "stat " + digest.hexdigest()


@functools.cache
def _lark_version() -> str:
    """The installed Lark's version (its LALR analysis numbers the states)."""
    import lark

    return str(lark.__version__)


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
            "terminals": sorted(available), "vocabulary": list(vocab), "max_len": max_len,
            "code": code_hash()}


def cache_path(folder: Path, grammar: str, available: frozenset[str], max_len: int,
               vocab: tuple[str, ...]) -> Path:
    """The file of ``(grammar, available, max_len, vocab)`` in ``folder``."""
    name = hashlib.sha256(json.dumps(_key(grammar, available, max_len, vocab),
                                     sort_keys=True).encode()).hexdigest()
    return folder / f"{name[:32]}.masks"


def _small(a: np.ndarray) -> np.ndarray:
    """``a`` in the narrowest integer type that holds it (bytes and bools stay)."""
    if a.dtype in (bool, np.uint8) or a.size == 0:
        return np.ascontiguousarray(a)
    for dtype in (np.int8, np.int16, np.int32):
        info = np.iinfo(dtype)
        if info.min <= a.min() and a.max() <= info.max:
            return np.ascontiguousarray(a, dtype=dtype)
    return np.ascontiguousarray(a, dtype=np.int64)


_CHECK = 4  # bytes of the checksum


def _digest(head: bytes | memoryview, payload: bytes | memoryview) -> bytes:
    return zlib.crc32(payload, zlib.crc32(head)).to_bytes(_CHECK, "little")


def save(path: Path, table: SignatureTable, grammar: str, available: frozenset[str],
         max_len: int, vocab: tuple[str, ...]) -> None:
    """Write a closed ``table`` to ``path`` (atomically)."""
    table.flush()
    sigs = list(table._sig.items())
    need, accept = table.rows_from(0)
    K = len(table.chain_pairs)
    arrays = {  # the chain tables by their rows that are not (0, -1) throughout
        "chain_pairs": table.chain_pairs, "chain_state_rows": table.chain_rows_state[:K],
        "chain_code_rows": table.chain_rows_code[:K], "goto": table.goto,
        "rule_origin": table.rule_origin, "rule_size": table.rule_size, "reach": table.reach,
        "weights": table._weights, "keys": table._keys, "vals": table._vals,
        "need": need, "accept": accept, "completion": table.completions(),
        "sig_state": np.array([s for (s, _), _ in sigs], dtype=np.int64),
        "sig_ctx": np.array([c for (_, c), _ in sigs], dtype=np.int64).reshape(-1, table.depth),
        "sig_vals": np.array([v for _, v in sigs], dtype=np.int64).reshape(-1, 2),
        "summaries": np.frombuffer(json.dumps(_summaries(table)).encode(), dtype=np.uint8),
    }
    specs, chunks, offset = [], [], 0
    for name in _ARRAYS:
        a = _small(np.asarray(arrays[name]))
        specs.append([name, a.dtype.str, list(a.shape), offset])
        chunks.append(a.tobytes())
        offset += a.nbytes
    payload = b"".join(chunks)
    header = dict(_key(grammar, available, max_len, vocab), arrays=specs,
                  chain_shape=[table.n_states + 1, table.n_states, table.n_terms],
                  closed=bool(table.closed), root=[table.root_sid, table.root_row],
                  lalr_terminals=list(table.terminals), start_state=table.start_state,
                  cap=table.cap)
    head = json.dumps(header, sort_keys=True).encode()
    path.parent.mkdir(parents=True, exist_ok=True)
    with atomic_path(path) as tmp:
        tmp.write_bytes(MAGIC + len(head).to_bytes(8, "little") + head + _digest(head, payload)
                        + payload)


def _summaries(table: SignatureTable) -> list:
    return [[s.hc, {k: list(v) for k, v in s.gn.items()}, s.ge] for s in table._sums]


def _read(path: Path, grammar: str, available: frozenset[str], max_len: int,
          vocab: tuple[str, ...]) -> tuple[dict, dict[str, np.ndarray]]:
    raw = memoryview(path.read_bytes())
    at = len(MAGIC) + 8
    if bytes(raw[:len(MAGIC)]) != MAGIC or len(raw) < at:
        raise DataError("not a mask table file")
    body = at + int.from_bytes(raw[len(MAGIC):at], "little")
    head, checksum, payload = raw[at:body], bytes(raw[body:body + _CHECK]), raw[body + _CHECK:]
    header = json.loads(bytes(head).decode())
    if not isinstance(header, dict) or any(header.get(k) != v for k, v in
                                           _key(grammar, available, max_len, vocab).items()):
        raise DataError("header does not match the grammar, vocabulary, max_len or code")
    if checksum != _digest(head, payload):
        raise DataError("checksum mismatch")
    arrays = {}
    for name, dtype, shape, offset in header["arrays"]:
        a = np.frombuffer(payload, dtype=np.dtype(dtype), count=math.prod(shape),
                          offset=offset).reshape(shape)
        narrow = a.dtype in (bool, np.uint8) or name in _NARROW
        arrays[name] = a if narrow else a.astype(np.int64, copy=False)
    if set(arrays) != set(_ARRAYS):
        raise DataError("arrays missing")
    return header, arrays


def _check(a: dict[str, np.ndarray], n_sums: int, shape: object) -> None:
    """DataError unless the arrays fit together (shapes, indices in range) and the chain
    tables' ``shape`` is ``(states + 1, states, terminals)``."""
    S, R, K = a["sig_state"].shape[0], a["need"].shape[0], a["keys"].shape[0]
    depth, states = a["weights"].shape[1], a["weights"].shape[0] - 1
    P, T = a["chain_pairs"].shape[0], a["need"].shape[1]
    if (shape != [states + 1, states, T]
            or a["sig_ctx"].shape != (S, depth) or a["sig_vals"].shape != (S, 2)
            or a["accept"].shape != (R,) or a["completion"].shape != (R,)
            or a["vals"].shape != (K, 2) or not S or K != S or (np.diff(a["keys"]) <= 0).any()
            or a["chain_pairs"].shape != (P,) or (np.diff(a["chain_pairs"]) <= 0).any()
            or a["chain_state_rows"].shape != (P, T) or a["chain_code_rows"].shape != (P, T)
            or a["reach"].shape != (states + 1,) or a["goto"].shape[0] != states + 1
            or a["rule_size"].shape != a["rule_origin"].shape):
        raise DataError("inconsistent array shapes")
    rules, nts = a["rule_size"].shape[0], a["goto"].shape[1]
    bounds = {"sig_vals": ((0, 0), (n_sums - 1, R - 1)), "vals": ((0, 0), (n_sums - 1, R - 1)),
              "sig_state": (0, states), "chain_state_rows": (0, states - 1),
              "chain_code_rows": (-1 - rules, states - 1), "goto": (-1, states - 1),
              "chain_pairs": (0, (states + 1) * states - 1),
              "rule_origin": (0, nts - 1), "rule_size": (1, depth)}
    for name, (low, high) in bounds.items():  # min/max: no temporaries of the big tables
        x = a[name]
        if not x.size:
            continue
        # pairs per column (a strided column reduces faster than ``axis=0`` over two columns)
        parts = [(x[:, j], low[j], high[j]) for j in range(2)] if isinstance(low, tuple) \
            else [(x, low, high)]
        if any(col.min() < lo or col.max() > hi for col, lo, hi in parts):
            raise DataError(f"indices out of range ({name})")


def load(path: Path, grammar: str, available: frozenset[str], max_len: int,
         vocab: tuple[str, ...], tables: Callable[[], LalrTables]) -> SignatureTable:
    """The closed table in ``path``, ready to decode; ``tables()`` gives the LALR tables,
    called only when a decode meets a signature the file lacks. DataError (a ValueError)
    when anything about the file is not as :func:`save` wrote it for this key."""
    header, a = _read(path, grammar, available, max_len, vocab)
    _check(a, int(a["sig_vals"][:, 0].max()) + 1 if len(a["sig_vals"]) else 0,
           header.get("chain_shape"))
    root = header["root"]
    if not (0 <= root[1] < a["need"].shape[0]):
        raise DataError("root signature out of range")

    def hydrate(table: SignatureTable) -> None:
        fresh = SignatureTable(tables(), set(available), int(header["cap"]))
        for name in _STEPPING:
            mine = table._weights if name == "weights" else getattr(table, name)
            theirs = fresh._weights if name == "weights" else getattr(fresh, name)
            if mine.shape != theirs.shape or (mine != theirs).any():
                raise InternalError(f"internal error: the cached mask table {path} does not "
                                    f"match this grammar's LALR tables ({name}); delete it")
        for name in ("tables", "_tix", "_shifts", "_reduces", "_end", "_kernel", "_gotos"):
            setattr(table, name, getattr(fresh, name))
        summaries = json.loads(a["summaries"].tobytes().decode())
        table._sums = [Summary(dict(hc), {k: tuple(v) for k, v in gn.items()}, dict(ge))
                       for hc, gn, ge in summaries]
        if len(table._sums) <= int(a["sig_vals"][:, 0].max()):
            raise InternalError(f"internal error: the cached mask table {path} lacks stack "
                                f"summaries; delete it")
        table._sum_ids = {s.key(): i for i, s in enumerate(table._sums)}
        table._sig = {(s, tuple(c)): (v[0], v[1]) for s, c, v in
                      zip(a["sig_state"].tolist(), a["sig_ctx"].tolist(),
                          a["sig_vals"].tolist(), strict=True)}
        table.need_rows = [tuple(row) for row in a["need"].tolist()]
        table.accept_rows = a["accept"].tolist()
        table.completion_rows = a["completion"].tolist()

    return SignatureTable.restored(
        a, cap=int(header["cap"]), terminals=tuple(header["lalr_terminals"]), available=available,
        start_state=int(header["start_state"]), root=(int(root[0]), int(root[1])),
        closed=bool(header["closed"]), hydrate=hydrate)


def cached_table(folder: Path, grammar: str, available: frozenset[str], max_len: int,
                 vocab: tuple[str, ...], tables: Callable[[], LalrTables]
                 ) -> SignatureTable | None:
    """The table cached in ``folder``, or None when there is no file or it is damaged (logged:
    the caller rebuilds it and replaces the file)."""
    path = cache_path(folder, grammar, available, max_len, vocab)
    if not path.is_file():
        return None
    try:
        return load(path, grammar, available, max_len, vocab, tables)
    except (OSError, ValueError, KeyError, TypeError, IndexError) as exc:
        log.warning("mask cache %s: %s; rebuilding it", path, exc)
        return None
