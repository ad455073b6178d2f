"""Pointing gestures resolve deictic instructions: the ray, the regions, the tasks."""
from __future__ import annotations

import numpy as np
import pytest

from ltlkit.errors import ConfigError, DataError
from ltlkit.neural.data.gestures import Person, point_at
from ltlkit.neural.data.tasks import TASKS, task
from ltlkit.neural.pointing import arm_ray, check_gesture, pointed_props, task_log_factors
from ltlkit.workspace import Workspace

KITCHEN = Workspace.kitchen()


def _gesture(region: str, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return point_at(KITCHEN.region(region).centroid, rng, person=Person.sample(rng))


def test_the_ray_runs_from_the_shoulder_toward_the_target():
    angles = []
    for i, region in enumerate(KITCHEN.regions):
        for k in range(4):
            origin, direction = arm_ray(_gesture(region.name, 10 * i + k))
            to = np.asarray(region.centroid)[:2] - origin
            cos = float(direction @ to / np.linalg.norm(to))
            angles.append(np.degrees(np.arccos(min(cos, 1.0))))
    assert np.median(angles) < 1.0 and np.percentile(angles, 90) < 3.0, angles


def test_pointed_props_put_the_target_first_among_few():
    ranks = []
    for i, region in enumerate(KITCHEN.regions):
        for k in range(4):
            props = pointed_props(_gesture(region.name, 100 + 10 * i + k), KITCHEN)
            by_region = sorted((r.name for r in KITCHEN.regions), key=lambda n: -props[n])
            ranks.append(by_region.index(region.name))
    ranks_a = np.array(ranks)
    # regions on one line from the shoulder (the pan on its burner) share the ray
    assert (ranks_a == 0).mean() >= 0.75 and (ranks_a < 3).mean() >= 0.95, ranks
    props = pointed_props(_gesture("onion", 7), KITCHEN)
    regions_mass = sum(props[r.name] for r in KITCHEN.regions)
    assert regions_mass == pytest.approx(1.0)
    assert all(0.0 <= v <= 1.0 + 1e-9 for v in props.values())


def test_no_readable_arm_points_nowhere():
    g = _gesture("onion", 3)
    g[..., 2] = 0.0  # nothing detected
    assert arm_ray(g) is None and pointed_props(g, KITCHEN) == {}
    factors = task_log_factors(g, KITCHEN, [t.object for t in TASKS])
    assert factors.shape == (len(TASKS),) and not factors.any()


@pytest.mark.parametrize("bad, message", [
    (np.zeros((5, 17, 3)), r"gesture: expected keypoints \(frames, 18, 3\).*\(5, 17, 3\)"),
    (np.zeros((0, 18, 3)), r"got shape \(0, 18, 3\)"),
    ("left", r"gesture: keypoints must be numbers"),
])
def test_bad_keypoints_are_data_errors_naming_the_field(bad, message):
    with pytest.raises(DataError, match=message):
        check_gesture(bad)


def test_a_nan_keypoint_names_its_frame():
    g = _gesture("onion", 4)
    g[6, 4, 0] = np.nan
    with pytest.raises(DataError, match="frame 6 has a non-finite"):
        pointed_props(g, KITCHEN)


@pytest.fixture(scope="module")
def classifier():
    pytest.importorskip("sentence_transformers")
    from ltlkit.neural.data.embeddings import Embedder
    from ltlkit.neural.intent import IntentClassifier

    return IntentClassifier(Embedder(progress=False))


@pytest.mark.parametrize("text, pointed, label", [
    ("chop that one", "onion", "CuttingOnion"),
    ("chop that one", "tomato", "CuttingTomato"),
    ("chop that one", "celery", "CuttingCelery"),
    ("grab that one", "carrot", "PickUpCarrot"),
    ("pour that into the pan", "oil", "OiltoPan"),
])
def test_the_gesture_names_the_object_of_a_deictic_instruction(classifier, text, pointed,
                                                               label):
    (alone,) = classifier.predict([text])
    (seen,) = classifier.predict([text], gestures=[_gesture(pointed, 11)], workspace=KITCHEN)
    assert seen.task == label, (alone.task, seen.task)
    # the text picks the action, the gesture the object: the same text alone cannot know
    assert seen.object == pointed and seen.action == task(label).action


def test_a_named_object_is_not_overruled_by_a_stray_gesture(classifier):
    # pointing at the tomato while naming the onion: the text's evidence for onion stays
    (seen,) = classifier.predict(["pick up the onion and put it on the cutting board"],
                                 gestures=[_gesture("tomato", 5)])
    assert seen.task == "PickUpOnion"


def test_gestures_in_batches_and_their_errors(classifier):
    texts = ["chop that one", "chop that one", "chop that one"]
    gestures = [_gesture("onion", 1), None, _gesture("tomato", 2)]
    batch = classifier.predict(texts, gestures=gestures, workspace=[KITCHEN] * 3)
    (alone,) = classifier.predict(["chop that one"])
    assert [i.task for i in batch] == ["CuttingOnion", alone.task, "CuttingTomato"]
    np.testing.assert_allclose(batch[1].scores, alone.scores, rtol=1e-5, atol=1e-6)
    with pytest.raises(ConfigError, match="2 gestures for 3 texts"):
        classifier.predict(texts, gestures=gestures[:2])
    with pytest.raises(ConfigError, match="1 workspaces for 3 texts"):
        classifier.predict(texts, gestures=gestures, workspace=[KITCHEN])
    with pytest.raises(DataError, match=r"gestures\[1\]: expected keypoints"):
        classifier.predict(texts[:2], gestures=[None, np.zeros((3, 3))])


def test_generate_reads_the_pointing_gesture(classifier):
    from ltlkit.generation import generate

    class PlannerOnly:  # no generator, no decoder: the formula comes from the classifier
        pass

    g = generate("chop that one", gesture=_gesture("tomato", 9), model=PlannerOnly(),
                 n_samples=1)
    assert g.formula == task("CuttingTomato").formula and g.formula_source == "zero-shot"
    assert g.certificate.ok
    with pytest.raises(DataError, match="gesture: expected keypoints"):
        generate("chop that one", gesture=np.zeros((2, 2)), model=PlannerOnly())


def test_cli_generate_takes_the_gesture_from_npy_or_json(classifier, tmp_path, capsys,
                                                        monkeypatch):
    import json

    monkeypatch.setenv("LTLKIT_CACHE", str(tmp_path / "cache"))  # no cached decoder: the
    # formula is the classifier's

    from ltlkit.cli import main
    from ltlkit.trajectory import Trajectory

    g = _gesture("tomato", 9)
    np.save(tmp_path / "g.npy", g)
    (tmp_path / "g.json").write_text(json.dumps(g.tolist()))
    for name in ("g.npy", "g.json"):
        out = tmp_path / f"{name}.csv"
        assert main(["generate", "chop that one", "--gesture", str(tmp_path / name),
                     "--out", str(out), "--samples", "1", "--json"]) == 0
        doc = json.loads(capsys.readouterr().out)
        assert doc["task"] == "CuttingTomato" and out.exists()
        assert len(Trajectory.load(out).points) > 0
    np.save(tmp_path / "bad.npy", np.zeros((3, 4)))
    np.save(tmp_path / "obj.npy", np.array([{"a": 1}], dtype=object), allow_pickle=True)
    (tmp_path / "g.txt").write_text("0")
    for name, message in (("bad.npy", "bad.npy: expected keypoints"),
                          ("obj.npy", "obj.npy: cannot read keypoints"),
                          ("g.txt", "takes a .npy or .json file")):
        assert main(["generate", "chop that one", "--gesture", str(tmp_path / name),
                     "--out", str(tmp_path / "x.csv")]) == 2
        assert message in capsys.readouterr().err
    assert not (tmp_path / "x.csv").exists()


def test_the_layout_rules_out_tasks_it_lacks_a_proposition_of(classifier):
    doc = KITCHEN.to_dict()
    doc["regions"] = [r for r in doc["regions"] if r["name"] != "pan"]
    no_pan = Workspace.from_dict(doc)
    text = "stir the pan"
    (full,) = classifier.predict([text], workspace=KITCHEN)
    (alone,) = classifier.predict([text])
    (lacking,) = classifier.predict([text], workspace=no_pan)
    assert full.task == alone.task == "StirringPan"
    np.testing.assert_allclose(full.scores, alone.scores, rtol=1e-5, atol=1e-6)
    assert "pan" not in task(lacking.task).formula.aps
    ruled_out = [t.label for t, s in zip(TASKS, lacking.scores, strict=True) if np.isinf(s)]
    assert ruled_out == [t.label for t in TASKS if "pan" in t.formula.aps]
    # a layout with none of the tasks' propositions rules nothing out
    empty = Workspace.from_dict({**doc, "regions": [doc["regions"][0]]})
    (nothing,) = classifier.predict([text], workspace=empty)
    assert nothing.task == "StirringPan"


def test_a_session_remembers_its_earlier_gestures(classifier):
    """Earlier utterances of a session are read with their gestures and layouts
    (``SessionContext.previous_gestures`` / ``previous_workspaces``), as the batch reads them:
    ``generate(session=)`` sees one utterance at a time and gets the same belief."""
    from ltlkit.neural.intent import SessionContext

    texts = ["chop that one", "and that one too", "now chop this one"]
    gestures = [_gesture("onion", 3), None, _gesture("tomato", 4)]
    context = SessionContext(session_start="anywhere")
    batch = classifier.predict(texts, context, gestures=gestures, workspace=KITCHEN)
    context_last = SessionContext(previous_texts=tuple(texts[:2]),
                                  previous_gestures=tuple(gestures[:2]),
                                  previous_workspaces=(KITCHEN, KITCHEN),
                                  session_start="anywhere")
    (last,) = classifier.predict(texts[2:], context_last, gestures=gestures[2:],
                                 workspace=KITCHEN)
    np.testing.assert_allclose(last.scores, batch[2].scores, rtol=1e-5, atol=1e-7)
    assert batch[0].task == "CuttingOnion" and last.task == "CuttingTomato"
    # without the first gesture, "chop that one" says nothing of which vegetable
    forgot = classifier.predict(texts[2:], SessionContext(previous_texts=tuple(texts[:2]),
                                                          session_start="anywhere"),
                                gestures=gestures[2:], workspace=KITCHEN)[0]
    assert not np.allclose(forgot.scores, batch[2].scores, rtol=1e-3)
    with pytest.raises(ConfigError, match="previous_gestures"):
        SessionContext(previous_texts=("chop that one",), previous_gestures=(None, None))
    with pytest.raises(ConfigError, match="previous_workspaces"):
        SessionContext(previous_texts=("a", "b"), previous_workspaces=(KITCHEN,))
