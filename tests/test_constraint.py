"""GrammarConstraint: random walks, parity with Lark's accepts(), the length rule, filters."""
from __future__ import annotations

import numpy as np
import pytest
from lark.lexer import Token

from ltlkit import parse
from ltlkit.errors import ConfigError, FormulaError, FormulaSyntaxError
from ltlkit.grammar import GrammarConstraint, LTLTokenizer, lalr_parser

APS = ["a", "b", "c", "Fridge"]


@pytest.fixture(scope="module")
def tok() -> LTLTokenizer:
    return LTLTokenizer(APS)


def _walk(c: GrammarConstraint, batch: int, seed: int) -> np.ndarray:
    """Uniformly random allowed tokens until every row ends: ids (B, L)."""
    rng = np.random.default_rng(seed)
    state, cols = c.start(batch), [np.full(batch, c.tokenizer.sos_id)]
    while not state.done.all():
        allowed = c.mask(state)  # (B, V)
        assert allowed.any(axis=1).all(), "a row has no allowed token"
        nxt = (rng.random(allowed.shape) * allowed).argmax(axis=1)
        state = c.advance(state, nxt)
        cols.append(nxt)
    return np.stack(cols, axis=1)


def test_10000_random_walks_parse_and_end_in_budget(tok: LTLTokenizer) -> None:
    max_len = 16
    ids = _walk(GrammarConstraint(tok, max_len), 10_000, seed=0)
    assert ids.shape[1] <= max_len
    ended = (ids == tok.eos_id).any(axis=1)
    assert ended.all()
    texts = [tok.decode_text(row) for row in ids]
    formulas = [parse(t) for t in texts]  # raises on any invalid row
    assert len(formulas) == 10_000
    assert len(set(texts)) > 9_000  # the walks explore
    assert {len(t.split()) for t in texts} >= {1, max_len - 2}


def _lark_sets(ip, terminals: set[str]) -> tuple[set[str], bool]:
    acc = ip.accepts()
    return {t for t in acc if t in terminals}, "$END" in acc


def _feed(ip, terminal: str) -> None:
    ip.feed_token(Token(terminal, "x"))


def test_mask_equals_lark_accepts_on_random_prefixes(tok: LTLTokenizer) -> None:
    c = GrammarConstraint(tok, 64)  # a budget that never binds on these prefixes
    terminals = {t for t in tok.terminals if t}
    rng = np.random.default_rng(1)
    checked = 0
    for _ in range(60):
        ip, state = lalr_parser().parse_interactive(""), c.start(1)
        for _ in range(int(rng.integers(1, 25))):
            allowed = c.mask(state)[0]
            ref, complete = _lark_sets(ip, terminals)
            mine = {tok.terminals[i] for i in np.flatnonzero(allowed) if tok.terminals[i]}
            assert mine == ref, tok.decode_text(state.ids(0))
            assert allowed[tok.eos_id] == complete
            checked += 1
            choices = [i for i in np.flatnonzero(allowed) if i != tok.eos_id]
            i = int(rng.choice(choices))
            _feed(ip, tok.terminals[i])
            state = c.advance(state, [i])
    assert checked > 500


def _completable(ip, terminals: set[str], within: int) -> bool:
    """Lark reference: can this parser reach $END with at most ``within`` more tokens?"""
    frontier, seen = [ip], {tuple(ip.parser_state.state_stack)}
    for depth in range(within + 1):
        nxt = []
        for p in frontier:
            acc, complete = _lark_sets(p, terminals)
            if complete:
                return True
            if depth == within:
                continue
            for t in sorted(acc):
                q = p.copy(deepcopy_values=False)
                _feed(q, t)
                key = tuple(q.parser_state.state_stack)
                if key not in seen:
                    seen.add(key)
                    nxt.append(q)
        frontier = nxt
    return False


def test_length_rule_equals_lark_search_near_the_budget(tok: LTLTokenizer) -> None:
    max_len = 12
    c = GrammarConstraint(tok, max_len)
    terminals = {t for t in tok.terminals if t}
    rng = np.random.default_rng(2)
    checked = 0
    for _ in range(25):
        ip, state = lalr_parser().parse_interactive(""), c.start(1)
        while not state.done[0]:
            allowed = c.mask(state)[0]
            remaining = max_len - 1 - state.length  # formula tokens left before <eos>
            if remaining <= 3:
                ref, _ = _lark_sets(ip, terminals)
                for t in ref:
                    q = ip.copy(deepcopy_values=False)
                    _feed(q, t)
                    ok = _completable(q, terminals, remaining - 1)
                    i = tok.terminals.index(t)
                    assert bool(allowed[i]) == ok, (tok.decode_text(state.ids(0)), t)
                    checked += 1
            i = int(rng.choice(np.flatnonzero(allowed)))
            if i != tok.eos_id:
                _feed(ip, tok.terminals[i])
            state = c.advance(state, [i])
    assert checked > 50


@pytest.mark.parametrize("text", ["G(a -> F b)", "((((a))))", "!!!!!!!!a", "a U b U c U a",
                                  "a -> b -> c -> !(a <-> X[!] b)", "X[!] X[!] F G \"Fridge\""])
def test_tight_budget_allows_every_token_of_a_valid_formula(tok: LTLTokenizer,
                                                            text: str) -> None:
    ids = tok.encode(text)
    c = GrammarConstraint(tok, len(ids))  # exactly enough room
    state = c.start(1)
    for j, i in enumerate(ids[1:], start=1):
        assert c.mask(state)[0, i], (text, j)
        state = c.advance(state, [i])
    assert state.done[0]
    short = GrammarConstraint(tok, len(ids) - 1)  # one token less: some step must be refused
    state, refused = short.start(1), False
    for i in ids[1:]:
        if not short.mask(state)[0, i]:
            refused = True
            break
        state = short.advance(state, [i])
    assert refused


def test_stateless_mask_matches_incremental_and_torch_roundtrip(tok: LTLTokenizer) -> None:
    import torch

    c = GrammarConstraint(tok, 14)
    ids = _walk(c, 16, seed=3)
    state = c.start(16)
    for j in range(1, ids.shape[1]):
        np.testing.assert_array_equal(c.mask(ids[:, :j]), c.mask(state))
        state = c.advance(state, ids[:, j])
    out = c.mask(torch.from_numpy(ids[:, :3]))
    assert isinstance(out, torch.Tensor) and out.dtype == torch.bool
    assert out.shape == (16, tok.vocab_size)


def test_select_reorders_rows_and_history(tok: LTLTokenizer) -> None:
    c = GrammarConstraint(tok, 12)
    state = c.start(2)
    state = c.advance(state, tok.encode("G a")[1:2] + tok.encode("a")[1:2])
    swapped = state.select([1, 0, 0])
    assert [tok.decode_text(swapped.ids(b)) for b in range(3)] == ["a", "G", "G"]
    np.testing.assert_array_equal(c.mask(swapped)[1], c.mask(state)[0])


def test_eos_only_when_complete_then_only_pad(tok: LTLTokenizer) -> None:
    c = GrammarConstraint(tok, 10)
    t = tok.token_to_id
    state = c.advance(c.start(1), [t["G"]])
    assert not c.mask(state)[0, tok.eos_id]
    state = c.advance(state, [t["a"]])
    assert c.mask(state)[0, tok.eos_id]
    state = c.advance(state, [tok.eos_id])
    assert np.flatnonzero(c.mask(state)[0]).tolist() == [tok.pad_id]
    assert c.shortest_completion(state).tolist() == [0]


def test_restricting_propositions(tok: LTLTokenizer) -> None:
    c = GrammarConstraint(tok, 14, aps=["b"])
    for row in _walk(c, 200, seed=4):
        assert set(tok.decode(row).aps) <= {"b"}


def test_semantic_filters_reject_unsat_and_valid(tok: LTLTokenizer) -> None:
    c = GrammarConstraint(tok, 12, reject=("unsatisfiable", "valid"))
    t = tok.token_to_id

    def eos_after(text: str) -> bool:
        state = c.start(1)
        for i in tok.encode(text)[1:-1]:
            state = c.advance(state, [i])
        return bool(c.mask(state)[0, tok.eos_id])

    assert eos_after("a & b") and eos_after("G a")
    assert not eos_after("a & ! a") and not eos_after("a | ! a") and not eos_after("false")
    assert t["true"] in tok.encode("true")
    for row in _walk(c, 100, seed=5):  # soft at the budget's edge, valid syntax always
        tok.decode(row)


BAD_CONFIG = [
    ({"max_len": 2}, "max_len must be an int >= 3"),
    ({"max_len": 2.5}, "max_len must be an int"),
    ({"max_len": 8, "aps": ["zz"]}, "aps not in the tokenizer's vocabulary: zz"),
    ({"max_len": 8, "reject": ("unsat",)}, "reject takes"),
    ({"max_len": 8, "reject": "valid"}, "reject takes"),
    ({"max_len": 8, "semantics": "lasso"}, "semantics must be"),
]


@pytest.mark.parametrize(("kwargs", "message"), BAD_CONFIG)
def test_bad_configuration(tok: LTLTokenizer, kwargs: dict, message: str) -> None:
    with pytest.raises(ConfigError, match=message):
        GrammarConstraint(tok, **kwargs)


def test_illegal_steps_raise(tok: LTLTokenizer) -> None:
    c, t = GrammarConstraint(tok, 6), tok.token_to_id
    state = c.advance(c.start(1), [t["G"]])
    with pytest.raises(FormulaSyntaxError, match="token '&' not allowed after 'G'"):
        c.advance(state, [t["&"]])
    with pytest.raises(FormulaSyntaxError, match="the formula is not complete"):
        c.advance(state, [tok.eos_id])
    deep = c.advance(state, [t["("]])  # "G ( ( a ) )" would need 7 tokens with <sos>, <eos>
    with pytest.raises(FormulaSyntaxError, match="no formula of at most 6 tokens"):
        c.advance(deep, [t["("]])
    with pytest.raises(ConfigError, match="another constraint"):
        GrammarConstraint(tok, 7).mask(state)
    with pytest.raises(FormulaError, match="must start with <sos>"):
        c.mask(np.array([[t["a"]]]))
    with pytest.raises(ConfigError, match="2 entries for 1 rows"):
        c.advance(state, [1, 2])


def test_cache_reset_invalidates_old_states(tok: LTLTokenizer) -> None:
    c = GrammarConstraint(tok, 8, cache_size=0)  # every start() clears the memo tables
    old = c.start(2)
    new = c.start(2)
    assert c.mask(new).shape == (2, tok.vocab_size)
    with pytest.raises(ConfigError, match="predates a cache reset"):
        c.mask(old)


def test_precomputed_signatures_leave_decoding_no_misses() -> None:
    from ltlkit.workspace import Workspace

    tok = LTLTokenizer(Workspace.kitchen().aps)
    c = GrammarConstraint(tok, 64)
    assert c.precompute() is True  # the closure completed (idempotent: no second walk)
    before = c.misses
    ids = _walk(c, 10_000, seed=3)
    assert c.misses == before, f"{c.misses - before} signatures evaluated lazily"
    assert all(parse(tok.decode_text(row)) is not None for row in ids[:200])


def test_lazy_constraint_counts_misses_and_agrees_with_precomputed(tok: LTLTokenizer) -> None:
    eager = GrammarConstraint(tok, 13)
    lazy = GrammarConstraint(tok, 13, precompute=False, cache_size=10**9)
    lazy._reset(fresh=True)  # its own table, not the precomputed one shared with ``eager``
    assert lazy.misses == 0
    ids = _walk(lazy, 500, seed=4)
    assert lazy.misses > 0
    for t in (2, 5, 9):
        np.testing.assert_array_equal(eager.mask(ids[:, :t]), lazy.mask(ids[:, :t]))
