"""Monitor tests: differential against Spot (the oracle), stepping API, bad inputs.

The oracle side builds one Spot word automaton per trace (slow), so traces are batched per
formula on the ltlkit side and the pair counts are sized to keep the file well under a minute.
"""
from __future__ import annotations

import random
import re

import numpy as np
import pytest
import spot

import ltlkit
from ltlkit.errors import FormulaError, FormulaSyntaxError, TraceError, TranslationError
from ltlkit.monitor import INCONCLUSIVE, SATISFIED, VIOLATED, Monitor, Verdict, check
from ltlkit.trajectory import Trace, Trajectory

APS = ["a", "b", "c"]
# hand-written cases exercising the weak/strong next and the usual patterns
EXTRA = ["X a", "X[!] a", "XX[!] b", "G(a -> X[!] b)", "G(a -> X b)", "F G a", "G F a",
         "a U b", "a W b", "a R b", "a M b", "!(X[!] 1)", "X 0", "F(a & X[!] !a)",
         "G(a -> F b) & F c", "(a U b) U c", "G !c & F b"]


def _formulas(n: int, seed: int) -> list[str]:
    gen = spot.randltl(APS, seed=seed, tree_size=(6, 18))
    seen: dict[str, None] = dict.fromkeys(EXTRA)
    while len(seen) < n:
        f = next(gen)
        if not (f.is_tt() or f.is_ff()):
            seen.setdefault(str(f))
    return list(seen)[:n]


def _traces(k: int, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    lengths = rng.integers(1, 61, size=k)                                   # (k,)
    p = rng.uniform(0.1, 0.9, size=(k, 1, len(APS)))
    vals = rng.random((k, 60, len(APS))) < p                                # (k, 60, 3)
    return vals, lengths


def _letter(row: np.ndarray) -> str:
    return "&".join(ap if v else "!" + ap for ap, v in zip(APS, row, strict=True))


def _word(steps: list[str], cycle: str) -> spot.twa_graph:
    text = ";".join([*steps, f"cycle{{{cycle}}}"])
    return spot.parse_word(text).as_automaton()


def _pairs(n_formulas: int, per_formula: int, seed: int):
    rng = np.random.default_rng(seed)
    for f in _formulas(n_formulas, seed):
        vals, lengths = _traces(per_formula, rng)
        yield f, vals, lengths


def test_finite_matches_spot_ltlf_words():
    n_pairs = 0
    for f, vals, lengths in _pairs(100, 50, seed=1):
        batch = Monitor(f, "finite", aps=APS).check_batch(vals, lengths)
        oracle = spot.translate(spot.from_ltlf(spot.formula(f)))
        negated = spot.translate(spot.from_ltlf(spot.formula_Not(spot.formula(f))))
        for i, T in enumerate(lengths):
            steps = ["alive&" + _letter(r) for r in vals[i, :T]]
            want = oracle.intersects(_word(steps, "!alive"))
            assert batch.satisfied[i] == want, (f, vals[i, :T].astype(int).tolist())
            if batch.decided[i]:  # the first step after which the verdict cannot change
                s = int(batch.steps[i])
                other = oracle if batch.codes[i] == VIOLATED else negated
                assert not other.intersects(_word(steps[:s + 1], "1")), (f, i)
                if s > 0:
                    assert other.intersects(_word(steps[:s], "1")), (f, i)
            n_pairs += 1
    assert n_pairs >= 5000


def test_lasso_matches_spot_lasso_words():
    n_pairs = 0
    for f, vals, lengths in _pairs(100, 50, seed=2):
        batch = Monitor(f, "lasso", aps=APS).check_batch(vals, lengths)
        oracle = spot.translate(spot.formula(f))
        for i, T in enumerate(lengths):
            letters = [_letter(r) for r in vals[i, :T]]
            want = oracle.intersects(_word(letters[:-1], letters[-1]))
            assert batch.satisfied[i] == want, (f, vals[i, :T].astype(int).tolist())
            n_pairs += 1
    assert n_pairs >= 5000


def test_rv_matches_spot_emptiness_of_prefix_extensions():
    seen = {SATISFIED: 0, VIOLATED: 0, INCONCLUSIVE: 0}
    for f, vals, lengths in _pairs(40, 40, seed=3):
        batch = Monitor(f, "rv", aps=APS).check_batch(vals, lengths)
        pos = spot.translate(spot.formula(f))
        neg = spot.translate(spot.formula_Not(spot.formula(f)))
        for i, T in enumerate(lengths):
            extended = _word([_letter(r) for r in vals[i, :T]], "1")  # prefix · anything^ω
            some_sat, some_viol = pos.intersects(extended), neg.intersects(extended)
            want = SATISFIED if not some_viol else VIOLATED if not some_sat else INCONCLUSIVE
            assert batch.codes[i] == want, (f, vals[i, :T].astype(int).tolist())
            seen[want] += 1
            if want != INCONCLUSIVE and batch.steps[i] > 0:  # decided exactly there
                s = int(batch.steps[i])
                other = neg if want == SATISFIED else pos
                letters = [_letter(r) for r in vals[i, :s + 1]]
                assert not other.intersects(_word(letters, "1"))
                assert other.intersects(_word(letters[:-1], "1")), (f, i)
    assert min(seen.values()) > 50, seen  # all three verdicts exercised


@pytest.mark.parametrize("semantics", ["finite", "lasso", "rv"])
def test_stepping_api_agrees_with_check_batch(semantics):
    rng = np.random.default_rng(7)
    for f in _formulas(12, seed=4):
        m = Monitor(f, semantics, aps=APS)
        vals, lengths = _traces(64, rng)
        batch = m.check_batch(vals, lengths)
        states = np.full(64, m.initial)
        codes = np.zeros(64, dtype=np.int8)
        for t in range(60):
            states = m.step(states, vals[:, t])
            assert states.min() >= 0 and states.max() < m.n_states
            ends = lengths == t + 1
            codes[ends] = m.verdict_at_end(states[ends], vals[ends, t])
            dead = m.dead(states)
            assert not (dead & (t < lengths) & (batch.codes == SATISFIED)).any()
        np.testing.assert_array_equal(codes, batch.codes)


@pytest.mark.parametrize("n_props", [12, 25])
def test_many_propositions_compile_and_check(n_props):
    props = [f"p{i}" for i in range(n_props)]
    f = ("G((p0 & p1) -> X !p2) & (p5 U p6) & G(" + " | ".join([*props[7:13], "p0"]) + ")"
         " & F(" + " & ".join(props[3:5] + props[13:]) + ")")
    m = Monitor(f, "finite")
    assert m.aps == tuple(sorted(props)) and len(m._tables.aps) == n_props
    rng = np.random.default_rng(0)
    vals = rng.random((120, 20, n_props)) < 0.6                            # (B, T, n)
    column = {p: m.aps.index(p) for p in props}
    vals[::2, -1] = True                       # half: the F(...) obligation met at the end,
    vals[::2, :-1, column["p2"]] = False       # G((p0 & p1) -> X !p2) kept
    vals[::2, 0, column["p6"]] = True          # and p5 U p6 met at once
    batch = m.check_batch(vals)
    oracle = spot.translate(spot.from_ltlf(spot.formula(f)))
    for i in range(120):
        steps = ["alive&" + "&".join(p if row[column[p]] else "!" + p for p in props)
                 for row in vals[i]]
        assert batch.satisfied[i] == oracle.intersects(_word(steps, "!alive")), i
    assert 0 < batch.satisfied.sum() < 120


@pytest.mark.parametrize("formula", ["a U b", "G(a -> X b) & F c", "F(a & b & c & q0 & q1)",
                                     "G a", "true"])
def test_many_monitor_aps_agree_with_few(formula):
    """More than the dense limit of columns (letter classes from the letters present) gives
    the same verdicts as the dense path on only the needed columns."""
    aps = [f"q{i}" for i in range(9)] + ["a", "b", "c"]
    vals = np.random.default_rng(1).random((80, 20, 12)) < 0.5             # (B, T, 12)
    lengths = np.random.default_rng(2).integers(1, 21, size=80)
    small = Monitor(formula, aps=["a", "b", "c", "q0", "q1"])
    cols = [aps.index(a) for a in small.aps]
    for semantics in ("finite", "lasso", "rv"):
        wide = Monitor(formula, semantics, aps=aps).check_batch(vals, lengths)
        narrow = Monitor(formula, semantics, aps=small.aps).check_batch(vals[..., cols],
                                                                         lengths)
        np.testing.assert_array_equal(wide.codes, narrow.codes)
        np.testing.assert_array_equal(wide.steps, narrow.steps)


@pytest.mark.parametrize("aps", [["a"], ["a", "b"], ["a", "b", "c", "d"]])
def test_pair_code_fast_path_matches_spot_and_general_path(aps):
    """1, 2 or 4 propositions and an even T read two letters per code from the raw bytes."""
    gen = spot.randltl(aps, seed=len(aps), tree_size=(6, 16))
    rng = np.random.default_rng(len(aps))
    for f in [str(next(gen)) for _ in range(12)]:
        vals = rng.random((60, 40, len(aps))) < 0.5                         # (B, 40, k)
        lengths = rng.integers(1, 41, size=60)
        for semantics in ("finite", "lasso", "rv"):
            m = Monitor(f, semantics, aps=aps)
            fast = m.check_batch(vals, lengths)
            slow = m.check_batch(np.asfortranarray(vals), lengths)       # not C-contiguous
            np.testing.assert_array_equal(fast.codes, slow.codes)
            np.testing.assert_array_equal(fast.steps, slow.steps)
        oracle = spot.translate(spot.from_ltlf(spot.formula(f)))
        finite = Monitor(f, "finite", aps=aps).check_batch(vals, lengths)
        for i in range(0, 60, 4):
            steps = ["alive&" + "&".join(a if v else "!" + a for a, v in zip(aps, row, strict=True))
                     for row in vals[i, :lengths[i]]]
            assert finite.satisfied[i] == oracle.intersects(_word(steps, "!alive")), (f, i)


def test_translation_time_limit_raises_instead_of_hanging():
    from ltlkit._spot.automata import compile_tables

    chain = " & ".join(f"G(p{i} -> F p{i + 1})" for i in range(24))  # 2^24-state DFA
    with pytest.raises(TranslationError, match=r"within 0\.5 s"):
        compile_tables(chain, "finite", 0.5)


def test_verdict_step_valuation_and_reason():
    v = Monitor("G !stove & F bowl").check([["counter"], ["sink"], ["stove"], ["bowl"]])
    assert (v.verdict, v.step, v.valuation, v.ok) == ("violated", 2, {"stove"}, False)
    assert "step 2" in v.reason and "stove" in v.reason
    ok = Monitor("F bowl").check([[], ["bowl"], []])
    assert ok.ok and ok.step == 1 and "every continuation" in ok.reason
    weak = Monitor("G(a -> X b)").check([["a"]])
    assert weak.ok and "weak next" in weak.reason
    assert not Monitor("G(a -> X[!] b)").check([["a"]]).ok
    assert v.to_dict()["valuation"] == ["stove"]


def test_check_with_trajectory_names_region_and_position():
    ws_points = np.array([[0.1, 0.1], [0.1, 0.2], [0.1, 0.3]])
    traj = Trajectory(ws_points, dt=0.1)
    v = check("F bowl", traj, workspace="kitchen")
    assert v.verdict == "violated" and v.step == 2
    assert "(0.10, 0.30)" in v.reason
    trace = Trace.from_sets([["a"], ["b"]])
    assert check("a & X b", trace).ok


def test_propositions_missing_from_a_trace_are_false():
    assert not Monitor("F c").check(Trace.from_sets([["a"], ["b"]])).ok
    assert Monitor("G !c").check([["a"], ["b"]]).ok
    with pytest.raises(FormulaError, match="workspace 'kitchen'"):
        check("F moon", Trajectory(np.array([[0.1, 0.1]])), workspace="kitchen")


def test_lasso_uses_last_valuation_forever():
    assert Monitor("F G a", "lasso").check([[], ["a"]]).ok
    assert not Monitor("G F b", "lasso").check([["b"], []]).ok
    assert Monitor("G F b", "finite").check([["b"], []]).verdict == "violated"


BAD_INPUT = [
    (FormulaSyntaxError, r"expected .\).", lambda: Monitor("G (a")),
    (FormulaError, "unknown semantics", lambda: Monitor("a", "ltlf")),  # type: ignore[arg-type]
    (FormulaError, "not among the monitor", lambda: Monitor("a & b", aps=["a"])),
    (TraceError, "shape", lambda: Monitor("a").check_batch(np.zeros((2, 3, 2), bool))),
    (TraceError, "lengths", lambda: Monitor("a").check_batch(np.zeros((2, 3, 1), bool), [0, 3])),
    (TraceError, "empty trace", lambda: Monitor("a").check([])),
    (TraceError, "letters must have shape", lambda: Monitor("a").step([0], np.zeros((1, 2)))),
    (TraceError, "step 1", lambda: Monitor("a").check([["a"], "a"])),
    (TranslationError, "too large", lambda: Monitor(" & ".join(f"F(p{i} & X p{i + 1})"
                                                              for i in range(120)))),
    (FormulaError, "got NoneType", lambda: Monitor(None)),
    (FormulaError, "got int", lambda: Monitor(3)),
    (FormulaError, "got list", lambda: Monitor(["F a"])),
]

_A = Monitor("F a")
# (message, array): check_batch reads bool labels only, never casts points or 0/1 numbers
NOT_BOOL = [
    (r"dtype float64 with shape \(1, 2, 1\) \(points\?", np.array([[[0.2], [0.7]]])),
    ("dtype float64", np.array([[[np.nan], [0.0]]])),
    ("dtype int64", np.array([[[0], [1]]])),
    ("dtype uint8", np.array([[[0], [1]]], dtype=np.uint8)),
    ("dtype <U1", np.array([[["a"], [""]]])),
    ("dtype object", np.array([[[None], [True]]], dtype=object)),
    ("dtype complex128", np.ones((1, 2, 1), dtype=complex)),
]
# (message, call) for the stepping API and lengths
BAD_STEPPING = [
    ("state 7 out of range: states are 0..1", lambda: _A.step([7], np.ones((1, 1), bool))),
    ("state -1 out of range", lambda: _A.step([-1], np.ones((1, 1), bool))),
    ("state -1 out of range", lambda: _A.dead(np.array([-1]))),
    ("state 2 out of range", lambda: _A.verdict_at_end([2], np.ones((1, 1), bool))),
    ("states must be integers, got dtype float64", lambda: _A.step([0.5], np.ones((1, 1), bool))),
    ("states must be integers, got dtype bool", lambda: _A.dead(np.array([True]))),
    (r"states must have shape \(2,\)", lambda: _A.step([0], np.ones((2, 1), bool))),
    (r"states must have shape \(N,\)", lambda: _A.dead(np.int64(0))),
    ("letters must be a bool array, got dtype float64",
     lambda: _A.step([0], np.ones((1, 1)))),
    ("letters must be a bool array, got dtype int64",
     lambda: _A.verdict_at_end([0], np.ones((1, 1), int))),
    ("lengths must be integers .* got dtype float64",
     lambda: _A.check_batch(np.ones((1, 2, 1), bool), [1.5])),
    (r"valuations must be a bool array, got dtype float64 with shape \(2, 1\)",
     lambda: _A.check(np.array([[0.2], [0.7]]))),
    ("valuations must be a bool array", lambda: check("F a", np.array([[0.2], [0.7]]))),
]


@pytest.mark.parametrize("cls, message, call", BAD_INPUT)
def test_bad_input_raises_typed_errors(cls, message, call):
    with pytest.raises(cls, match=message):
        call()


@pytest.mark.parametrize("message, vals", NOT_BOOL)
def test_check_batch_accepts_only_bool_valuations(message, vals):
    with pytest.raises(TraceError, match=message):
        _A.check_batch(vals)
    assert _A.check_batch(vals.astype(bool) if vals.dtype.kind != "O" else
                          np.ones(vals.shape, bool)).codes.shape == (1,)  # bool: checked


@pytest.mark.parametrize("message, call", BAD_STEPPING)
def test_stepping_api_rejects_bad_states_and_letters(message, call):
    with pytest.raises(TraceError, match=message):
        call()


def test_stepping_api_accepts_every_valid_state():
    m = Monitor("a U b", aps=["a", "b"])
    states = np.arange(m.n_states)  # (n,)
    letters = np.zeros((m.n_states, 2), bool)
    assert m.step(states, letters).shape == (m.n_states,)
    assert m.dead(states.astype(np.uint8)).shape == (m.n_states,)
    assert m.verdict_at_end(states.tolist(), letters).shape == (m.n_states,)


def test_monitor_takes_text_or_formula():
    formula = ltlkit.parse("F a")
    assert Monitor(formula).formula == Monitor("F a").formula == "F a"
    assert Monitor(formula.node).formula == "F a"


def test_verdict_validates_fields():
    with pytest.raises(ValueError, match="verdict must be"):
        Verdict("maybe", "finite", 0, frozenset(), "")  # type: ignore[arg-type]
    random.seed(0)  # (keeps the module's RNG use explicit)


@pytest.mark.parametrize("text", ["& a b", "U a b", "G !stove &", "G(", "F {a}", "a &&& b"])
def test_monitor_rejects_what_ltlkit_parse_rejects(text):
    with pytest.raises(FormulaSyntaxError) as info:
        ltlkit.parse(text)
    with pytest.raises(FormulaSyntaxError, match=re.escape(info.value.reason)):
        Monitor(text)


@pytest.mark.parametrize("name", ["Goal", "Fridge", "Xa", "Uab"])
def test_quoted_proposition_names_match_their_valuations(name):
    monitor = Monitor(f'F "{name}"')
    assert monitor.aps == (name,)
    assert monitor.check([[], [name]]).verdict == "satisfied"
    assert monitor.check([[], []]).verdict == "violated"


# -- propositions a trace mentions that the formula does not use -------------------------------

def _warnings(caplog) -> list[str]:
    return [r.getMessage() for r in caplog.records
            if r.name == "ltlkit.monitor" and r.levelname == "WARNING"]


def test_unknown_trace_proposition_warns_with_a_suggestion(caplog):
    caplog.set_level("WARNING", logger="ltlkit.monitor")
    v = Monitor("F bowl").check([["counter"], ["bowel"]])
    assert v.verdict == "violated"  # the typo reads as false, as before
    (message,) = _warnings(caplog)
    assert "'bowel' (did you mean 'bowl'?)" in message and "'counter'," in message
    assert "which 'F bowl' does not use; they are ignored" in message


def test_strict_makes_it_a_trace_error_naming_the_file(tmp_path, caplog):
    path = tmp_path / "run.json"
    path.write_text('[["counter"], ["bowel"]]')
    trace = Trace.load(path)
    with pytest.raises(TraceError, match=re.escape(f"{path}: the trace mentions 'bowel' (did "
                                                   "you mean 'bowl'?), 'counter', which")):
        check("F bowl", trace, strict=True)
    with pytest.raises(TraceError, match="'bowel'"):
        Monitor("F bowl").check(trace, strict=True)
    caplog.set_level("WARNING", logger="ltlkit.monitor")
    assert not check("F bowl", trace).ok
    assert _warnings(caplog)[0].startswith(f"{path}: ")


@pytest.mark.parametrize("formula, trace, aps", [
    ("F bowl & F sink", [["bowl"], []], None),          # sink never mentioned: just false
    ("F bowl", Trace.from_sets([["bowl"]], aps=["bowl"]), None),
    ("F bowl", [["sink"], ["bowl"]], ("bowl", "sink")),  # the monitor's own propositions
    ("F bowl", np.array([[False], [True]]), None),       # arrays have no names to check
    ("F bowl", Trace.from_trajectory(Trajectory(np.array([[0.1, 0.1], [0.5, 0.21]])),
                                     "kitchen"), None),  # the workspace's vocabulary
])
def test_no_warning_when_nothing_is_unknown(caplog, formula, trace, aps):
    caplog.set_level("WARNING", logger="ltlkit.monitor")
    verdict = Monitor(formula, aps=aps).check(trace, strict=True)
    if aps is None:  # the same through ltlkit.check
        again = check(formula, trace, strict=True)
        assert (again.verdict, again.step) == (verdict.verdict, verdict.step)
    assert _warnings(caplog) == []


STRICT_CASES = [  # (trace, words of the TraceError)
    ([["a"], ["stvoe"]], "'stvoe' (did you mean 'stove'?)"),
    ([["xyz"]], "mentions 'xyz', which"),  # no close match: no suggestion
    (Trace.from_sets([[]], aps=["bowel"]), "'bowel' (did you mean 'bowl'?)"),  # declared only
    ([[f"p{i}" for i in range(11)]], "'p6', and 3 more, which"),  # sorted: p10 is third
    ([["a"], ["1x"]], "step 1: invalid proposition name '1x'"),  # no longer dropped silently
]


@pytest.mark.parametrize("trace, words", STRICT_CASES)
def test_strict_bad_traces(trace, words):
    with pytest.raises(TraceError, match=re.escape(words)):
        Monitor("F bowl & G !stove", aps=["a", "bowl", "stove"]).check(trace, strict=True)
