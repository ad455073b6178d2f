"""ltlkit.translate (issue 15): a tiny translator trained here, grounding, validity, CLI."""
from __future__ import annotations

import hashlib
import itertools
import json
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("torch")

import torch
from safetensors.torch import load_file, save_file

import ltlkit
from ltlkit.cli import main
from ltlkit.errors import CheckpointError, ConfigError, GroundingError
from ltlkit.neural.translation import data as D
from ltlkit.neural.translation.model import ModelConfig, sequence_logprobs
from ltlkit.neural.translation.pipeline import Proposition, Translator
from ltlkit.neural.translation.train import (
    TrainConfig,
    load_run,
    train_translator,
    training_pairs,
)

# the module trains a tiny translator once (about 25 s of CPU; longer on a loaded machine)
pytestmark = pytest.mark.slow

TINY = TrainConfig(epochs=12, templates=700, lang2ltl=False, batch_size=32, lr=3e-3,
                   ranker_epochs=8,
                   model=ModelConfig(d_model=48, heads=4, enc_layers=1, dec_layers=1, ff=96,
                                     tag_dim=24, tag_hidden=24, max_tgt=40,
                                     rank_structured=False))


@pytest.fixture(scope="module")
def run(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("translator")
    train_translator(out, TINY, progress_bar=False)
    return out


@pytest.fixture(scope="module")
def tr(run: Path) -> Translator:
    return Translator(run, beam_size=3)


def test_embedded_lang2ltl_is_the_shared_file(shared_dir: Path) -> None:
    csv = shared_dir / "nl2ltl" / "lang2ltl_symbolic" / "symbolic_batch12_noperm.csv"
    if not csv.is_file():
        pytest.skip("no shared Lang2LTL file")
    assert hashlib.sha256(csv.read_bytes()).hexdigest() == D.LANG2LTL_SHA256
    pairs = D.lang2ltl_pairs()
    assert len(pairs) == 1156 and len({p.group for p in pairs}) == 15
    first = pairs[3]  # "visit a and b" -> & F a F b
    assert first.words == ("visit", "P1", "and", "P2")
    assert ltlkit.parse(first.formula).equivalent("F p1 & F p2")


def test_utterance_split_keeps_an_utterance_in_one_part() -> None:
    pairs = D.lang2ltl_pairs()
    split = D.utterance_split(pairs)
    texts = {k: {pairs[i].text for i in v} for k, v in split.items()}
    assert not (texts["train"] & texts["test"]) and not (texts["val"] & texts["test"])
    assert sum(len(v) for v in split.values()) == len(pairs)


def test_heldout_templates_share_no_phrasing_with_training() -> None:
    train = {p.text for p in D.template_pairs("train", n=400)}
    held = {p.text for p in D.template_pairs("heldout", n=200, seed=3)}
    assert not train & held


def test_every_output_is_a_valid_formula_over_the_placeholders(tr: Translator) -> None:
    rng = np.random.default_rng(0)
    vocab = [*tr.models.src_vocab.words[2:], "zebra", "quantum"]
    rows, ns = [], []
    for _ in range(20):
        n = int(rng.integers(1, 6))
        words = [vocab[int(i)] for i in rng.integers(len(vocab), size=int(rng.integers(1, 15)))]
        rows.append(words + list(D.SLOTS[:n]))
        ns.append(n)
    for beams, n in zip(tr.translate_lifted(rows, ns), ns, strict=True):
        assert beams
        for f, score in beams:
            assert ltlkit.parse(str(f)) == f
            assert set(f.aps) <= set(D.PLACEHOLDERS[:n])
            assert np.isfinite(score)


def test_grounding_exact_alias_fuzzy_and_near_names(tr: Translator) -> None:
    props = [Proposition("red_room", ("crimson room",)), Proposition("red_box")]
    _, gs = tr.ground(["go to the red box"], props)[0]
    assert [(g.span, g.proposition, g.method) for g in gs] == [("red box", "red_box", "exact")]
    _, gs = tr.ground(["go to the crimson room"], props)[0]
    assert [(g.proposition, g.method) for g in gs] == [("red_room", "exact")]
    _, gs = tr.ground(["go to the red rooom"], props)[0]
    assert [(g.proposition, g.method) for g in gs] == [("red_room", "fuzzy")]
    # by embedding (what tagged spans go through): the near name wins, the stranger is refused
    plain = [Proposition("red_room"), Proposition("red_box")]
    (top, score, cands), (none, low, _) = tr._embed_ground(["scarlet room", "purple elephant"],
                                                         plain)
    assert top == "red_room" and cands[0][0] == "red_room" and cands[1][0] == "red_box"
    assert none is None and low < score


def test_an_ungroundable_span_is_reported_not_guessed(tr: Translator, run: Path) -> None:
    ws = ltlkit.Workspace((ltlkit.Region.box("red_room", (0, 0), (0.4, 0.4)),
                           ltlkit.Region.box("red_box", (0.6, 0.6), (0.9, 0.9))))
    text = "go to the red room and then the purple elephant"
    t = ltlkit.translate(text, ws, model=run, strict=False)
    assert t.formula is None
    assert [g.span for g in t.ungrounded] == ["purple elephant"]
    with pytest.raises(GroundingError, match="purple elephant") as err:
        ltlkit.translate(text, ws, model=run)
    assert err.value.spans == ("purple elephant",)
    with pytest.raises(GroundingError, match=r"no place or object|grounds nowhere"):
        ltlkit.translate("hello there", ["red_room"], model=run)


def test_tiny_model_gets_simple_patterns_right_on_heldout_names(run: Path) -> None:
    cases = [("go to the harbor bridge", "F harbor_bridge"),
             ("go to the bakery then the clock spire", "F(bakery & F clock_spire)"),
             ("avoid the firehouse", "G !firehouse"),
             ("go to the museum and never touch the cinema", "F museum & G !cinema")]
    props = ["harbor_bridge", "bakery", "clock_spire", "firehouse", "museum", "cinema"]
    out = ltlkit.translate([c[0] for c in cases], props, model=run)
    hits = sum(t.formula.equivalent(gold) for t, (_, gold) in zip(out, cases, strict=True))
    assert hits >= 3, [str(t.formula) for t in out]
    for t in out:  # round trip: lifted -> grounded -> ltlkit.parse
        assert ltlkit.parse(str(t.formula)) == t.formula
        assert set(t.formula.aps) <= set(props)
        assert set(t.lifted.aps) <= set(D.PLACEHOLDERS)


def _bow_accuracy(held: list[D.LiftedPair]) -> float:
    """The bag-of-words baseline on ``held``: the nearest training utterance's formula."""
    train = D.template_pairs("train", n=TINY.templates, seed=TINY.seed)
    sets = [set(p.words) for p in train]

    def nearest(p: D.LiftedPair) -> str:
        w = set(p.words)
        return train[int(np.argmax([len(w & s) / len(w | s) for s in sets]))].formula

    return float(np.mean([ltlkit.parse(nearest(p)).equivalent(p.formula) for p in held]))


def _accuracy(tr: Translator, held: list[D.LiftedPair]) -> float:
    outs = tr.translate_lifted([p.words for p in held], [p.n_props for p in held])
    return float(np.mean([b[0][0].equivalent(p.formula) for b, p in zip(outs, held,
                                                                       strict=True)]))


def test_tiny_model_beats_bag_of_words_on_heldout_utterances(tr: Translator) -> None:
    held = D.template_pairs("heldout", n=120, seed=11)
    model, bow = _accuracy(tr, held), _bow_accuracy(held)
    assert model > bow, (model, bow)


def test_translate_rejects_bad_arguments(run: Path) -> None:
    for bad, match in [("", "empty"), (3, "must be a string")]:
        with pytest.raises(ConfigError, match=match):
            ltlkit.translate([bad], ["a"], model=run)  # type: ignore[list-item]
    with pytest.raises(ConfigError, match="propositions"):
        ltlkit.translate("go to a", 5, model=run)
    with pytest.raises(ConfigError, match=r"propositions\[0\]"):
        ltlkit.translate("go to a", ["not a name"], model=run)


def test_cli_translate_exit_codes(run: Path, tmp_path: Path, capsys) -> None:
    assert main(["translate", "go to the sink then the stove", "--model", str(run),
                 "--json"]) == 0
    doc = json.loads(capsys.readouterr().out.splitlines()[0])
    assert doc["formula"] and {g["proposition"] for g in doc["groundings"]} == {"sink", "stove"}
    assert main(["translate", "go to the lamp", "--props", "lamp,desk", "--model",
                 str(run)]) == 0
    assert "formula:" in capsys.readouterr().out
    bad_ws = tmp_path / "w.yaml"
    bad_ws.write_text("regions: [{name: a, kind: box, lo: [0, 0], hi: [1, 1], aliases: 3}]\n")
    for argv, message in [
        (["translate", " ", "--model", str(run)], "empty"),
        (["translate", "go to x", "--props", "a,,b", "--model", str(run)], "empty name"),
        (["translate", "go to a", "--props", "a", "--workspace", "kitchen"], "exclude"),
        (["translate", "go to a", "--workspace", str(bad_ws), "--model", str(run)],
         "field 'aliases'"),
        (["translate", "go to the purple elephant", "--props", "red_room,red_box",
          "--model", str(run)], "grounds nowhere"),
        (["translate", "go to a", "--props", "a", "--model", str(tmp_path)], "translator run"),
        (["train", "translator", "--out", str(tmp_path / "r"), "--resume"], "resume"),
    ]:
        assert main(argv) == 2, argv
        assert message in capsys.readouterr().err, argv


def test_generate_translates_in_a_custom_workspace(run: Path, tmp_path: Path,
                                                   monkeypatch) -> None:
    import shutil

    from ltlkit.neural.translation.train import DEFAULT_NAME

    shutil.copytree(run, tmp_path / "runs" / DEFAULT_NAME)  # the cached default, pre-trained
    monkeypatch.setenv("LTLKIT_CACHE", str(tmp_path))
    ws = ltlkit.Workspace((ltlkit.Region.box("lamp", (0.1, 0.6), (0.3, 0.8)),
                           ltlkit.Region.box("desk", (0.6, 0.6), (0.8, 0.8))), name="lab")
    g = ltlkit.generate("go to the lamp", workspace=ws, start=(0.5, 0.1))
    assert g.formula_source == "translate"
    assert g.formula.equivalent("F lamp")
    assert ltlkit.check(g.formula, g.trajectory, ws).ok


def test_sequence_logprobs_is_the_teacher_forced_sum(tr: Translator) -> None:
    m = tr.models
    src = torch.tensor([m.src_vocab.ids(["go", "to", "P1", "then", "P2"]),
                        m.src_vocab.ids(["avoid", "P1", "and", "P2", ","])])
    targets = [m.tokenizer.encode("F(p1 & F p2)"), m.tokenizer.encode("G !p1 & G !p2"),
               m.tokenizer.encode("F p1")]
    rows = [0, 1, 1]
    got = sequence_logprobs(m.seq2seq, src, rows, targets, chunk=2)
    for value, row, t in zip(got, rows, targets, strict=True):
        with torch.no_grad():
            tgt = torch.tensor([t])
            logp = torch.log_softmax(m.seq2seq(src[row:row + 1], tgt[:, :-1]), dim=-1)
        want = float(logp[0, torch.arange(len(t) - 1), tgt[0, 1:]].sum())
        assert value == pytest.approx(want, abs=1e-4)
    assert got[1] > got[2]  # the avoidance reads as avoidance, not as one visit
    with pytest.raises(ConfigError, match="rows"):
        sequence_logprobs(m.seq2seq, src, [0], targets)


def test_the_run_keeps_its_formula_inventory_and_ranker(run: Path, tmp_path: Path) -> None:
    meta = json.loads((run / "meta.json").read_text())
    inventory = sorted({p.formula for p in training_pairs(TINY)})
    assert meta["formulas"] == inventory and meta["ranker"] is True
    models, _ = load_run(run)
    assert models.formulas == tuple(inventory) and models.ranker is not None
    # a run saved before the inventory: rebuilt from its config, the same
    old = tmp_path / "old"
    old.mkdir()
    (old / "config.json").write_bytes((run / "config.json").read_bytes())
    weights = load_file(str(run / "model.safetensors"))
    save_file({k: v for k, v in weights.items() if not k.startswith("ranker.")},
              str(old / "model.safetensors"))
    (old / "meta.json").write_text(json.dumps({k: v for k, v in meta.items()
                                               if k not in ("formulas", "ranker")}))
    models, _ = load_run(old)
    assert models.formulas == tuple(inventory) and models.ranker is None
    beams = Translator(old).translate_lifted([["go", "to", "P1"]], [1])[0]
    assert beams and set(beams[0][0].aps) == {"p1"}  # the seq2seq path alone
    (old / "meta.json").write_text(json.dumps({**meta, "formulas": ["F p1", "F ("]}))
    with pytest.raises(CheckpointError, match="malformed"):
        load_run(old)


def test_ranker_answers_from_the_inventory_and_beats_bag_of_words(tr: Translator,
                                                                    run: Path) -> None:
    held = D.template_pairs("heldout", n=120, seed=11)
    inventory = {str(ltlkit.parse(x)) for x in tr.models.formulas}
    sizes = {len(ltlkit.parse(x).aps) for x in inventory}
    outs = tr.translate_lifted([p.words for p in held], [p.n_props for p in held])
    for beams, p in zip(outs, held, strict=True):
        assert beams and all(set(f.aps) <= set(D.PLACEHOLDERS[:p.n_props]) for f, _ in beams)
        if p.n_props in sizes:  # confidence 0: the ranker answers from the inventory
            assert str(beams[0][0]) in inventory
    ranked = np.mean([b[0][0].equivalent(p.formula) for b, p in zip(outs, held, strict=True)])
    # the ranker never confident enough: the seq2seq answers (shown beside the figures)
    seq_acc = _accuracy(Translator(run, beam_size=3, confidence=1.0), held)
    bow = _bow_accuracy(held)
    assert ranked > bow, (ranked, seq_acc, bow)
    with pytest.raises(ConfigError, match="confidence"):
        Translator(run, confidence=1.5)


def test_evaluate_prints_a_translator_run_table(run: Path, capsys) -> None:
    assert main(["evaluate", str(run), "--json", "--no-natsgld", "--kitchen", "40"]) == 0
    rows = json.loads(capsys.readouterr().out)["translator"][str(run)]
    kitchen = rows["kitchen held-out phrasings (pipeline)"]
    assert kitchen["n"] == 40 and 0.0 < kitchen["accuracy"] <= 1.0
    assert kitchen["valid_of_translated"] == 1.0
    assert main(["evaluate", str(run), "--no-natsgld", "--kitchen", "-1"]) == 2


def test_tagger_inputs_read_chosen_words_as_unknown_keeping_their_ngrams() -> None:
    from ltlkit.neural.translation.model import Vocab, tagger_inputs

    vocab = Vocab(["go", "to", "the"])
    words = [["go", "to", "the", "sink"], ["go", "to"]]
    ids, grams, offsets = tagger_inputs(words, vocab)
    ids2, grams2, offsets2 = tagger_inputs(words, vocab, [[0, 2], []])
    assert ids[0].tolist() == [2, 3, 4, 1] and ids2[0].tolist() == [1, 3, 1, 1]
    assert ids2[1].tolist() == ids[1].tolist()
    assert torch.equal(grams, grams2) and torch.equal(offsets, offsets2)


# -- the structured ranker (skeleton x slot order) -------------------------------------------
_ORDINALS = ("first", "second", "third")


def _ordinal_pair(verb: str, ranks: tuple[int, ...]) -> D.LiftedPair:
    """``"visit P1 third , P2 first , P3 second"`` → ``F(p2 & F(p3 & F p1))``: placeholder
    ``i`` is visited ``ranks[i]``-th."""
    text = verb + " " + " , ".join(f"P{i + 1} {_ORDINALS[r]}" for i, r in enumerate(ranks))
    order = sorted(range(len(ranks)), key=lambda i: ranks[i])
    f = f"p{order[-1] + 1}"
    for i in reversed(order[:-1]):
        f = f"(p{i + 1} & F {f})"
    return D.LiftedPair(tuple(D.tokenize(text)), str(ltlkit.parse("F " + f)), "ordinal",
                        "test", len(ranks))


def _ordinal_ranker(train: list[D.LiftedPair], structured: bool):
    from ltlkit.neural.translation.structured import StructuredTargets
    from ltlkit.neural.translation.train import TranslatorModels, _train_ranker, _vocabs

    torch.manual_seed(0)
    cfg = TrainConfig(ranker_epochs=30, ranker_variants=1, batch_size=4)
    mcfg = ModelConfig(rank_dim=48, rank_structured=structured)
    st = (StructuredTargets.from_pairs([p.formula for p in train], [p.group for p in train])
          if structured else None)
    models = TranslatorModels(*_vocabs(train), mcfg, sorted({p.formula for p in train}),
                              ranker=True, structure=st)
    _train_ranker(models, train, train[:6], cfg, np.random.default_rng(0), False)
    return models.eval()


def test_structured_ranker_answers_an_order_no_training_pair_had() -> None:
    from ltlkit.neural.data.embeddings import Embedder
    from ltlkit.neural.translation.model import ranker_text
    from ltlkit.neural.translation.structured import instantiate, skeleton

    # every order of two and three visits but one: "P1 third , P2 first , P3 second"
    unseen = (2, 0, 1)
    train = [_ordinal_pair(v, r) for v in ("visit", "go to", "reach", "head to")
             for n in (2, 3) for r in itertools.permutations(range(n)) if r != unseen]
    held = [_ordinal_pair(v, unseen) for v in ("visit", "go to", "reach", "head to",
                                                "stop at", "get to")]
    gold = held[0].formula
    assert gold not in {p.formula for p in train}
    assert instantiate(*skeleton(gold)) == gold
    emb = Embedder(clean=False, cache=False, progress=False)
    states = emb.token_states([ranker_text(p.words) for p in held])
    got = {}
    for structured in (False, True):
        models = _ordinal_ranker(train, structured)
        best = models.rank(states, [p.words for p in held], [3] * len(held),
                           emb.model.tokenizer.tokenize, keep=1)
        got[structured] = float(np.mean([ltlkit.parse(b[0][0]).equivalent(gold)
                                         for b in best]))
    # the inventory classifier cannot answer it; the structured ranker mostly does (4 of 6
    # here), and so beats the bag-of-words nearest training utterance, which cannot either
    sets = [set(p.words) for p in train]
    bow = float(np.mean([ltlkit.parse(train[int(np.argmax(
        [len(set(p.words) & s) / len(set(p.words) | s) for s in sets]))].formula
    ).equivalent(gold) for p in held]))
    assert got[False] == 0.0 and bow == 0.0
    assert got[True] >= 0.5, got


def test_a_structured_run_saves_loads_and_translates(tmp_path: Path) -> None:
    import dataclasses

    from ltlkit.neural.translation.structured import StructuredRanker, skeleton

    cfg = dataclasses.replace(TINY, epochs=2, model=dataclasses.replace(
        TINY.model, rank_structured=True))
    run = tmp_path / "structured"
    train_translator(run, cfg, progress_bar=False)
    meta = json.loads((run / "meta.json").read_text())
    assert meta["skeletons"] == sorted({skeleton(p.formula)[0] for p in training_pairs(cfg)})
    models, loaded = load_run(run)
    assert loaded.model.rank_structured and isinstance(models.ranker, StructuredRanker)
    tr = Translator(run, beam_size=3)
    held = D.template_pairs("heldout", n=120, seed=11)
    outs = tr.translate_lifted([p.words for p in held], [p.n_props for p in held])
    for beams, p in zip(outs, held, strict=True):  # valid formulas over the placeholders
        f = beams[0][0]
        assert ltlkit.parse(str(f)) == f and set(f.aps) <= set(D.PLACEHOLDERS[:p.n_props])
    assert _accuracy(tr, held) > _bow_accuracy(held)
    # a run saved before the field existed is the inventory classifier
    doc = json.loads((run / "config.json").read_text())
    del doc["train"]["model"]["rank_structured"]
    assert not TrainConfig.from_dict(doc["train"]).model.rank_structured
    (run / "meta.json").write_text(json.dumps({k: v for k, v in meta.items()
                                               if k != "skeletons"}))
    with pytest.raises(CheckpointError, match="skeletons"):
        load_run(run)


def test_ranker_fit_val_trains_the_ranker_on_val_and_keeps_its_last_epoch(
        tmp_path: Path, monkeypatch) -> None:
    import dataclasses

    from ltlkit.neural.translation import train as T

    val = [D.LiftedPair(("visit", "P1", "then", "P2", "then", "P3", "in", "this", "order"),
                        "F(p1 & F(p2 & F p3))", "sequenced_visit", "lang2ltl", 3),
           D.LiftedPair(("never", "visit", "P1", "or", "P2", "or", "P3"),
                        "G !p1 & (G !p2 & G !p3)", "global_avoidance", "lang2ltl", 3)]
    monkeypatch.setattr(T, "split_pairs", lambda cfg: {"train": [], "val": val, "test": []})
    cfg = dataclasses.replace(TINY, epochs=1, ranker_epochs=3, templates=60,
                              ranker_fit_val=True)
    summary = train_translator(tmp_path / "fit", cfg, progress_bar=False)
    meta = json.loads((tmp_path / "fit" / "meta.json").read_text())
    assert {p.formula for p in val} <= set(meta["formulas"])  # the ranker's classes
    assert summary["ranker_best_epoch"] == 3
    assert "G !p1 & (G !p2 & G !p3)" not in {p.formula for p in training_pairs(cfg, {
        "train": [], "val": val, "test": []})}  # the seq2seq's pairs: train only
    with pytest.raises(ConfigError, match="ranker_keep"):
        train_translator(tmp_path / "bad", dataclasses.replace(cfg, ranker_keep="best"),
                         progress_bar=False)
