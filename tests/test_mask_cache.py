"""The on-disk cache of GrammarConstraint's mask table (ltlkit.grammar._mask_cache): the same
masks as a fresh build, invalidation by grammar, vocabulary, max_len and code, and damaged
files rebuilt rather than trusted."""
from __future__ import annotations

import json
import logging
import os

import numpy as np
import pytest

from ltlkit.errors import DataError
from ltlkit.grammar import GrammarConstraint, LTLTokenizer, _mask_cache
from ltlkit.grammar import constraint as constraint_module
from ltlkit.grammar import parser as parser_module

APS = ("pot", "stove", "onion")
MAX_LEN = 12


def _fresh(tmp_path, aps=APS, max_len=MAX_LEN) -> GrammarConstraint:
    constraint_module._TABLES.clear()  # no table shared in the process: only the disk helps
    return GrammarConstraint(LTLTokenizer(list(aps)), max_len, cache_dir=tmp_path)


def _walk_masks(c: GrammarConstraint, seed: int = 0) -> list[np.ndarray]:
    rng = np.random.default_rng(seed)
    state, out = c.start(32), []
    for _ in range(c.max_len - 1):
        mask = c.mask(state)
        out.append(mask)
        p = mask / mask.sum(axis=1, keepdims=True)
        state = c.advance(state, np.array([rng.choice(len(r), p=r) for r in p]))
    return out


def _same(a: GrammarConstraint, b: GrammarConstraint) -> None:
    for ma, mb in zip(_walk_masks(a), _walk_masks(b), strict=True):
        np.testing.assert_array_equal(ma, mb)
    assert a.misses == b.misses == 0


def test_cache_is_reused_with_the_same_masks(tmp_path):
    built = _fresh(tmp_path)
    (path,) = tmp_path.glob("*.masks")
    stamp = path.stat().st_mtime_ns
    loaded = _fresh(tmp_path)
    assert path.stat().st_mtime_ns == stamp and loaded._store is not built._store
    assert loaded._store.closed
    _same(built, GrammarConstraint(LTLTokenizer(list(APS)), MAX_LEN, precompute=False))
    _same(loaded, built)


def test_cache_invalidates_on_vocabulary_max_len_grammar_and_code(tmp_path, monkeypatch):
    _fresh(tmp_path)
    _fresh(tmp_path, aps=(*APS, "sink"))
    _fresh(tmp_path, max_len=MAX_LEN + 2)
    assert len(list(tmp_path.glob("*.masks"))) == 3
    text = parser_module.grammar_text()
    monkeypatch.setattr(parser_module, "grammar_text", lambda: text + "\n// edited\n")
    _fresh(tmp_path)
    assert len(list(tmp_path.glob("*.masks"))) == 4
    monkeypatch.setattr(parser_module, "grammar_text", lambda: text)
    _, _, available, vocab = _fresh(tmp_path)._disk_key()
    path = _mask_cache.cache_path(tmp_path, text, available, MAX_LEN, vocab)
    monkeypatch.setattr(_mask_cache, "code_hash", lambda: "another version")
    with pytest.raises(DataError, match="header does not match"):
        _mask_cache._read(path, text, available, MAX_LEN, vocab)
    _fresh(tmp_path)
    assert len(list(tmp_path.glob("*.masks"))) == 5  # the new code wrote its own file


def _garbage(path):
    path.write_bytes(b"\x00" * 64)


def _truncated(path):
    path.write_bytes(path.read_bytes()[:200])


def _flip(path, at):  # one byte changed: the checksum no longer matches
    raw = bytearray(path.read_bytes())
    raw[at] ^= 1
    path.write_bytes(bytes(raw))


def _tampered(path):  # a byte of the arrays (the last: a summary)
    _flip(path, -2)


def _middle_bit(path):  # one bit in the middle of the file: in the mask rows
    _flip(path, path.stat().st_size // 2)


def _table_bit(path):  # one bit in the middle of the stepping tables (a chain row)
    raw = path.read_bytes()
    at = len(_mask_cache.MAGIC) + 8
    body = at + int.from_bytes(raw[len(_mask_cache.MAGIC):at], "little")
    header = json.loads(raw[at:body])
    (spec,) = [s for s in header["arrays"] if s[0] == "chain_state_rows"]
    _flip(path, body + 4 + spec[3] + int(np.prod(spec[2])) // 2)


def _header_edited(path):  # a byte of the JSON header
    _flip(path, len(_mask_cache.MAGIC) + 12)


def _npz(path):  # the format-1 file of an older ltlkit under this name
    with path.open("wb") as fh:
        np.savez(fh, need=np.zeros((3, 3)))


@pytest.mark.parametrize("damage", [_garbage, _truncated, _tampered, _middle_bit, _table_bit,
                                    _header_edited, _npz])
def test_damaged_cache_file_is_rebuilt(tmp_path, damage, caplog):
    built = _fresh(tmp_path)
    (path,) = tmp_path.glob("*.masks")
    damage(path)
    with caplog.at_level(logging.WARNING, logger="ltlkit.grammar._mask_cache"):
        rebuilt = _fresh(tmp_path)
    assert "rebuilding" in caplog.text
    _same(rebuilt, built)
    _, text, available, vocab = rebuilt._disk_key()
    again = _mask_cache.load(path, text, available, MAX_LEN, vocab, constraint_module._tables)
    assert again.closed and again.tables is None  # valid again; a hit runs no Lark


def test_cache_written_by_another_process_is_used(tmp_path, caplog):
    """LALR state ids do not depend on the string hash seed: a table cached by a process
    with another ``PYTHONHASHSEED`` loads here (no rebuild) and gives the same masks."""
    import os
    import subprocess
    import sys

    code = ("import sys; from ltlkit.grammar import GrammarConstraint, LTLTokenizer; "
            f"GrammarConstraint(LTLTokenizer({list(APS)!r}), {MAX_LEN}, cache_dir=sys.argv[1])")
    for seed in ("1", "2"):
        env = dict(os.environ, PYTHONHASHSEED=seed)
        subprocess.run([sys.executable, "-c", code, str(tmp_path / seed)], env=env, check=True)
    (one,), (two,) = (tmp_path / "1").glob("*.masks"), (tmp_path / "2").glob("*.masks")
    assert one.name == two.name
    with caplog.at_level(logging.WARNING, logger="ltlkit.grammar._mask_cache"):
        loaded = _fresh(tmp_path / "1")
    assert "rebuilding" not in caplog.text and loaded._store.closed
    _same(loaded, GrammarConstraint(LTLTokenizer(list(APS)), MAX_LEN, precompute=False))


def test_loaded_table_evaluates_a_missing_signature(tmp_path):
    """A table read from disk decodes without the LALR tables; a signature it lacks makes it
    fill them in (checked against the file's stepping tables) and evaluate it exactly as a
    fresh build does."""
    _fresh(tmp_path)
    loaded = _fresh(tmp_path)
    store = loaded._store
    assert store.tables is None and not hasattr(store, "_sig")
    built = GrammarConstraint(LTLTokenizer(list(APS)), MAX_LEN, precompute=False)
    ctx = tuple(store._vals[:4, 0].tolist())  # summary ids, in a combination never reached
    state = int(np.flatnonzero(store.reach == store.depth)[0])
    got = store.lookup(np.array([state]), np.array([ctx]))
    assert store.tables is not None and store.misses == 1
    want = built._store.signature(state, ctx)
    row = int(got[1][0])
    assert built._store.need_rows[want[1]] == store.need_rows[row]


def _arrays_of(path):
    raw = bytearray(path.read_bytes())
    at = len(_mask_cache.MAGIC) + 8
    body = at + int.from_bytes(raw[len(_mask_cache.MAGIC):at], "little")
    return raw, body, {s[0]: s for s in json.loads(raw[at:body])["arrays"]}


def test_edited_file_with_its_checksum_is_range_checked(tmp_path, caplog):
    """A deliberate edit that recomputes the CRC still cannot point a chain row outside the
    tables: the range checks refuse it and the file is rebuilt."""
    built = _fresh(tmp_path)
    (path,) = tmp_path.glob("*.masks")
    raw, body, specs = _arrays_of(path)
    _, dtype, shape, offset = specs["chain_pairs"]
    pairs = np.frombuffer(raw, dtype=dtype, count=shape[0], offset=body + 4 + offset).copy()
    pairs[-1] = np.iinfo(pairs.dtype).max  # past the (S+1) * S pairs
    raw[body + 4 + offset:body + 4 + offset + pairs.nbytes] = pairs.tobytes()
    at = len(_mask_cache.MAGIC) + 8
    raw[body:body + 4] = _mask_cache._digest(bytes(raw[at:body]), bytes(raw[body + 4:]))
    path.write_bytes(bytes(raw))
    _, text, available, vocab = built._disk_key()
    with pytest.raises(DataError, match=r"out of range \(chain_pairs\)"):
        _mask_cache.load(path, text, available, MAX_LEN, vocab, constraint_module._tables)
    with caplog.at_level(logging.WARNING, logger="ltlkit.grammar._mask_cache"):
        rebuilt = _fresh(tmp_path)
    assert "rebuilding" in caplog.text
    _same(rebuilt, built)


def test_stored_chain_rows_rebuild_the_tables_and_cover_every_stack(tmp_path):
    """The file keeps the chain rows of the (below, top) pairs a stack can hold: the loaded
    tables equal the built ones entry for entry, and every adjacent pair of every stack of a
    random decode is among the stored rows."""
    built = _fresh(tmp_path)
    loaded = _fresh(tmp_path)
    assert loaded._store.tables is None  # from the file
    for name in ("chain_state", "chain_code"):
        np.testing.assert_array_equal(getattr(loaded._store, name), getattr(built._store, name))
    table = loaded._store
    S = table.chain_state.shape[1]
    stored = (table.chain_state != 0).any(axis=2) | (table.chain_code != -1).any(axis=2)
    assert 0 < stored.sum() < stored.size // 4  # far fewer rows than pairs
    rng = np.random.default_rng(3)
    state, seen = loaded.start(64), set()
    while not state.done.all():
        for b in np.flatnonzero(~state.done):
            column = state.states[b, :state.top[b] + 1]
            seen.update(zip(column[:-1].tolist(), column[1:].tolist(), strict=True))
        mask = loaded.mask(state)
        state = loaded.advance(state, (rng.random(mask.shape) * mask).argmax(1))
    assert all(stored[below, top] for below, top in seen if top < S), seen
    assert len(seen) > 20


def test_code_key_follows_size_and_mtime_and_hashes_fresh_edits(tmp_path, monkeypatch):
    """The code key is a hash of the sources' sizes and mtimes: an edit that keeps the size
    still changes it (its mtime); a source modified in the last seconds is hashed by bytes."""
    here = os.path.dirname(_mask_cache.__file__)
    for name in _mask_cache._SOURCES:
        (tmp_path / name).write_bytes(open(os.path.join(here, name), "rb").read())
        os.utime(tmp_path / name, ns=(10**18, 10**18))  # 2001: long ago
    monkeypatch.setattr(_mask_cache, "__file__", str(tmp_path / "_mask_cache.py"))
    key = _mask_cache.code_hash.__wrapped__
    first = key()
    assert first.startswith("stat ") and key() == first
    src = tmp_path / "_closure.py"
    text = src.read_bytes()
    src.write_bytes(text.replace(b"def ", b"def_", 1)[:len(text)])  # same size
    os.utime(src, ns=(10**18 + 1, 10**18 + 1))
    second = key()
    assert second.startswith("stat ") and second != first
    src.write_bytes(text)  # modified now: hashed by its bytes
    fresh = key()
    assert fresh.startswith("bytes ") and fresh != second
    os.utime(src, ns=(10**18, 10**18))
    assert key() == first
