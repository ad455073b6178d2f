"""``satisfied_batch``: LTLf verdicts evaluated directly over a batch (no automaton), against
the Monitor's automaton and against Spot's own word check."""
from __future__ import annotations

import numpy as np
import pytest
import spot

from ltlkit.errors import ConfigError, FormulaError, FormulaSyntaxError, TraceError
from ltlkit.monitor import Monitor, satisfied_batch


def _word(aps: list[str], rows: np.ndarray) -> spot.twa_graph:
    steps = ["alive&" + "&".join(p if v else "!" + p for p, v in zip(aps, row, strict=True))
             for row in rows]
    return spot.parse_word(";".join([*steps, "cycle{!alive}"])).as_automaton()


def _formulas(aps: list[str], seed: int, n: int) -> list[str]:
    """Random formulas with every LTL operator Spot has, unsimplified (``->``, ``<->``,
    ``xor``, ``W``, ``M`` survive) and simplified, half with the strong next ``X[!]``."""
    out = []
    for simplify in (0, 3):
        gen = spot.randltl(aps, seed=seed + simplify, tree_size=(6, 22), simplify=simplify)
        for i in range(n // 2):
            f = str(next(gen))
            out.append(f.replace("X", "X[!]") if i % 2 else f)
    return out


@pytest.mark.parametrize("n_aps", [2, 4])
def test_direct_matches_the_automaton_and_spot(n_aps):
    aps = ["a", "b", "c", "d"][:n_aps]
    rng = np.random.default_rng(n_aps)
    operators = set()
    checked = 0
    for f in _formulas(aps, 10 * n_aps, 120):
        vals = rng.random((30, 14, n_aps)) < 0.5                            # (B, T, k)
        lengths = rng.integers(1, 15, size=30)
        direct = satisfied_batch(f, vals, lengths, aps=aps, engine="direct")
        automaton = Monitor(f, aps=aps).check_batch(vals, lengths).satisfied
        np.testing.assert_array_equal(direct, automaton, err_msg=f)
        np.testing.assert_array_equal(
            satisfied_batch(f, vals, lengths, aps=aps, engine="automaton"), automaton)
        oracle = spot.translate(spot.from_ltlf(spot.formula(f)))
        for i in range(0, 30, 6):
            assert direct[i] == oracle.intersects(_word(aps, vals[i, :lengths[i]])), (f, i)
            checked += 1
        operators |= {g.kindstr() for g in _subformulas(spot.formula(f))}
    assert checked >= 100
    assert {"U", "R", "W", "M", "X", "strong_X", "F", "G", "Xor", "Equiv", "Implies"} <= operators


def _subformulas(f: spot.formula) -> list[spot.formula]:
    return [f, *(g for child in f for g in _subformulas(child))]


def test_edge_cases_of_finite_semantics():
    one = np.array([[[True]]])                                               # (1, 1, 1)
    assert satisfied_batch("X a", one, engine="direct").tolist() == [True]   # weak at the end
    assert satisfied_batch("X[!] a", one, engine="direct").tolist() == [False]
    assert satisfied_batch("G a", one, engine="direct").tolist() == [True]
    vals = np.array([[[True], [False], [True]]])                             # a, !a, a
    for f, lengths, want in [("F !a", [1], False), ("F !a", [2], True), ("a U !a", [1], False),
                             ("a W !a", [1], True), ("G a", [1], True), ("G a", [3], False),
                             ("X X a", [3], True), ("X X a", [2], True),
                             ("X[!] X[!] a", [2], False), ("1", [1], True), ("0", [3], False)]:
        got = satisfied_batch(f, vals, np.array(lengths), aps=["a"], engine="direct")
        assert got.tolist() == [want], (f, lengths)


def test_steps_past_a_trace_end_are_never_read():
    rng = np.random.default_rng(0)
    vals = rng.random((50, 10, 3)) < 0.5
    lengths = rng.integers(1, 11, size=50)
    noisy = vals.copy()
    pad = np.arange(10)[None] >= lengths[:, None]
    noisy[pad] = ~noisy[pad]                                                # garbage after the end
    for f in ["a U (b R c)", "G F a", "F G !b", "(a W b) M c", "X[!] (c xor a)"]:
        np.testing.assert_array_equal(
            satisfied_batch(f, vals, lengths, aps=["a", "b", "c"], engine="direct"),
            satisfied_batch(f, noisy, lengths, aps=["a", "b", "c"], engine="direct"))


def test_auto_picks_by_work_and_agrees(monkeypatch):
    from ltlkit import monitor
    from ltlkit._spot import ltlf_eval

    calls = []
    real = ltlf_eval.run
    monkeypatch.setattr(ltlf_eval, "run", lambda *a: calls.append(1) or real(*a))
    vals = np.random.default_rng(1).random((8, 5, 2)) < 0.5
    small = satisfied_batch("a U b", vals)
    assert calls == [1]  # direct: 8 * 5 * 3 node-steps
    monkeypatch.setattr(monitor, "DIRECT_MAX_WORK", 10)
    big = satisfied_batch("a U b", vals)
    assert calls == [1]  # past the threshold: the automaton
    np.testing.assert_array_equal(small, big)


def test_aps_columns_follow_the_given_order():
    vals = np.zeros((1, 2, 3), dtype=bool)
    vals[0, 1, 2] = True  # the third column, "a" in this order
    assert satisfied_batch("F a", vals, aps=["c", "b", "a"]).tolist() == [True]
    assert satisfied_batch("F c", vals, aps=["c", "b", "a"]).tolist() == [False]


def test_bad_input_raises_typed_errors():
    vals = np.zeros((2, 3, 2), dtype=bool)
    with pytest.raises(ConfigError, match="engine"):
        satisfied_batch("a U b", vals, engine="fast")
    with pytest.raises(FormulaSyntaxError):
        satisfied_batch("a U", vals)
    with pytest.raises(FormulaError, match="'c'"):
        satisfied_batch("a U c", vals, aps=["a", "b"])
    with pytest.raises(FormulaError, match="duplicate"):
        satisfied_batch("a", vals, aps=["a", "a"])
    with pytest.raises(TraceError, match="bool"):
        satisfied_batch("a U b", vals.astype(float))
    with pytest.raises(TraceError, match="shape"):
        satisfied_batch("a U b", vals[:, :, :1])
    with pytest.raises(TraceError, match="lengths"):
        satisfied_batch("a U b", vals, np.array([0, 3]))
    assert satisfied_batch("a U b", vals[:0]).shape == (0,)
