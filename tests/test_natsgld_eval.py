"""The NatSGLD evaluation protocol: leave one participant out, scores, formula checks."""
from __future__ import annotations

import pytest

from ltlkit.errors import ConfigError
from ltlkit.neural.natsgld_eval import CONTEXTS, lopo_select, param_grid, score


def test_lopo_never_tunes_on_the_scored_participant():
    # the best config differs per participant: each fold must follow the *other* ones
    table = {"40": [0.2, 0.9, 0.5], "49": [0.8, 0.1, 0.3], "53": [0.6, 0.6, 0.7]}
    configs = [{"i": 0}, {"i": 1}, {"i": 2}]
    calls: list[str] = []

    def accuracy(cfg, q):
        calls.append(q)
        return table[q][cfg["i"]]

    folds = lopo_select(list(table), configs, accuracy)
    # folds are chosen one after the other; each one only ever scored the other participants
    expected = [q for f in table for _ in configs for q in table if q != f]
    assert calls == expected
    for f in folds:
        others = [q for q in table if q != f.scored]
        means = [sum(table[q][i] for q in others) / 2 for i in range(3)]
        assert f.tuned_on == tuple(others) and f.scored not in f.tuned_on
        assert f.params == configs[means.index(max(means))]
        assert f.tune_accuracy == pytest.approx(max(means))
    # two participants: each is scored with the other's best (not its own)
    two = lopo_select(["40", "49"], configs, lambda c, q: table[q][c["i"]])
    assert [(f.scored, f.params["i"]) for f in two] == [("40", 0), ("49", 1)]
    with pytest.raises(ConfigError, match="two participants"):
        lopo_select(["40"], configs, accuracy)


def test_grids_and_scores():
    assert param_grid("none") == [{}]
    assert all("robot_stay" in p for p in param_grid("session+robot"))
    assert not any("robot_stay" in p for p in param_grid("session"))
    with pytest.raises(ConfigError):
        param_grid("robot")  # type: ignore[arg-type]
    assert CONTEXTS == ("none", "session", "session+robot")


def test_score_counts_confusions_and_checks_formulas():
    import numpy as np

    from ltlkit.neural.data.sample import Sample
    from ltlkit.neural.data.tasks import task
    from ltlkit.neural.intent import Intent

    def sample(label, text):
        t = task(label)
        return Sample(instruction=text, task=t.label, action=t.action, object=t.object,
                      formula=t.formula, participant="40", session="s", source="natsgld")

    def intent(label):
        t = task(label)
        return Intent(text="", task=t.label, action=t.action, object=t.object,
                      formula=t.formula, score=1.0, mode="session", scores=np.zeros(28))

    samples = [sample("AddSalt", "salt it"), sample("PourToPan", "toss it in the skillet"),
               sample("PourToPan", "dump it in the pan")]
    s = score(samples, [intent("AddSalt"), intent("OiltoPan"), intent("PourToPan")])
    assert (s.n, s.correct, s.valid) == (3, 2, 3)
    assert s.accuracy == pytest.approx(2 / 3)
    assert dict(s.confusions) == {("PourToPan", "OiltoPan"): 1}
    assert s.errors == (("toss it in the skillet", "PourToPan", "OiltoPan"),)
    with pytest.raises(ConfigError):
        score(samples, [])
