"""The NatSGLD task library: labels, storyline order, templates, phrasings."""
from __future__ import annotations

import csv
import re

import numpy as np
import pytest

from ltlkit.errors import ConfigError, DataError, InfeasibleError
from ltlkit.neural.data.demonstrations import START_CLUSTERS
from ltlkit.neural.data.phrasing import SpeakerStyle, clean_utterance, render, vary
from ltlkit.neural.data.tasks import (
    ACTIONS,
    KITCHEN_APS,
    OBJECTS,
    TASK_LABELS,
    TASKS,
    Task,
    normalize_label,
    task,
    task_index,
)
from ltlkit.workspace import Workspace

STORYLINE = [
    "BasicMovements", "CuttingApple", "PotTurnOnGas", "LidOnWater", "PickUpOnion", "PickUpCarrot",
    "CuttingOnion", "CuttingTomato", "PanTurnOnGas", "OiltoPan", "PourToPan", "AddSalt",
    "TwistPepper", "StirringPan", "CuttingPotato", "CuttingCarrot", "CuttingCelery", "LidOffPour",
    "PourFromBoardToPot", "PanTurnOffGas", "ShallowPour", "BasilToPot", "StirringPot", "LidOnSoup",
    "PotTurnOffGas", "LidOffServe", "PourFromPotToBowl", "CleanUp",
]


def test_28_tasks_in_storyline_order():
    assert list(TASK_LABELS) == STORYLINE
    assert [t.index for t in TASKS] == list(range(28))


def test_order_matches_the_robot_storyline_file(shared_dir):
    path = shared_dir / "natsgld" / "kitchen_storyline.csv"
    if not path.is_file():
        pytest.skip(f"{path} not found")
    with path.open(newline="") as fh:
        rows = list(csv.reader(fh))[2:]
    scenes = [r[0].removesuffix("Animation") for r in rows if r and r[0]]
    assert scenes == STORYLINE


def test_templates_use_kitchen_regions_only_and_are_distinct():
    ws = Workspace.kitchen()
    names = {r.name for r in ws.regions}
    assert set(KITCHEN_APS) <= names
    formulas = [str(t.formula) for t in TASKS]
    assert len(set(formulas)) == 28
    for t in TASKS:
        assert set(t.formula.aps) <= set(KITCHEN_APS), t.label
        assert t.formula.equivalent(t.template)


def test_intent_vocabularies():
    assert set(ACTIONS) == {t.action for t in TASKS}
    assert "cut" in ACTIONS and "onion" in OBJECTS
    assert task("CuttingOnion").intent == ("cut", "onion")
    assert task("PotTurnOnGas").intent == ("turn_on", "knob_right")


@pytest.mark.parametrize("spelling, label", [
    ("Pot Turn OnGas", "PotTurnOnGas"), ("PotTurnOnGasAnimation", "PotTurnOnGas"),
    ("cuttingapple", "CuttingApple"), ("  CleanUp ", "CleanUp"),
])
def test_normalize_label_accepts_natsgld_spellings(spelling, label):
    assert normalize_label(spelling) == label
    assert task_index(spelling) == STORYLINE.index(label)


@pytest.mark.parametrize("bad", ["", "Cutting", "MakeCoffee", "Animation", "test"])
def test_normalize_label_rejects_unknown(bad):
    with pytest.raises(DataError, match="unknown NatSGLD task label"):
        normalize_label(bad)


@pytest.mark.parametrize("kwargs, message", [
    ({"label": "bad label"}, "CamelCase"),
    ({"template": "F(oven & F pot)"}, "non-kitchen names"),
    ({"heldout": ()}, "held-out"),
    ({"heldout": ("grab the onion",)}, "both train and held-out"),
])
def test_task_validation(kwargs, message):
    base = {"label": "PickUpOnion", "index": 4, "action": "pick", "object": "onion",
                "template": "F(onion & F cutting_board)", "description": "pick up the onion",
                "paraphrases": ("grab the onion",), "heldout": ("fetch an onion",)}
    with pytest.raises(DataError, match=message):
        Task(**{**base, **kwargs})


def test_every_template_has_a_plan_from_some_start():
    from ltlkit.synthesis.planner import plan

    ws = Workspace.kitchen()
    for t in TASKS:
        for start in START_CLUSTERS:
            try:
                p = plan(t.formula, ws, np.array(start), horizon=50)
                break
            except InfeasibleError:
                continue
        else:
            pytest.fail(f"{t.label}: no plan from any start cluster")
        assert p.trajectory.T == 50


def _norm(text: str) -> str:
    return " ".join(re.findall(r"[a-z']+", text.lower()))


def test_phrasings_are_not_copied_from_real_speech(shared_dir):
    path = shared_dir / "natsgld" / "natsgld_metadata_v1.1.csv"
    if not path.is_file():
        pytest.skip(f"{path} not found")
    with path.open(newline="") as fh:
        real = {_norm(r["Speech"]) for r in csv.DictReader(fh)}
    for t in TASKS:
        held = {_norm(p) for p in t.heldout}
        assert not held & real, (t.label, held & real)
        copied = {_norm(p) for p in t.phrasings("all")} & real
        assert len(copied) <= 6, (t.label, copied)  # only short generic commands coincide


def test_render_is_deterministic_and_in_style():
    t = task("CuttingPotato")
    style = SpeakerStyle(name="Baxster", p_address=1.0, p_filler=1.0, p_repeat=1.0,
                         p_polite=0.0, p_lower=1.0)
    a = [render(t, np.random.default_rng(5), style) for _ in range(3)]
    assert len(set(a)) == 1
    assert "Baxster" in a[0] and "," in a[0]
    held = {render(t, np.random.default_rng(i), SpeakerStyle(p_filler=0, p_address=0,
                                                             p_repeat=0, p_polite=0),
                   split="heldout") for i in range(30)}
    assert held <= {p.lower() for p in t.heldout}


def test_referential_only_when_allowed():
    t = task("CuttingOnion")
    style = SpeakerStyle(p_referential=1.0, p_filler=0, p_address=0, p_repeat=0, p_polite=0)
    rng = np.random.default_rng(0)
    assert render(t, rng, style, allow_reference=True) in {r.lower() for r in t.referential}
    assert render(t, rng, style) not in {r.lower() for r in t.referential}


def test_phrasing_split_validation():
    with pytest.raises(DataError, match="unknown phrasing split"):
        task("AddSalt").phrasings("test")
    with pytest.raises(DataError, match=r"SpeakerStyle\.p_filler"):
        SpeakerStyle(p_filler=1.5)


def test_heldout_phrasings_are_distinct_from_training_ones():
    """A held-out phrasing is no training phrasing, referential phrase or part of one (else the
    held-out subset of the test split would count training utterances)."""
    train = [(t.label, _norm(p)) for t in TASKS for p in t.paraphrases + t.referential]
    held = [(t.label, _norm(p)) for t in TASKS for p in t.heldout]
    assert len(held) == len({h for _, h in held}) >= 28 * 7
    for label, h in held:
        inside = [(lab, p) for lab, p in train if h in p]
        assert not inside, (label, h, inside)


def test_vary_never_produces_a_heldout_phrasing():
    held = [_norm(p) for t in TASKS for p in t.heldout]
    rng = np.random.default_rng(3)
    outputs = {vary(p, rng) for t in TASKS for p in t.paraphrases for _ in range(20)}
    assert len(outputs) > 2000  # the rules do vary the phrasings
    for text in outputs:
        assert not any(h in _norm(text) for h in held), text
    assert vary("grab the onion", np.random.default_rng(0), steps=0) == "grab the onion"


def test_training_split_never_renders_a_heldout_phrasing():
    held = [_norm(p) for t in TASKS for p in t.heldout]
    rng = np.random.default_rng(11)
    styles = [SpeakerStyle.sample(rng) for _ in range(8)]
    for t in TASKS:
        for i in range(60):
            text = _norm(render(t, rng, styles[i % 8], split="train", allow_reference=i % 2 == 1))
            assert not any(h in text for h in held), (t.label, text)


def test_render_draws_one_number_from_the_callers_generator():
    a, b = np.random.default_rng(4), np.random.default_rng(4)
    render(task("AddSalt"), a, split="all", allow_reference=True)
    b.integers(2**63)
    assert a.random() == b.random()


def test_kitchen_dataset_keeps_heldout_phrasings_to_their_split():
    """Train speakers never say a held-out phrasing; val and test speakers each say only the
    held-out phrasings of their own split (references.pool)."""
    from ltlkit.neural.data.kitchen import DatasetConfig, KitchenDataset
    from ltlkit.neural.data.references import pool
    from ltlkit.neural.training.run_data import plan_cache_dir

    data = KitchenDataset.build(72, seed=0, plan_cache=plan_cache_dir(),
                                config=DatasetConfig(participants=6, tasks_per_session=(2, 5)))
    held = {name: [_norm(p) for t in TASKS for p in pool(t, name)] for name in ("val", "test")}
    used = {(name, pool_name): sum(any(h in _norm(s.instruction) for h in hs)
                                   for s in data.split(name))
            for name in ("train", "val", "test") for pool_name, hs in held.items()}
    assert used[("train", "val")] == used[("train", "test")] == 0, used
    assert used[("val", "test")] == used[("test", "val")] == 0, used
    assert used[("val", "val")] > 0 and used[("test", "test")] > 0, used


@pytest.mark.parametrize("spoken, clean", [
    ("uh Baxster, pick up the, pick up the potato", "pick up the potato"),
    ("ok so can you throw some herbs into the soup", "throw some herbs into the soup"),
    ("alright so could, could you get the frying pan hot", "get the frying pan hot"),
    ("now Baxter twist the, twist the left knob back off", "twist the left knob back off"),
    ("lid off please", "lid off"),
    ("go to the left", "go to the left"),
    ("pick up the knife and chop the onion", "pick up the knife and chop the onion"),
    ("ok", "ok"),
    ("the the pot", "the pot"),
])
def test_clean_utterance(spoken, clean):
    assert clean_utterance(spoken) == clean


def test_heldout_suite_covers_every_heldout_phrasing_once_per_rendering():
    from ltlkit.neural.evaluation.phrasing import heldout_suite

    suite = heldout_suite(2, seed=3)
    assert len(suite) == 2 * sum(len(t.heldout) for t in TASKS)
    for t in TASKS:
        mine = [s for s in suite if s.task == t.label]
        for phrase in t.heldout:
            hits = [s for s in mine if _norm(phrase) in _norm(s.instruction)]
            assert len(hits) >= 2, (t.label, phrase)
        assert all(s.formula.equivalent(t.template) for s in mine)
    assert 0.6 < np.mean([s.gesture is not None for s in suite]) < 0.95
    again = heldout_suite(2, seed=3)
    assert [s.instruction for s in again] == [s.instruction for s in suite]
    with pytest.raises(ConfigError, match="renderings"):
        heldout_suite(0)
