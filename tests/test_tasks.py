"""The NatSGLD task library: labels, storyline order, templates, phrasings."""
from __future__ import annotations

import csv
import re

import numpy as np
import pytest

from ltlkit.errors import DataError, InfeasibleError
from ltlkit.neural.demos import START_CLUSTERS
from ltlkit.neural.phrasing import SpeakerStyle, render
from ltlkit.neural.tasks import (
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
    with pytest.raises(DataError, match="SpeakerStyle.p_filler"):
        SpeakerStyle(p_filler=1.5)
