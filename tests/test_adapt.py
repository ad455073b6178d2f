"""Adapted embeddings: deterministic from the seed, saved as safetensors, loaded safely."""
from __future__ import annotations

import json

import numpy as np
import pytest

from ltlkit.errors import ConfigError, DataError
from ltlkit.neural.adapt import AdaptConfig, adapt_embedder, adaptation_pairs, load_embedder
from ltlkit.neural.data.tasks import TASKS

pytest.importorskip("sentence_transformers")


def test_pairs_use_training_phrasings_only():
    batches = adaptation_pairs(6, seed=1)
    assert len(batches) == 6 and all(len(b) == len(TASKS) for b in batches)
    descriptions = {t.description for t in TASKS}
    train = {p for t in TASKS for p in t.paraphrases}
    held = {p.lower() for t in TASKS for p in (*t.heldout, *t.referential)}
    for batch in batches:
        assert all(pos in descriptions or pos in train for _, pos in batch)
        assert not any(a.lower() in held for a, _ in batch)
    assert adaptation_pairs(6, seed=1) == batches
    assert adaptation_pairs(6, seed=2) != batches
    with pytest.raises(ConfigError, match="steps"):
        AdaptConfig(steps=0)


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    base = tmp_path_factory.mktemp("adapt")
    cfg = AdaptConfig(steps=2, seed=7, warmup=0, lr=1e-4)
    return [(base / name, adapt_embedder(base / name, cfg, progress=False))
            for name in ("a", "b")]


@pytest.mark.slow  # two 2-step trainings: about 45 s on the loaded shared machine
def test_adapted_embedder_is_deterministic_from_its_seed(runs):
    (a, rec_a), (_, rec_b) = runs
    assert rec_a["weights_sha256"] == rec_b["weights_sha256"]
    assert rec_a["losses"] == rec_b["losses"] and len(rec_a["losses"]) == 2
    from ltlkit.neural.data.embeddings import default_model_path

    assert (a / "model.safetensors").read_bytes() != (
        default_model_path() / "model.safetensors").read_bytes()  # it did train
    meta = json.loads((a / "adapt.json").read_text())
    assert meta["config"]["seed"] == 7 and meta["format"] == "ltlkit-adapted-embedder"


@pytest.mark.slow
def test_run_is_safetensors_and_loaded_safely(runs, tmp_path):
    import shutil

    (a, _), _ = runs
    files = {p.suffix for p in a.rglob("*") if p.is_file()}
    assert ".safetensors" in files and not files & {".bin", ".pt", ".pth", ".pkl", ".pickle"}
    emb = load_embedder(a, cache=False)
    vec = emb.encode(["chop the onion", "stir the soup"])
    assert vec.shape == (2, 384)
    np.testing.assert_allclose(np.linalg.norm(vec, axis=1), 1.0, atol=1e-5)
    from ltlkit.neural.intent import IntentClassifier

    clf = IntentClassifier(emb)
    assert clf.predict("chop the onion")[0].formula is not None
    bad = tmp_path / "bad"
    shutil.copytree(a, bad)
    (bad / "pytorch_model.bin").write_bytes(b"not loaded")
    with pytest.raises(DataError, match="pickle"):
        load_embedder(bad)
    (bad / "pytorch_model.bin").unlink()
    raw = bytearray((bad / "model.safetensors").read_bytes())
    raw[-1] ^= 1
    (bad / "model.safetensors").write_bytes(bytes(raw))
    with pytest.raises(DataError, match="weights_sha256"):
        load_embedder(bad)
    (bad / "adapt.json").unlink()
    with pytest.raises(DataError, match=r"adapt\.json"):
        load_embedder(bad)
    with pytest.raises(DataError, match="not found"):
        load_embedder(tmp_path / "missing")
    other = tmp_path / "other"
    other.mkdir()
    (other / "x.txt").write_text("mine")
    with pytest.raises(ConfigError, match="not an adapted-embedder run"):
        adapt_embedder(other, AdaptConfig(steps=1), progress=False)
    assert (other / "x.txt").read_text() == "mine"


def test_cli_refuses_a_folder_that_is_not_a_run(tmp_path, capsys):
    from ltlkit.cli import main

    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "notes.txt").write_text("keep")
    assert main(["train", "embedder", "--out", str(mine), "--steps", "1"]) == 2
    assert "not an adapted-embedder run" in capsys.readouterr().err
    assert (mine / "notes.txt").read_text() == "keep"
