"""Embedder (real MiniLM, offline) and the zero-shot intent classifier."""
from __future__ import annotations

import numpy as np
import pytest

from ltlkit.errors import ConfigError, DataError
from ltlkit.neural.data.sample import Sample
from ltlkit.neural.data.tasks import TASKS, task
from ltlkit.neural.intent import IntentClassifier, SessionContext, evaluate_intent

pytest.importorskip("sentence_transformers")


@pytest.fixture(scope="session")
def embedder():
    from ltlkit.neural.data.embeddings import Embedder

    return Embedder(progress=False)  # default on-disk cache: reruns skip the model


@pytest.fixture(scope="session")
def classifier(embedder):
    return IntentClassifier(embedder)


def test_embeddings_are_unit_vectors_and_cached(embedder, tmp_path):
    from ltlkit.neural.data.embeddings import Embedder

    fresh = Embedder(cache_dir=tmp_path, progress=False)
    fresh._model = embedder.model  # share the loaded model; the cache is what is tested
    emb = fresh.encode(["pick up the onion", "stir the soup", "pick up the onion"])
    assert emb.shape == (3, 384) and emb.dtype == np.float32
    np.testing.assert_allclose(np.linalg.norm(emb, axis=1), 1.0, atol=1e-5)
    np.testing.assert_array_equal(emb[0], emb[2])
    assert fresh.encode("stir the soup").shape == (384,)
    reread = Embedder(cache_dir=tmp_path, progress=False)
    np.testing.assert_array_equal(reread.encode(["stir the soup"])[0], emb[1])
    assert reread._model is None  # served from disk without loading the model
    assert reread.dim == 384
    with pytest.raises(DataError, match="not a string"):
        reread.encode(["ok", 3])
    assert fresh.encode([]).shape == (0, 384)


@pytest.mark.parametrize("text, label", [
    ("chop the celery", "CuttingCelery"),
    ("uh Baxter, could you grab a carrot for me", "PickUpCarrot"),
    ("pour a little oil in the frying pan", "OiltoPan"),
    ("put the dirty pot in the sink", "CleanUp"),
    ("turn off the left burner", "PanTurnOffGas"),
    ("sprinkle some salt", "AddSalt"),
])
def test_zero_shot_obvious_utterances(classifier, text, label):
    (intent,) = classifier.predict([text])
    assert intent.task == label, (text, intent.task)
    assert intent.mode == "zero-shot" and intent.scores.shape == (28,)
    assert intent.formula.equivalent(task(label).template)
    assert (intent.action, intent.object) == task(label).intent
    assert 0 < intent.score <= 1


def test_heldout_paraphrases(classifier):
    held = [Sample(instruction=p, task=t.label, action=t.action, object=t.object,
                   formula=t.template, participant="held", session=f"{t.label}-{i}")
            for t in TASKS for i, p in enumerate(t.heldout)]
    report = evaluate_intent(classifier, held)
    assert report.n == len(held) >= 84
    assert report.accuracy >= 0.65, report.to_dict()


def test_session_context_resolves_references(classifier):
    (plain,) = classifier.predict(["now chop it"])
    ctx = SessionContext(participant="x", previous_tasks=("CuttingTomato",),
                         previous_texts=("pick up the potato",))
    (inside,) = classifier.predict(["now chop it"], context=ctx)
    assert inside.mode == "session" and inside.task == "CuttingPotato"
    assert 0 < inside.score <= 1 and abs(float(inside.scores.sum()) - 1) < 1e-5
    assert plain.mode == "zero-shot"


def test_session_mode_follows_the_storyline(classifier):
    texts = ["walk forward", "cut the apple", "turn on the burner under the pot",
             "put the lid on", "now the other way"]
    got = [i.task for i in classifier.predict(texts, context="session")]
    assert got[:4] == ["BasicMovements", "CuttingApple", "PotTurnOnGas", "LidOnWater"]
    indices = [task(t).index for t in got]
    assert indices == sorted(indices)


def test_session_context_helps_on_real_speech(classifier, shared_dir):
    from ltlkit.neural.data.natsgld import is_instruction, load_natsgld

    root = shared_dir / "natsgld"
    if not root.is_dir():
        pytest.skip(f"{root} not found")
    samples, _ = load_natsgld(root)
    usable = [s for s in samples if is_instruction(s.instruction)]
    plain = evaluate_intent(classifier, usable)
    session = evaluate_intent(classifier, usable, context="session")
    assert plain.n == session.n == 147
    assert set(plain.per_participant) == {"40", "49"}
    assert session.accuracy > plain.accuracy + 0.15, (plain.to_dict(), session.to_dict())
    assert plain.accuracy > 1 / 28 * 5  # far above chance


@pytest.mark.parametrize("kwargs, message", [
    ({"prototypes": "paraphrase"}, "prototypes"), ({"temperature": 0.0}, "temperature"),
    ({"decay": 1.0}, "decay"), ({"stay": -1.0}, "stay"),
])
def test_classifier_options(embedder, kwargs, message):
    with pytest.raises(ConfigError, match=message):
        IntentClassifier(embedder, **kwargs)


def test_bad_context(classifier):
    with pytest.raises(ConfigError, match="context must be"):
        classifier.predict(["stir"], context="participant")
    with pytest.raises(DataError, match="unknown NatSGLD task label"):
        SessionContext(previous_tasks=("Dance",))
    with pytest.raises(DataError, match="no samples"):
        evaluate_intent(classifier, [])


def test_session_start_anywhere(embedder):
    clf = IntentClassifier(embedder, session_start="anywhere")
    got = clf.predict(["stir the soup in the pot", "now put the lid on the soup"],
                      context="session")
    assert [i.task for i in got] == ["StirringPot", "LidOnSoup"]
    with pytest.raises(ConfigError, match="session_start"):
        IntentClassifier(embedder, session_start="middle")


def test_session_context_start_overrides_the_classifier(classifier):
    """A session joined midway (``SessionContext.session_start="anywhere"``) is read by the
    text, not by the top-of-storyline prior of the classifier's default ("beginning")."""
    texts = ["stir the soup in the pot", "now put the lid on the soup"]
    top = classifier.predict(texts, SessionContext())
    mid = classifier.predict(texts, SessionContext(session_start="anywhere"))
    assert [i.task for i in top] == ["LidOnWater", "LidOnWater"]  # the prior wins at the top
    assert [i.task for i in mid] == ["StirringPot", "LidOnSoup"]
    assert mid[1].scores[task("LidOnSoup").index] > 0.5
    with pytest.raises(ConfigError, match="session_start"):
        SessionContext(session_start="middle")  # type: ignore[arg-type]


def test_unknown_model_is_a_config_error(tmp_path):
    from ltlkit.neural.data.embeddings import Embedder

    bad = Embedder(tmp_path / "no-such-model", cache=False, progress=False)
    with pytest.raises(ConfigError, match="cannot load sentence model"):
        bad.encode(["hello there robot"])
    with pytest.raises(ConfigError, match="batch_size"):
        Embedder(batch_size=0)


def test_embedder_removes_disfluencies_unless_told_not_to(embedder, tmp_path):
    from ltlkit.neural.data.embeddings import Embedder

    spoken, plain = "uh Baxter, grab the, grab the onion please", "grab the onion"
    np.testing.assert_allclose(embedder.encode(spoken), embedder.encode(plain), atol=1e-6)
    raw = Embedder(cache_dir=tmp_path, progress=False, clean=False)
    assert float(raw.encode(spoken) @ raw.encode(plain)) < 0.999


def test_log_prior_is_a_tempered_softmax_of_the_similarities(classifier, embedder):
    texts = ["grab the onion", "stir the soup"]
    emb = embedder.encode(texts)  # (2, E)
    prior = classifier.log_prior(emb)
    sims = classifier.similarities(texts)
    np.testing.assert_allclose(np.exp(prior).sum(1), 1.0, rtol=1e-5)
    assert (prior.argmax(1) == sims.argmax(1)).all()
    by_hand = sims / classifier.temperature
    by_hand = by_hand - np.log(np.exp(by_hand).sum(1, keepdims=True))
    np.testing.assert_allclose(prior, by_hand, rtol=1e-4, atol=1e-4)
    assert classifier.log_prior(emb, 1.0).max() < prior.max()  # a warmer prior is flatter
    with pytest.raises(DataError, match="expected embeddings"):
        classifier.log_prior(np.zeros((2, 7)))
