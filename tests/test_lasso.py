"""Lassos ``u · v^ω``: the monitor against Spot's word automata, verdict texts, batches with
per-row loops, loops through the CLI and certificates.

The oracle is Spot itself: ``spot.parse_word("u0; u1; cycle{v0; v1}").as_automaton()``
intersected with the formula's Büchi automaton. benchmarks/lasso.py runs the same comparison
on 10,000+ pairs; here a fixed seed and a fresh one (printed on failure) keep it short.
"""
from __future__ import annotations

import json
import random
from pathlib import Path

import numpy as np
import pytest
import spot

from ltlkit.certificate import Certificate
from ltlkit.cli import main
from ltlkit.errors import DataError, TraceError
from ltlkit.monitor import VIOLATED, Monitor, check
from ltlkit.trajectory import Trace, Trajectory

APS = ["a", "b", "c"]
EXTRA = ["G F a", "F G a", "G F a & G F b", "G(a -> F b)", "G(a -> X b)", "a U b", "a R b",
         "X X X X X X X X c", "F(a & X a & X X !a)", "G F(a & X b)", "(G F a) -> G F b",
         "F G(a | b)", "G !c", "a W b", "G(a -> X X c) & F b"]


def _formulas(n: int, seed: int, aps: list[str] = APS) -> list[str]:
    gen = spot.randltl(aps, seed=seed, tree_size=(6, 18))
    seen: dict[str, None] = dict.fromkeys(EXTRA if aps == APS else [])
    while len(seen) < n:
        f = next(gen)
        if not (f.is_tt() or f.is_ff()):
            seen.setdefault(str(f))
    return list(seen)[:n]


def _lassos(B: int, rng: np.random.Generator,
            n_ap: int = 3) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Valuations ``(B, 12, n_ap)``, lengths and loops: prefixes of 0..6, cycles of 1..6."""
    prefix = rng.integers(0, 7, size=B)
    cycle = rng.integers(1, 7, size=B)
    p = rng.uniform(0.1, 0.9, size=(B, 1, n_ap))
    vals = rng.random((B, 12, n_ap)) < p                                    # (B, 12, n_ap)
    return vals, prefix + cycle, prefix


def _letter(row: np.ndarray) -> str:
    return " & ".join(ap if v else "!" + ap for ap, v in zip(APS, row, strict=False))


def _word(prefix: list[str], cycle: list[str]) -> spot.twa_graph:
    return spot.parse_word("; ".join([*prefix, "cycle{" + "; ".join(cycle) + "}"])).as_automaton()


def _position(step: int, lap: int, loop: int, length: int) -> int:
    """The position in the infinite word of ``step`` in lap ``lap + 1`` of the cycle."""
    return step if lap == 0 else loop + lap * (length - loop) + (step - loop)


def _differential(n_formulas: int, per_formula: int, seed: int, aps: list[str] = APS) -> int:
    rng = np.random.default_rng(seed)
    pairs = 0
    for f in _formulas(n_formulas, seed, aps):
        vals, lens, loops = _lassos(per_formula, rng, len(aps))
        batch = Monitor(f, "lasso", aps=aps).check_batch(vals, lens, loops=loops)
        oracle = spot.translate(f)
        negated = spot.translate(spot.formula_Not(spot.formula(f)))
        for i in range(per_formula):
            T, k = int(lens[i]), int(loops[i])
            letters = [_letter(r) for r in vals[i, :T]]
            want = oracle.intersects(_word(letters[:k], letters[k:]))
            assert batch.satisfied[i] == want, (seed, f, letters[:k], letters[k:])
            if batch.decided[i]:  # the first position after which the verdict cannot change
                pos = _position(int(batch.steps[i]), int(batch.laps[i]), k, T)
                word = [letters[j if j < T else k + (j - k) % (T - k)] for j in range(pos + 1)]
                other = oracle if batch.codes[i] == VIOLATED else negated
                assert not other.intersects(_word(word, ["1"])), (seed, f, i)
                if pos > 0:
                    assert other.intersects(_word(word[:-1], ["1"])), (seed, f, i)
            pairs += 1
    return pairs


@pytest.mark.parametrize("seed", [7, random.SystemRandom().randrange(1 << 31)])
def test_lasso_matches_spot_words(seed: int):
    assert _differential(40, 10, seed) == 400


def test_lasso_matches_spot_words_read_two_letters_at_a_time():
    # two propositions and an even length: the monitor reads letter pairs from memory
    assert _differential(20, 10, seed=11, aps=["a", "b"]) == 200


def test_batch_rows_match_single_checks_and_no_loop_reads_as_before():
    rng = np.random.default_rng(3)
    vals, lens, loops = _lassos(40, rng)
    loops[::4] = -1  # no loop: the last step repeats
    for f in ["G F a & F G !b", "G(a -> X b)", "X X X X X X X X c"]:
        monitor = Monitor(f, "lasso", aps=APS)
        batch = monitor.check_batch(vals, lens, loops=loops)
        plain = monitor.check_batch(vals, lens)
        for i in range(40):
            loop = None if loops[i] < 0 else int(loops[i])
            v = monitor.check(vals[i, :lens[i]], loop=loop)
            assert (v.ok, v.step, v.lap, v.loop) == (bool(batch.satisfied[i]),
                                                     int(batch.steps[i]), int(batch.laps[i]),
                                                     loop)
        stays = loops == -1
        assert (batch.codes[stays] == plain.codes[stays]).all()
        assert (batch.steps[stays] == plain.steps[stays]).all()
        last = monitor.check_batch(vals, lens, loops=np.where(stays, lens - 1, loops))
        assert (last.codes == batch.codes).all()  # loop=None is the word u · last^ω


REASONS = [  # (formula, verdict, what the reason says)
    ("G F a", "satisfied", "satisfied: repeating the cycle (steps 2..4) forever after the "
     "prefix (steps 0..1) satisfies G F a"),
    ("G F b", "violated", "violated: repeating the cycle (steps 2..4) forever after the "
     "prefix (steps 0..1) does not satisfy G F b"),
    ("G !c", "violated", "violated in the cycle at step 4 (cycle steps 2..4; c true): no "
     "infinite continuation can satisfy G !c"),
    ("a & X b", "satisfied", "satisfied in the prefix at step 1 (prefix steps 0..1; b true): "
     "every infinite continuation satisfies a & X b"),
    ("X X X X X X X c", "satisfied", "satisfied in the cycle at step 4 (cycle steps 2..4, "
     "lap 2; c true)"),
]


@pytest.mark.parametrize("formula, verdict, text", REASONS)
def test_reasons_name_the_prefix_or_the_cycle(formula, verdict, text):
    trace = Trace.from_sets([["a"], ["b"], [], ["a"], ["c"]], aps=APS, loop=2)
    v = check(formula, trace, semantics="lasso")
    assert v.verdict == verdict and v.reason.startswith(text), v.reason
    assert v.loop == 2 and v.to_dict()["loop"] == 2
    assert v.in_cycle == (v.step >= 2)


def test_a_cycle_of_one_step_reads_as_staying():
    v = check("G F a", Trace.from_sets([[], ["a"]], aps=["a"], loop=1), semantics="lasso")
    assert v.ok and v.reason.startswith("satisfied: staying at step 1 (a true) forever")


def test_patrol_is_a_real_cycle_through_the_workspace():
    start, bowl, mid, sink = (0.1, 0.1), (0.5, 0.21), (0.65, 0.2), (0.85, 0.3)
    patrol = Trajectory([start, bowl, mid, sink, mid], dt=0.5, loop=1)
    spec = "G F sink & G F bowl & G !stove"
    v = check(spec, patrol, "kitchen", semantics="lasso")
    assert v.ok and "cycle (steps 1..4)" in v.reason
    assert Trace.from_trajectory(patrol, "kitchen").loop == 1
    assert not check(spec, patrol.with_loop(None), "kitchen", semantics="lasso").ok
    stove = Trajectory([start, bowl, sink, (0.5, 0.6)], loop=1)
    bad = check(spec, stove, "kitchen", semantics="lasso")
    assert not bad.ok and "in the cycle at step 3" in bad.reason and "stove" in bad.reason


@pytest.mark.parametrize("semantics", ["finite", "rv"])
def test_finite_and_rv_refuse_a_loop(semantics):
    trace = Trace.from_sets([["a"], []], loop=0)
    with pytest.raises(TraceError, match=r"has a loop .*check it under 'lasso'"):
        check("G F a", trace, semantics=semantics)
    with pytest.raises(TraceError, match="trace 1 has a loop"):
        Monitor("a", semantics).check_batch(np.ones((2, 2, 1), dtype=bool), loops=[-1, 0])
    assert check("G F a", trace.with_loop(None), semantics=semantics).length == 2


BAD_LOOPS = [  # (loops, lengths, message)
    ([0, 2], [2, 2], "trace 1: loop 2 is not a step of the trace"),
    ([0, -2], None, "loop -2 is not a step"),
    ([0.0, 1.0], None, "loops must be integers"),
    ([0], None, r"shape \(2,\)"),
    ([1, 1], [1, 2], "trace 0: loop 1 is not a step"),
]


@pytest.mark.parametrize("loops, lengths, message", BAD_LOOPS)
def test_bad_loops_are_trace_errors(loops, lengths, message):
    monitor = Monitor("G F a", "lasso")
    lens = None if lengths is None else np.array(lengths)
    with pytest.raises(TraceError, match=message):
        monitor.check_batch(np.ones((2, 2, 1), dtype=bool), lens, loops=np.array(loops))


def test_loop_given_twice_must_agree():
    trace = Trace.from_sets([["a"], []], loop=0)
    with pytest.raises(TraceError, match="loop=1 given for a trace whose loop is 0"):
        Monitor("G F a", "lasso").check(trace, loop=1)
    with pytest.raises(TraceError, match=r"loop must be a step index in 0\.\.1"):
        Monitor("G F a", "lasso").check([["a"], []], loop=2)


# ----------------------------------------------------------------------------- certificates

def _patrol() -> Trajectory:
    return Trajectory([(0.1, 0.1), (0.5, 0.21), (0.65, 0.2), (0.85, 0.3), (0.65, 0.2)],
                      dt=0.5, loop=1)


def test_certificate_records_the_loop_and_the_seam():
    traj = _patrol()
    cert = Certificate.issue(traj, "G F sink & G F bowl", "kitchen", vmax=2.0, amax=5.0,
                             semantics="lasso")
    assert cert.ok and cert.loop == 1 and cert.to_dict()["loop"] == 1
    seam = np.abs(traj.points[1] - traj.points[-1]).max() / traj.dt  # last point -> points[1]
    assert cert.max_speed == pytest.approx(max(seam, np.abs(traj.velocities()).max()))
    unrolled = traj.unrolled(traj.T + 2).points                       # (T+2, d)
    accel = np.abs(np.diff(unrolled, 2, axis=0)).max() / traj.dt ** 2
    assert cert.max_accel == pytest.approx(accel)
    assert Certificate.from_json(cert.to_json()) == cert
    assert cert.verify(traj, "kitchen") == []
    problems = cert.verify(traj.with_loop(2), "kitchen")
    assert any("trajectory loop is step 2, certificate loop is step 1" in p for p in problems)
    plain = Certificate.issue(traj.with_loop(None), "F sink", "kitchen", vmax=2.0, amax=5.0)
    assert "loop" not in plain.to_dict() and plain.loop is None


@pytest.mark.parametrize("changes, message", [
    ({"loop": 1, "semantics": "finite"}, "a loop is an infinite behaviour"),
    ({"loop": -1}, "expected a step number"),
    ({"loop": True}, "expected a step number"),
    ({"loop": 9, "length": 5}, "step 9 is past the last point"),
])
def test_bad_certificate_loops(changes, message):
    cert = Certificate.issue(_patrol(), "G F sink", "kitchen", vmax=2.0, amax=5.0,
                             semantics="lasso")
    with pytest.raises(DataError, match=message):
        Certificate.from_dict(cert.to_dict() | changes)


# ----------------------------------------------------------------------------- CLI

def test_cli_checks_a_files_loop_and_reverifies_a_certificate(tmp_path: Path, capsys):
    traj = tmp_path / "patrol.csv"
    _patrol().save(traj)
    spec = "G F sink & G F bowl"
    assert main(["check", spec, str(traj), "--semantics", "lasso"]) == 0
    assert "repeating the cycle (steps 1..4)" in capsys.readouterr().out
    assert main(["check", spec, str(traj)]) == 2  # finite semantics refuses the loop
    assert "has a loop" in capsys.readouterr().err
    cert = tmp_path / "patrol.cert.json"
    Certificate.issue(_patrol(), spec, "kitchen", vmax=2.0, amax=5.0,
                      semantics="lasso").save(cert)
    assert main(["check", "--certificate", str(cert), str(traj)]) == 0
    assert "looping back to step 1" in capsys.readouterr().out
    other = tmp_path / "other.json"
    _patrol().with_loop(3).save(other)
    assert main(["check", "--certificate", str(cert), str(other)]) == 1
    assert "trajectory loop is step 3, certificate loop is step 1" in capsys.readouterr().out


def test_cli_reads_spot_words(tmp_path: Path, capsys):
    word = tmp_path / "trace.word"
    word.write_text("a; !a & b; cycle{c; a}\n")
    assert main(["check", "G F a & F G !b", str(word), "--semantics", "lasso", "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["loop"] == 2 and doc["ok"]
    doc_file = tmp_path / "trace.json"
    doc_file.write_text(json.dumps("a; cycle{b}"))
    assert main(["check", "G F b", str(doc_file), "--semantics", "lasso"]) == 0
    pairs = tmp_path / "pairs.jsonl"
    pairs.write_text("\n".join(json.dumps(r) for r in [
        {"formula": "G F a", "trace": "b; cycle{a; b}"},
        {"formula": "G F a", "trace": "a; cycle{b}"},
        {"formula": "F a", "trace": [["a"]]}]) + "\n")
    capsys.readouterr()
    assert main(["check", "--pairs", str(pairs), "--semantics", "lasso"]) == 1
    assert capsys.readouterr().out.splitlines()[-1].startswith("3 pairs: 2 satisfied, 1 viol")
    pairs.write_text(json.dumps({"formula": "a", "trace": "a |"}) + "\n")
    assert main(["check", "--pairs", str(pairs)]) == 2
    assert "column 'trace': Spot word, column 3" in capsys.readouterr().err
