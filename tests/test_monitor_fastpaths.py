"""Monitor fast paths (packed letter codes, renumbered states, direct LTLf tableau) against
Spot and against the general path (a non-contiguous batch takes the general letter coding)."""
from __future__ import annotations

import numpy as np
import pytest
import spot

from ltlkit._monitor_run import Run, deciding_steps, dense_successors, lasso_codes, letter_codes
from ltlkit.errors import FormulaError, TranslationError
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


def _loops(lengths: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """A loop start in ``0 .. lengths-1`` for most rows, -1 (none) for the others."""
    loops = (rng.random(lengths.shape[0]) * lengths).astype(np.int64)
    return np.where(rng.random(lengths.shape[0]) < 0.3, -1, loops)


@pytest.mark.parametrize("semantics", ["finite", "lasso", "rv"])
@pytest.mark.parametrize("n_aps", [3, 4])  # letter classes, and pair codes read from memory
def test_walk_stopped_once_all_are_decided_is_the_full_walk(semantics, n_aps):
    """The numpy walk stops once no trace is in an undecided state: the states it stored are
    the full walk's up to there, the later ones have the full walk's status, and verdicts,
    deciding steps, lasso laps and states after any prefix read the same."""
    aps = ["a", "b", "c", "d"][:n_aps]
    rng = np.random.default_rng(n_aps)
    gen = spot.randltl(aps, seed=n_aps + 20, tree_size=(4, 14))
    stopped = 0
    for f in ["a", "G a", "F a", "a U b", "X[!] b", *(str(next(gen)) for _ in range(30))]:
        m = Monitor(f, semantics, aps=aps)
        t = m._tables
        vals = rng.random((40, 24, n_aps)) < rng.uniform(0.1, 0.9)        # (B, T, k)
        lengths = rng.integers(1, 25, size=40)
        if n_aps == 4:
            dst, color = dense_successors(t, tuple(m._cols.tolist()), n_aps)
            pairs = letter_codes(vals.reshape(40, 12, 2 * n_aps))           # (B, T/2)
            full, early = (Run(dst, m.initial, pairs=pairs, bits=n_aps, open_=o)
                           for o in (None, t.undecided))
        else:
            cls, dst, color = m._classify(vals)                            # (B, T)
            full, early = (Run(dst, m.initial, cls=cls, open_=o) for o in (None, t.undecided))
        undecided = t.undecided[full.states].any(axis=1)                   # (T/block + 1,)
        keep = int(np.argmin(undecided)) + 1 if not undecided.all() else len(undecided)
        stopped += keep < len(undecided)
        np.testing.assert_array_equal(early.states[:keep], full.states[:keep])
        np.testing.assert_array_equal(t.status[early.states], t.status[full.states])
        for j in (lengths, rng.integers(0, 25, size=40)):
            np.testing.assert_array_equal(t.status[early.after(j)], t.status[full.after(j)])
        if semantics == "lasso":
            loops = _loops(lengths, rng)
            starts = np.where(loops < 0, lengths - 1, loops)
            for a, b in zip(*(lasso_codes(r, dst, color, t.status, starts, lengths)
                              for r in (full, early)), strict=True):
                np.testing.assert_array_equal(a, b)
        final = full.after(lengths)
        codes = (np.where(t.accepting[final], 1, -1) if semantics == "finite"
                 else t.status[final]).astype(np.int8)
        for a, b in zip(*(deciding_steps(t, r, r.after(lengths), codes, lengths)
                          for r in (full, early)), strict=True):
            np.testing.assert_array_equal(a, b)
    assert stopped >= 10  # the early stop is exercised


@pytest.mark.parametrize("semantics", ["finite", "lasso", "rv"])
@pytest.mark.parametrize("T", [1, 7, 24])
def test_default_lengths_read_as_full_lengths(semantics, T):
    """Without ``lengths`` every trace ends at the last step (the numpy path then reads the
    final states off the walk); the same verdicts and steps as lengths given as T, and as the
    compiled walk."""
    rng = np.random.default_rng(T)
    gen = spot.randltl(["a", "b", "c", "d"], seed=T, tree_size=(4, 14))
    for f in ["a", "G a", "F(a & X[!] b)", *(str(next(gen)) for _ in range(12))]:
        for aps in (["a", "b", "c"], ["a", "b", "c", "d"]):  # letter classes, pair codes
            try:
                m = Monitor(f, semantics, aps=aps)
            except FormulaError:  # a proposition outside aps
                continue
            vals = rng.random((30, T, len(aps))) < rng.uniform(0.2, 0.8)   # (B, T, k)
            default = m.check_batch(vals, engine="numpy")
            full = m.check_batch(vals, np.full(30, T), engine="numpy")
            compiled = m.check_batch(vals, engine="compiled")
            for other in (full, compiled):
                np.testing.assert_array_equal(default.codes, other.codes, err_msg=f)
                np.testing.assert_array_equal(default.steps, other.steps, err_msg=f)
                np.testing.assert_array_equal(default.decided, other.decided, err_msg=f)
