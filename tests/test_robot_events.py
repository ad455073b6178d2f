"""What the robot knows: NatSGLD robot events → tasks, used causally by the intent classifier."""
from __future__ import annotations

import csv
import json

import numpy as np
import pytest

from ltlkit.errors import ConfigError, DataError
from ltlkit.neural.data.natsgld import load_events
from ltlkit.neural.data.robot_events import (
    STORYLINE,
    RobotAction,
    animation_key,
    robot_actions,
    robot_progress,
)
from ltlkit.neural.data.tasks import TASK_LABELS, task


def _action(name: str, start: float, end: float, category: int = 1) -> RobotAction:
    (action,), unknown = robot_actions([(name, start, end, category, name)])
    assert not unknown
    return action


def test_storyline_table_is_the_csv(shared_dir):
    """The embedded table is kitchen_storyline.csv: 28 scene rows, their clips in order."""
    with open(shared_dir / "natsgld" / "kitchen_storyline.csv", newline="") as fh:
        rows = list(csv.reader(fh))[2:]
    blocks: list[tuple[str, list[str]]] = []
    for row in rows:
        if row[0]:
            blocks.append((task(row[0]).label, []))
        if row[1]:
            blocks[-1][1].append(animation_key(row[1]))
    assert [b[0] for b in blocks] == list(TASK_LABELS)
    assert [(label, [animation_key(c) for c in clips]) for label, clips in STORYLINE] == blocks


@pytest.mark.parametrize("pid", ["40", "49"])
def test_every_robot_event_of_the_shared_sessions_maps_to_a_task(shared_dir, pid):
    events = load_events(shared_dir / "natsgld" / "events" / f"p{pid}.dat")
    actions, unknown = robot_actions(events.robot)
    assert unknown == [] and len(actions) == len(events.robot) > 50
    assert {a.category for a in actions} == {1, 5}  # "Training Completed" is read
    status = next(a for a in actions if a.category == 5)
    assert status.tasks == ("CuttingApple",) and status.candidates[0][1]  # training finished


def test_mapping_spellings_and_unknown_names():
    assert animation_key("CuttingAnimationOnion") == animation_key("CuttingOnion")
    assert animation_key("PourToPanAnimation2") == animation_key("PourToPan2")
    assert _action("PotStoveOnAnimation", 0, 1).candidates == ((task("PotTurnOnGas").index, False),)
    lid = _action("PutLidOn", 0, 1)
    assert lid.tasks == ("LidOnWater", "LidOnSoup") and lid.candidates == (
        (task("LidOnWater").index, True), (task("LidOnSoup").index, False))
    actions, unknown = robot_actions([("u", 0, 1, 1, "Dance"), ("v", 0, 1, 5, "Battery low")])
    assert actions == [] and unknown == ["Dance", "Battery low"]
    with pytest.raises(DataError, match="event w: category 3"):
        robot_actions([("w", 0, 1, 3, "hello")])


def test_progress_reads_only_actions_completed_by_the_time():
    acts = [_action("PotStoveOn", 0, 1000), _action("TurnToFrontStove", 1000, 5000),
            _action("TurnToBackBasil", 5000, 6000), _action("PutLidOn", 6000, 9000)]
    assert robot_progress(acts, 999) is None
    p = robot_progress(acts, 1000)
    assert (p.task, p.finished, p.actions) == ("PotTurnOnGas", False, 1)
    p = robot_progress(acts, 5000)
    assert (p.task, p.finished) == ("PotTurnOnGas", True)
    p = robot_progress(acts, 8999)  # PutLidOn under way: not read
    assert (p.task, p.finished, p.actions) == ("LidOnWater", False, 3)
    p = robot_progress(acts, 9000)  # ambiguous PutLidOn resolved to the next task, LidOnWater
    assert (p.task, p.finished) == ("LidOnWater", True)
    # a clip of no task near the progress (Nod after PanTurnOnGas) and a repeat change nothing
    later = [_action("PanStoveOn", 0, 10), _action("Nod", 10, 20), _action("PotStoveOn", 20, 30)]
    p = robot_progress(later, 100)
    assert (p.task, p.finished) == ("PanTurnOnGas", True)


@pytest.fixture(scope="module")
def classifier():
    pytest.importorskip("sentence_transformers")
    from ltlkit.neural.data.embeddings import Embedder
    from ltlkit.neural.intent import IntentClassifier

    return IntentClassifier(Embedder(progress=False))


def test_robot_context_moves_the_prediction(classifier):
    from ltlkit.neural.intent import SessionContext

    text = ["now chop it"]  # referential: the text alone says little
    done = (_action("TurnToBackStove", 0, 1000), _action("PotStoveOn", 1000, 2000),
            _action("TurnToFrontStove", 2000, 2500))
    (alone,) = classifier.predict(text, SessionContext(), start_ms=[3000])
    (known,) = classifier.predict(text, SessionContext(robot=done), start_ms=[3000])
    assert task(alone.task).index <= task("PotTurnOnGas").index < task(known.task).index
    # the same actions completed only after the utterance are not read
    (before,) = classifier.predict(text, SessionContext(robot=done), start_ms=[1500])
    np.testing.assert_allclose(
        before.scores, classifier.predict(
            text, SessionContext(robot=done[:1]), start_ms=[1500])[0].scores)
    with pytest.raises(ConfigError, match="start_ms"):
        classifier.predict(text, SessionContext(), start_ms=[1, 2])


def test_events_after_an_utterance_never_change_its_prediction(classifier, shared_dir, tmp_path):
    """predict_events on a file cut at time c (and with made-up robot events ending after c)
    gives the same Intent for every utterance starting by c as on the whole file."""
    src = shared_dir / "natsgld" / "events" / "p40.dat"
    doc = json.loads(src.read_text())
    full = classifier.predict_events(src)
    cut = 500_000.0
    kept = {uid: ev for uid, ev in doc["data"].items()
            if float(ev[2]) <= cut or (int(ev[0]) == 3 and float(ev[1]) <= cut)}
    # the robot "finishes" clean-up right after c, and a late speech event appears
    kept["f" * 32] = [1, cut - 1000, cut + 1, "MoveBackAfterCleanUp"]
    kept["e" * 32] = [5, cut - 500, cut + 2, "Training Completed"]
    kept["d" * 32] = [3, cut + 10, cut + 900, "put the pot into the sink"]
    path = tmp_path / "p40.dat"
    path.write_text(json.dumps({"data": kept}))
    partial = classifier.predict_events(path)
    early = [uid for uid, ev in doc["data"].items() if int(ev[0]) == 3 and float(ev[1]) <= cut]
    assert len(early) > 30
    for uid in early:
        assert partial[uid].task == full[uid].task, uid
        # float32 scores: a batch of other utterances changes the kernels' summation order,
        # so equal inputs agree to float32 precision, not bit for bit (CI saw 4e-8)
        np.testing.assert_allclose(partial[uid].scores, full[uid].scores, rtol=1e-4, atol=1e-6)
    assert set(full) == {uid for uid, ev in doc["data"].items() if int(ev[0]) == 3}
    assert all(p.formula is not None and p.mode == "session" for p in full.values())


class FixedDecoder:
    """A stand-in instruction→LTL decoder that always proposes the clean-up template."""

    def translate(self, texts):
        from ltlkit.neural.data.tasks import TASKS

        return [TASKS[-1].template for _ in texts]


def test_generate_reads_the_instruction_in_its_session(classifier):
    from ltlkit.generation import generate
    from ltlkit.neural.intent import SessionContext

    done = (_action("TurnToBackStove", 0, 1000), _action("PotStoveOn", 1000, 2000),
            _action("TurnToFrontStove", 2000, 2500))
    session = SessionContext(participant="40", robot=done)
    (expected,) = classifier.for_sessions(classifier.embedder).predict(
        ["now chop it"], session, start_ms=[3000])
    alone = generate("now chop it", model=FixedDecoder(), n_samples=1)
    assert alone.formula_source == "decoder" and alone.task is not None
    assert alone.formula == task("CleanUp").formula
    g = generate("now chop it", model=FixedDecoder(), n_samples=1, session=session,
                 start_ms=3000)
    assert g.formula_source == "session" and g.task == expected.task != "CleanUp"
    assert g.formula == task(expected.task).formula and g.certificate.ok
