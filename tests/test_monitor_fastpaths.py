"""Monitor fast paths (packed letter codes, renumbered states, direct LTLf tableau) against
Spot and against the general path (a non-contiguous batch takes the general letter coding)."""
from __future__ import annotations

import numpy as np
import pytest
import spot

from ltlkit.errors import TranslationError
from ltlkit.monitor import Monitor


def _word(aps: list[str], rows: np.ndarray) -> spot.twa_graph:
    steps = ["alive&" + "&".join(p if v else "!" + p for p, v in zip(aps, row, strict=True))
             for row in rows]
    return spot.parse_word(";".join([*steps, "cycle{!alive}"])).as_automaton()


@pytest.mark.parametrize("n_aps", [3, 4, 8])
def test_fast_paths_match_general_path_and_spot(n_aps):
    aps = [f"p{i}" for i in range(n_aps)]
    rng = np.random.default_rng(n_aps)
    gen = spot.randltl(aps, seed=n_aps, tree_size=(8, 20))
    checked = 0
    for f in [str(next(gen)) for _ in range(25)]:
        vals = rng.random((40, 30, n_aps)) < 0.5                            # (B, T, n)
        lengths = rng.integers(1, 31, size=40)
        try:
            monitors = {s: Monitor(f, s, aps=aps) for s in ("finite", "lasso", "rv")}
        except TranslationError:  # Spot's own limits; not what this test is about
            continue
        for m in monitors.values():
            fast = m.check_batch(vals, lengths)
            general = m.check_batch(np.asfortranarray(vals), lengths)
            np.testing.assert_array_equal(fast.codes, general.codes)
            np.testing.assert_array_equal(fast.steps, general.steps)
        finite = monitors["finite"].check_batch(vals, lengths)
        oracle = spot.translate(spot.from_ltlf(spot.formula(f)))
        for i in range(0, 40, 4):
            want = oracle.intersects(_word(aps, vals[i, :lengths[i]]))
            assert finite.satisfied[i] == want, (f, i)
            checked += 1
    assert checked >= 200


def test_monitor_states_are_the_drawn_automaton_states():
    from ltlkit.automaton import automaton

    for f in ["a U b", "G a", "F a & G b", "a", "1", "0", "X[!] a", "F(a & F b) & G !c"]:
        drawn, m = automaton(f), Monitor(f)
        assert (m.initial, drawn.initial) == (0, 0)
        assert m.n_states in (drawn.states, drawn.states + 1)  # + the added sink
        accepting = tuple(int(s) for s in np.flatnonzero(m._tables.accepting))
        assert accepting == tuple(drawn.accepting), f


def test_obligation_needing_a_powerset_compiles():
    """F(a & X^8 b): a 258-state DFA, found by WDBA minimisation of Spot's tableau."""
    m = Monitor("F(a & " + "X " * 8 + "b)")
    vals = np.zeros((2, 12, 2), dtype=bool)                                 # (B, T, 2)
    vals[0, 1, 0] = vals[0, 9, 1] = True
    assert m.check_batch(vals).codes.tolist() == [1, -1]
