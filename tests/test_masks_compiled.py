"""The compiled mask/advance engine (numba) against the numpy path: identical masks and
decoding states on random walks, beam-style reordering, lazily evaluated signatures and
illegal tokens; every decoded row parses."""
from __future__ import annotations

import sys

import numpy as np
import pytest

from ltlkit import parse
from ltlkit.errors import ConfigError, FormulaError, FormulaSyntaxError
from ltlkit.grammar import GrammarConstraint, LTLTokenizer

pytest.importorskip("numba")

APS = ["a", "b", "c", "Fridge"]
FIELDS = ("states", "sids", "ctx", "top", "rows", "done")


@pytest.fixture(scope="module")
def tok() -> LTLTokenizer:
    return LTLTokenizer(APS)


def _same(a, b) -> None:
    assert a.length == b.length
    for f in FIELDS:
        x, y = getattr(a, f), getattr(b, f)
        assert x.dtype == y.dtype and x.shape == y.shape, f
        assert (x == y).all(), f


def _lockstep(cn: GrammarConstraint, cc: GrammarConstraint, batch: int, seed: int,
              reorder: bool = False) -> list[str]:
    """Walk both engines with the same random allowed tokens; returns the decoded texts."""
    rng = np.random.default_rng(seed)
    a, b = cn.start(batch), cc.start(batch)
    while not a.done.all():
        ma, mb = cn.mask(a), cc.mask(b)
        assert ma.dtype == mb.dtype == bool and (ma == mb).all()
        assert ma.any(axis=1).all()
        nxt = (rng.random(ma.shape) * ma).argmax(axis=1)
        if reorder:  # beam search: rows survive in a new order, some twice
            idx = rng.integers(0, batch, batch)
            a, b, nxt = a.select(idx), b.select(idx), nxt[idx]
        a, b = cn.advance(a, nxt), cc.advance(b, nxt)
        _same(a, b)
    texts = [cc.tokenizer.decode_text(b.ids(i)) for i in range(batch)]
    assert texts == [cn.tokenizer.decode_text(a.ids(i)) for i in range(batch)]
    return texts


@pytest.mark.parametrize("max_len", [8, 16, 30])
def test_compiled_equals_numpy_on_random_walks(tok: LTLTokenizer, max_len: int) -> None:
    cn = GrammarConstraint(tok, max_len, engine="numpy")
    cc = GrammarConstraint(tok, max_len, engine="compiled")
    assert cc._compiled() is not None and cn._compiled() is None
    for seed in range(3):
        texts = _lockstep(cn, cc, 300, seed, reorder=seed == 2)
        for t in texts:
            parse(t)  # raises on any invalid row


def test_compiled_equals_numpy_without_precompute(tok: LTLTokenizer) -> None:
    """Signatures missing from the table send the step to the numpy path, which evaluates
    them; the states stay identical."""
    from ltlkit.grammar import constraint as module

    module._TABLES.clear()
    cn = GrammarConstraint(tok, 14, engine="numpy", precompute=False)
    module._TABLES.clear()
    cc = GrammarConstraint(tok, 14, engine="compiled", precompute=False)
    assert cn._store is not cc._store
    _lockstep(cn, cc, 200, seed=5)
    assert cc.misses > 0
    module._TABLES.clear()


def test_compiled_aps_subset_and_reject(tok: LTLTokenizer) -> None:
    kw = {"aps": ["a", "b"], "reject": ("unsatisfiable",)}
    cn = GrammarConstraint(tok, 10, engine="numpy", **kw)
    cc = GrammarConstraint(tok, 10, engine="compiled", **kw)
    for t in _lockstep(cn, cc, 40, seed=1):
        assert set(parse(t).aps) <= {"a", "b"}


def test_compiled_raises_like_numpy(tok: LTLTokenizer) -> None:
    cc = GrammarConstraint(tok, 8, engine="compiled")
    ids = tok.token_to_id
    s = cc.start(2)
    with pytest.raises(FormulaSyntaxError, match="not complete"):
        cc.advance(s, [ids["a"], tok.eos_id])
    with pytest.raises(FormulaError):
        cc.advance(s, [ids["a"], tok.vocab_size])
    with pytest.raises(ConfigError):
        cc.advance(s, [ids["a"]])
    with pytest.raises(ConfigError, match="engine"):
        GrammarConstraint(tok, 8, engine="fast")  # type: ignore[arg-type]
    s = cc.advance(s, [ids["a"], ids["b"]])  # the failed steps left the state untouched
    s = cc.advance(s, [tok.eos_id, tok.eos_id])
    with pytest.raises(FormulaSyntaxError, match="<pad>"):
        cc.advance(s, [tok.pad_id, ids["a"]])
    assert cc.mask(s)[:, tok.pad_id].all()


def test_auto_loads_the_kernels_past_its_token_count(tok: LTLTokenizer,
                                                    monkeypatch: pytest.MonkeyPatch) -> None:
    from ltlkit.grammar import constraint as module

    monkeypatch.delitem(sys.modules, "numba")  # as in a process that never imported it
    monkeypatch.setattr(module, "_auto_tokens", 0)
    monkeypatch.setattr(module, "AUTO_COMPILED_TOKENS", 100)
    c = GrammarConstraint(tok, 8)
    assert c.engine == "auto"
    s = c.start(30)
    c.mask(s)
    assert c._kernels is None  # 30 sequence-tokens: still the numpy path
    for _ in range(3):
        s = c.advance(s, (c.mask(s) * np.arange(c.vocab_size)).argmax(1))
    assert c._compiled() is not None  # 120 sequence-tokens: compiled from here on


def test_compiled_on_a_table_read_from_disk(tok: LTLTokenizer, tmp_path) -> None:
    """The kernels over a table from the disk cache (its big tables are read-only int8
    views) step exactly as the numpy path over a table built in this process."""
    from ltlkit.grammar import constraint as module

    GrammarConstraint(tok, 16, cache_dir=tmp_path)  # writes the file
    module._TABLES.clear()
    cc = GrammarConstraint(tok, 16, engine="compiled", cache_dir=tmp_path)
    assert cc._store.tables is None  # from disk, no Lark
    module._TABLES.clear()
    cn = GrammarConstraint(tok, 16, engine="numpy")
    for seed in range(2):
        _lockstep(cn, cc, 200, seed, reorder=seed == 1)
    module._TABLES.clear()
