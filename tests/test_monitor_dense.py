"""The dense export of small LTLf DFAs (ltlkit._spot.dense): the same tables as the general
BDD export (states, acceptance, dead and good states, every successor), so the same verdicts,
steps and states; and the same verdicts as Spot's own word automata."""
from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import spot

from ltlkit._monitor_run import dense_successors
from ltlkit._spot import automata, dense
from ltlkit._spot import tables as general
from ltlkit.monitor import Monitor, _compile


def _random_formulas(aps: list[str], seed: int, n: int, size: int = 12) -> list[str]:
    gen = spot.randltl(aps, seed=seed, tree_size=size)
    return [str(next(gen)) for _ in range(n)]


def _both(text: str) -> tuple[general.Tables | None, general.Tables]:
    dfa, merged = automata._finite_dfa(text)
    fast = dense.export_finite(dfa, text, None if merged else dense.bfs_ids(dfa))
    return fast, general.export(automata._bfs_numbered(dfa), text, "finite")


def _assert_same(fast: general.Tables, slow: general.Tables) -> None:
    assert fast.aps == slow.aps and fast.initial == slow.initial
    assert fast.sink == slow.sink and fast.n_states == slow.n_states
    for name in ("accepting", "dead", "good"):
        np.testing.assert_array_equal(getattr(fast, name), getattr(slow, name), err_msg=name)
    k = len(slow.aps)
    want = dense_successors(slow, tuple(range(k)), k)
    # the carried letter tables, and the minterm guards evaluated as the general path does
    bare = dataclasses.replace(fast, letter_dst=None, letter_color=None)
    for got in (dense_successors(fast, tuple(range(k)), k),
                dense_successors(bare, tuple(range(k)), k)):
        np.testing.assert_array_equal(got[0], want[0])
        np.testing.assert_array_equal(got[1], want[1])


@pytest.mark.parametrize("aps, seed", [(["a", "b"], 1), (["a", "b", "c", "d"], 2),
                                       (["e", "c", "a", "d", "b"], 3)])
def test_dense_export_is_the_general_export(aps, seed):
    dense_count = 0
    for text in _random_formulas(aps, seed, 150, size=15):
        fast, slow = _both(text)
        if fast is None:  # too large, or complete() reused a state as its sink
            continue
        dense_count += 1
        _assert_same(fast, slow)
    assert dense_count >= 120  # the dense path is the common one


@pytest.mark.parametrize("text", ["1", "a", "X[!] a", "a U b", "alive U b", "G alive",
                                  'F "a b" & G !"x\\"y"', "G(_alive -> X alive)",
                                  "F(a & X X X b)", "(a | !a) U b"])
def test_dense_export_of_special_formulas(text):
    fast, slow = _both(text)
    assert fast is not None, text
    _assert_same(fast, slow)


def test_large_automata_keep_the_general_export():
    many = " & ".join(f"F p{i}" for i in range(dense.DENSE_APS + 1))
    _compile.cache_clear()
    m = Monitor(many)
    assert m._tables.letter_dst is None and len(m._tables.aps) == dense.DENSE_APS + 1
    vals = np.ones((2, 3, dense.DENSE_APS + 1), dtype=bool)               # (B, T, n_ap)
    vals[1, :, 0] = False
    assert m.check_batch(vals).codes.tolist() == [1, -1]


def _word(aps: list[str], vals: np.ndarray) -> spot.twa_word:
    steps = ["alive & " + " & ".join(a if v else f"!{a}" for a, v in zip(aps, row, strict=True))
             for row in vals]
    return spot.parse_word(";".join(steps) + ";cycle{!alive}").as_automaton()


def test_monitor_verdicts_match_spot_and_the_general_export():
    """Monitors over dense tables give Spot's verdicts, and the verdicts, deciding steps and
    states of the general export, on both engines' numpy path and on ragged lengths."""
    aps = ["a", "b", "c"]
    rng = np.random.default_rng(7)
    vals = rng.random((40, 12, 3)) < 0.5                                  # (B, T, 3)
    lengths = rng.integers(1, 13, size=40)
    checked = 0
    for text in _random_formulas(aps, 11, 60):
        _compile.cache_clear()
        automata.compile_tables.cache_clear()
        m = Monitor(text, aps=aps)
        fast, slow = _both(text)
        if fast is None:
            continue
        assert m._tables.letter_dst is not None
        out = m.check_batch(vals, lengths, engine="numpy")
        ref = Monitor.__new__(Monitor)
        ref.formula, ref.semantics, ref.aps = text, "finite", tuple(aps)
        ref._tables = slow
        ref._cols = np.array([aps.index(a) for a in slow.aps], dtype=np.int64)
        want = ref.check_batch(vals, lengths, engine="numpy")
        for name in ("codes", "steps", "decided"):
            np.testing.assert_array_equal(getattr(out, name), getattr(want, name), err_msg=text)
        states = np.full(40, m.initial)
        ref_states = states.copy()
        for t in range(4):
            states, ref_states = m.step(states, vals[:, t]), ref.step(ref_states, vals[:, t])
            np.testing.assert_array_equal(states, ref_states)
        oracle = spot.translate(spot.from_ltlf(spot.formula(text)))
        for i in range(0, 40, 5):
            assert out.satisfied[i] == oracle.intersects(_word(aps, vals[i, :lengths[i]])), text
            checked += 1
    assert checked >= 300


def test_disk_cache_keeps_the_letter_tables(tmp_path):
    text = "G(a -> F b) & (c U d)"
    _compile.cache_clear()
    automata.compile_tables.cache_clear()
    first = Monitor(text, cache_dir=tmp_path)
    _compile.cache_clear()
    automata.compile_tables.cache_clear()
    again = Monitor(text, cache_dir=tmp_path)
    assert again._tables is not first._tables and first._tables.letter_dst is not None
    np.testing.assert_array_equal(again._tables.letter_dst, first._tables.letter_dst)
    np.testing.assert_array_equal(again._tables.letter_color, first._tables.letter_color)


def test_finite_meaning_survives_an_infinite_word_translation():
    """``F X a`` holds on every finite trace (X is weak at the last step) while ``X F a`` does
    not; Spot's ``translate`` rewrites the formula object it gets into ``X F a`` (equal over
    infinite words), which must not leak into the finite monitor of the same text."""
    text = "F X a"
    _compile.cache_clear()
    automata.compile_tables.cache_clear()
    automata._finite_dfa.cache_clear()
    vals = np.array([[[True], [False]]])                                  # (1, 2, 1)
    for semantics in ("lasso", "rv", "finite"):
        Monitor(text, semantics)
    assert Monitor(text, "finite").check_batch(vals).codes.tolist() == [1]
    assert Monitor("X F a", "finite").check_batch(vals).codes.tolist() == [-1]


def test_long_formula_translated_apart_takes_the_dense_path():
    """A formula over IN_PROCESS_LENGTH nodes is translated in a child process (its DFA comes
    back as HOA, already numbered); the dense export of that automaton is the general one."""
    text = " & ".join(f"G(a -> X{'X' * i} b) | F(c & X a)" for i in range(4))
    assert spot.length(automata.parse(text)) > automata.IN_PROCESS_LENGTH
    automata.compile_tables.cache_clear()
    fast = automata.compile_tables(text, "finite")
    aut = automata.finite_automaton(text)
    # one translation, however the time limit is passed (two may number the states apart, so
    # a drawing would disagree with the monitor's tables: CI saw states 6 and 7 swapped)
    assert aut is automata.finite_automaton(text, automata.TIME_LIMIT)
    assert fast.letter_dst is not None
    _assert_same(fast, general.export(aut, text, "finite"))


def test_cached_formulas_and_automata_are_never_rewritten():
    """Every use of a formula's cached Spot objects (``to_spot``'s formula, the raw LTLf DFA,
    the drawn automata) by the other semantics, the classifiers and the drawings leaves them
    as they were: ``F X a`` stays ``F X a`` (translate would make it ``X F a``) and the DFA
    keeps its HOA, so a later finite monitor still accepts every trace."""
    from ltlkit._spot import formulas

    text = "F X a"
    for cache in (formulas.to_spot, automata._finite_dfa, automata._finite_automaton,
                  automata._parity_automaton, automata.compile_tables, _compile):
        cache.cache_clear()
    spot_formula = formulas.to_spot(text)
    dfa = automata._finite_dfa(text)[0]
    hoa = str(dfa.to_str("hoa"))
    for semantics in ("finite", "lasso", "rv"):
        Monitor(text, semantics)
        for kind in ("finite", "monitor", "buchi"):
            automata.render(text, kind, "text")
            automata.graph(text, kind)
        for logic in ("infinite", "finite"):
            formulas.equivalent(text, "X F a", logic)
            formulas.implies(text, "X F a", logic)
        formulas.mp_class(text)
    assert formulas.to_spot(text) is spot_formula and str(spot_formula) == "FXa"
    assert automata._finite_dfa(text)[0] is dfa and str(dfa.to_str("hoa")) == hoa
    vals = np.array([[[True], [False]]])                                  # (1, 2, 1)
    _compile.cache_clear()
    automata.compile_tables.cache_clear()
    assert Monitor(text, "finite").check_batch(vals).codes.tolist() == [1]
    assert formulas.equivalent(text, "X F a", "infinite")
    assert not formulas.equivalent(text, "X F a", "finite")
