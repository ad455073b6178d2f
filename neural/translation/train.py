"""Training the translator (``ltlkit train translator --out RUN``) and the cached default.

A run folder holds ``config.json`` (model sizes, training settings, the split), ``meta.json``
(vocabularies), ``model.safetensors`` (both models' weights, no pickle) and ``metrics.csv``
(one row per epoch: losses, validation token accuracy). The epoch with the best validation
loss is kept; the test split is not read here.

Data: the Lang2LTL pairs of the chosen split's ``train`` part (by utterance, or all pattern
types but ``held_patterns``) and the kitchen templates' training phrasings, re-augmented every
epoch (articles, disfluencies; the templates also reorder clauses). The tagger sees the same
utterances with names of one to four words put in for the placeholders.
"""
from __future__ import annotations

import csv
import io
import json
import logging
import os
import time
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, Literal

import numpy as np
import torch
from torch import nn

from ltlkit._io import atomic_path, atomic_write
from ltlkit._progress import progress
from ltlkit.errors import CheckpointError, ConfigError, FormulaError, FormulaSyntaxError
from ltlkit.formula import Formula
from ltlkit.neural.translation import data as D
from ltlkit.neural.translation.model import (
    TAGS,
    FormulaRanker,
    LiftedSeq2Seq,
    ModelConfig,
    SpanTagger,
    Vocab,
    ranker_inputs,
    ranker_text,
    tagger_inputs,
)
from ltlkit.neural.translation.structured import (
    StructuredRanker,
    StructuredTargets,
    pieces_tensor,
    placeholder_pieces,
    structured_loss,
    structured_predict,
)

__all__ = ["RUN_FILES", "TrainConfig", "TranslatorModels", "default_translator_dir",
           "load_run", "train_default", "train_translator", "training_pairs"]

log = logging.getLogger(__name__)
RUN_FILES = ("config.json", "meta.json", "model.safetensors", "metrics.csv")
DEFAULT_NAME = "translator-default"


@dataclass(frozen=True)
class TrainConfig:
    """Training settings (defaults: the ``ltlkit train translator`` run)."""

    epochs: int = 20  # passes over the (re-augmented) training pairs
    batch_size: int = 16  # pairs per step (small: more updates per CPU second)
    lr: float = 1.5e-3  # AdamW learning rate, decayed linearly to 5% of it
    weight_decay: float = 0.01  # AdamW weight decay
    label_smoothing: float = 0.0  # on the formula tokens
    templates: int = 800  # kitchen template pairs added to the training data
    split: str = "utterance"  # "utterance" (train/val/test by utterance) or "pattern"
    held_patterns: tuple[str, ...] = ()  # pattern types kept out when split == "pattern"
    seed: int = 0  # weights, augmentation and split
    threads: int = 2  # torch CPU threads
    lang2ltl: bool = True  # include the embedded Lang2LTL pairs
    tag_unknown: float = 0.15  # share of command words the tagger reads as <unk> in training
    ranker_epochs: int = 15  # formula ranker passes (0: no ranker; the seq2seq alone decides)
    ranker_variants: int = 2  # utterances per pair the ranker reads: as written + augmented
    #: which ranker epoch is kept: "loss" (least validation loss) or "last"
    ranker_keep: Literal["loss", "last"] = "loss"
    #: the ranker trains on the val split's pairs too (and keeps its last epoch: nothing is
    #: left to choose one by); the seq2seq and tagger still choose their epoch on val
    ranker_fit_val: bool = False
    model: ModelConfig = field(default_factory=ModelConfig)

    def to_dict(self) -> dict[str, Any]:
        doc = asdict(self)
        doc["held_patterns"] = list(self.held_patterns)
        return doc

    @classmethod
    def from_dict(cls, doc: dict[str, Any]) -> TrainConfig:
        doc = dict(doc)
        unknown = sorted(set(doc) - set(cls.__dataclass_fields__))
        if unknown:
            raise ConfigError(f"translator training config: unknown field {unknown[0]!r}")
        doc.setdefault("ranker_fit_val", False)  # runs from before the field
        model = ModelConfig.from_dict(doc.pop("model", {}))
        doc["held_patterns"] = tuple(doc.get("held_patterns", ()))
        return cls(model=model, **doc)


#: a configuration small enough to train in about a minute (the cached default)
FAST = {"epochs": 6, "templates": 500}


class TranslatorModels(nn.Module):
    """The seq2seq, the tagger and (with ``ranker``) the formula ranker, saved together."""

    def __init__(self, src_vocab: Vocab, tag_vocab: Vocab, cfg: ModelConfig,
                 formulas: Sequence[str] = (), *, ranker: bool = False,
                 structure: StructuredTargets | None = None) -> None:
        super().__init__()
        from ltlkit.formula import parse
        from ltlkit.grammar import LTLTokenizer

        self.src_vocab, self.tag_vocab, self.cfg = src_vocab, tag_vocab, cfg
        self.tokenizer = LTLTokenizer(D.PLACEHOLDERS)
        self.seq2seq = LiftedSeq2Seq(len(src_vocab), self.tokenizer.vocab_size, cfg)
        self.tagger = SpanTagger(len(tag_vocab), cfg)
        #: the distinct lifted formulas of the training pairs (the ranker's classes; the
        #: seq2seq re-scores them beside its beams)
        self.formulas: tuple[str, ...] = tuple(formulas)
        #: the inventory parsed, and how many placeholders each formula has
        self.parsed: tuple[Formula, ...] = tuple(parse(f) for f in self.formulas)
        self.formula_props = torch.tensor([len(f.aps) for f in self.parsed], dtype=torch.long)
        #: with ``cfg.rank_structured``: the skeletons the structured ranker chooses among
        self.structure: StructuredTargets | None = None
        self.ranker: FormulaRanker | StructuredRanker | None = None
        if ranker and self.formulas and cfg.rank_dim > 0:
            if cfg.rank_structured:
                self.structure = structure or StructuredTargets.from_pairs(
                    self.formulas, [""] * len(self.formulas))
                self.ranker = StructuredRanker(len(self.structure.skeletons), cfg.rank_dim,
                                               cfg.heads, cfg.rank_layers, cfg.dropout)
            else:
                self.ranker = FormulaRanker(len(self.formulas), cfg)

    def ranker_logprobs(self, states: Sequence[np.ndarray], n_props: Sequence[int]
                        ) -> torch.Tensor:
        """Log-probabilities ``(B, F)`` of the inventory formulas under the ranker, each row
        restricted to the formulas over exactly its ``n_props`` placeholders."""
        assert isinstance(self.ranker, FormulaRanker)
        x, pad = ranker_inputs(states)
        logits = self.ranker(x, pad)
        wrong = self.formula_props[None] != torch.as_tensor(list(n_props))[:, None]
        return torch.log_softmax(logits.masked_fill(wrong, -1e9), dim=-1)


    def rank(self, states: Sequence[np.ndarray], words: Sequence[Sequence[str]],
             n_props: Sequence[int], tokenize: Any, keep: int = 4
             ) -> list[list[tuple[str, float]]]:
        """The ranker's ``keep`` best lifted formula texts with log-probabilities for each
        utterance (MiniLM ``states`` of its lifted ``words``; ``tokenize``: MiniLM's
        word-piece tokenizer, for the structured ranker's placeholder positions); empty
        where the ranker knows no formula over the utterance's ``n_props`` placeholders."""
        assert self.ranker is not None
        if isinstance(self.ranker, StructuredRanker):
            assert self.structure is not None
            x, pad = ranker_inputs(states)
            pieces = pieces_tensor([placeholder_pieces(w, tokenize) for w in words],
                                   x.shape[1])
            return structured_predict(self.ranker, self.structure, x, pad, pieces, n_props,
                                      keep=keep)
        with torch.no_grad():
            logp = self.ranker_logprobs(states, n_props).numpy()
        out = []
        for row in logp:
            order = np.argsort(-row)[:keep]
            out.append([(self.formulas[j], float(row[j])) for j in order if row[j] > -1e8])
        return out


def default_translator_dir() -> Path:
    """``$LTLKIT_CACHE/runs/translator-default`` (or under ``~/.cache/ltlkit``)."""
    base = os.environ.get("LTLKIT_CACHE") or Path.home() / ".cache" / "ltlkit"
    return Path(base) / "runs" / DEFAULT_NAME


def split_pairs(cfg: TrainConfig) -> dict[str, list[D.LiftedPair]]:
    """The Lang2LTL pairs of the run's split: ``train``, ``val`` and ``test`` lists."""
    if not cfg.lang2ltl:
        return {"train": [], "val": [], "test": []}
    pairs = D.lang2ltl_pairs()
    if cfg.split == "utterance":
        idx = D.utterance_split(pairs, seed=cfg.seed)
    elif cfg.split == "pattern":
        if not cfg.held_patterns:
            raise ConfigError("split 'pattern' needs held_patterns")
        held = D.pattern_split(pairs, cfg.held_patterns)
        rest = [pairs[i] for i in held["train"]]
        inner = D.utterance_split(rest, seed=cfg.seed, val=0.1, test=0.0)
        return {"train": [rest[i] for i in inner["train"]],
                "val": [rest[i] for i in inner["val"]],
                "test": [pairs[i] for i in held["test"]]}
    else:
        raise ConfigError(f"split must be 'utterance' or 'pattern', got {cfg.split!r}")
    return {k: [pairs[i] for i in v] for k, v in idx.items()}


def training_pairs(cfg: TrainConfig, parts: dict[str, list[D.LiftedPair]] | None = None
                   ) -> list[D.LiftedPair]:
    """The lifted pairs a run trains on: its split's Lang2LTL ``train`` part and the kitchen
    templates' training phrasings (before augmentation)."""
    parts = split_pairs(cfg) if parts is None else parts
    return list(parts["train"]) + D.template_pairs("train", n=cfg.templates, seed=cfg.seed)


def _formulas(train: Sequence[D.LiftedPair]) -> list[str]:
    """The distinct lifted formulas of the training pairs (the translator's inventory)."""
    return sorted({p.formula for p in train})


def _vocabs(train: Sequence[D.LiftedPair]) -> tuple[Vocab, Vocab]:
    words: dict[str, None] = dict.fromkeys(D.SLOTS)
    for p in train:
        words.update(dict.fromkeys(p.words))
    for extra in (D._ARTICLES, D._FILLERS, D._TAILS, ("uh", "um", "er")):
        for phrase in extra:
            words.update(dict.fromkeys(phrase.split()))
    tag_words = [w for w in words if w not in D.SLOTS]
    return Vocab(words), Vocab(tag_words)


def _names_pool() -> tuple[str, ...]:
    from ltlkit.workspace import Workspace

    kitchen = Workspace.kitchen()
    extra = [r.name.replace("_", " ") for r in kitchen.regions]
    extra += [a for r in kitchen.regions for a in r.aliases]
    return tuple(D.TRAIN_NAMES) + tuple(extra)


_TARGETS: dict[str, list[int]] = {}


def _target(models: TranslatorModels, formula: str) -> list[int]:
    """Token ids of a lifted formula (memoized: parsing costs more than a training step)."""
    ids = _TARGETS.get(formula)
    if ids is None:
        ids = _TARGETS[formula] = models.tokenizer.encode(formula)
    return ids


def _buckets(lengths: np.ndarray, size: int, rng: np.random.Generator) -> list[np.ndarray]:
    """Batches of similar length (little padding), in random order: sort by length plus
    noise, cut, shuffle the batches."""
    order = np.argsort(lengths + rng.uniform(0, 6, size=len(lengths)), kind="stable")
    chunks = [order[i:i + size] for i in range(0, len(order), size)]
    return [chunks[i] for i in rng.permutation(len(chunks))]


def _batch(pairs: Sequence[D.LiftedPair], models: TranslatorModels, rng: np.random.Generator,
           names: Sequence[str], unknown_rate: float = 0.0) -> dict[str, torch.Tensor]:
    """One training batch: seq2seq source/target ids and the tagger's inputs and labels.
    ``unknown_rate``: the share of command words (tag ``O``) the tagger reads as ``<unk>``,
    so that a word it does not know is not taken for a name just for being unknown (every
    name word is unknown to its vocabulary)."""
    cfg = models.cfg
    src_rows, tgt_rows, tag_words, tag_labels = [], [], [], []
    unknown: list[list[int]] = []
    for p in pairs:
        words = D.augment(p, rng)
        src_rows.append(models.src_vocab.ids(words)[: cfg.max_src])
        tgt_rows.append(_target(models, p.formula)[: cfg.max_tgt])
        chosen = [names[int(rng.integers(len(names)))] for _ in D.SLOTS]
        w, t = D.ground(words, chosen)
        tag_words.append(w)
        tag_labels.append([TAGS.index(x) for x in t])
        unknown.append([j for j, x in enumerate(t) if x == "O" and unknown_rate > 0
                        and rng.random() < unknown_rate])
    S = max(len(r) for r in src_rows)
    T = max(len(r) for r in tgt_rows)
    src = torch.zeros((len(pairs), S), dtype=torch.long)
    tgt = torch.zeros((len(pairs), T), dtype=torch.long)
    for i, (s, t) in enumerate(zip(src_rows, tgt_rows, strict=True)):
        src[i, : len(s)] = torch.tensor(s)
        tgt[i, : len(t)] = torch.tensor(t)
    ids, grams, offsets = tagger_inputs(tag_words, models.tag_vocab, unknown)
    labels = torch.full(ids.shape, -100, dtype=torch.long)
    for i, row in enumerate(tag_labels):
        labels[i, : len(row)] = torch.tensor(row)
    return {"src": src, "tgt": tgt, "tag_ids": ids, "grams": grams, "offsets": offsets,
            "labels": labels}


def _losses(models: TranslatorModels, b: dict[str, torch.Tensor], smoothing: float
            ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    logits = models.seq2seq(b["src"], b["tgt"][:, :-1])
    gold = b["tgt"][:, 1:]
    seq = nn.functional.cross_entropy(logits.reshape(-1, logits.shape[-1]), gold.reshape(-1),
                                      ignore_index=0, label_smoothing=smoothing)
    tag_logits = models.tagger(b["tag_ids"], b["grams"], b["offsets"])
    tag = nn.functional.cross_entropy(tag_logits.reshape(-1, len(TAGS)),
                                      b["labels"].reshape(-1), ignore_index=-100)
    mask = gold != 0
    acc = ((logits.argmax(-1) == gold) & mask).sum() / mask.sum().clamp(min=1)
    return seq, tag, acc


def save_weights(models: nn.Module, path: Path) -> None:
    from safetensors.torch import save_file

    with atomic_path(path, error=CheckpointError) as tmp:
        save_file({k: v.detach().contiguous() for k, v in models.state_dict().items()},
                  str(tmp))


def train_translator(out: str | Path, cfg: TrainConfig | None = None, *,
                     progress_bar: bool = True) -> dict[str, Any]:
    """Train both models into the run folder ``out``; returns a summary (times, best epoch,
    validation token accuracy)."""
    cfg = cfg or TrainConfig()
    if cfg.ranker_keep not in ("loss", "last"):
        raise ConfigError(f"ranker_keep must be 'loss' or 'last', got {cfg.ranker_keep!r}")
    if cfg.epochs < 1 or cfg.batch_size < 1:
        raise ConfigError(f"epochs and batch_size must be >= 1, got {cfg.epochs}, "
                          f"{cfg.batch_size}")
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    torch.set_num_threads(max(1, cfg.threads))
    torch.manual_seed(cfg.seed)
    rng = np.random.default_rng(cfg.seed)
    parts = split_pairs(cfg)
    train = training_pairs(cfg, parts)
    val = list(parts["val"]) or D.template_pairs("train", n=100, seed=cfg.seed + 1)
    src_vocab, tag_vocab = _vocabs(train)
    rank_train = train + list(parts["val"]) if cfg.ranker_fit_val else train
    formulas = _formulas(rank_train)
    use_ranker = cfg.ranker_epochs > 0 and cfg.ranker_variants > 0 and cfg.model.rank_dim > 0
    structure = (StructuredTargets.from_pairs([p.formula for p in rank_train],
                                              [p.group for p in rank_train])
                 if use_ranker and cfg.model.rank_structured else None)
    models = TranslatorModels(src_vocab, tag_vocab, cfg.model, formulas, ranker=use_ranker,
                              structure=structure)
    names = _names_pool()
    opt = torch.optim.AdamW(models.parameters(), lr=cfg.lr, weight_decay=cfg.weight_decay)
    steps = cfg.epochs * ((len(train) + cfg.batch_size - 1) // cfg.batch_size)
    sched = torch.optim.lr_scheduler.LambdaLR(
        opt, lambda s: max(0.05, 1.0 - s / max(steps, 1)))
    lengths = np.array([len(p.words) + 2 * len(_target(models, p.formula)) for p in train])
    val_rng = np.random.default_rng(cfg.seed + 99)
    val_batches = [_batch(val[i:i + 128], models, val_rng, names)
                   for i in range(0, len(val), 128)]
    rows, best, best_state = [], (float("inf"), 0), None
    start = time.perf_counter()
    bar = progress(range(cfg.epochs), desc="training translator", unit="epoch",
                   enabled=progress_bar, start_line=False)
    for epoch in bar:
        models.train()
        tot = [0.0, 0.0, 0]
        for chunk in _buckets(lengths, cfg.batch_size, rng):
            b = _batch([train[j] for j in chunk], models, rng, names, cfg.tag_unknown)
            seq, tag, _ = _losses(models, b, cfg.label_smoothing)
            opt.zero_grad()
            (seq + tag).backward()
            nn.utils.clip_grad_norm_(models.parameters(), 1.0)
            opt.step()
            sched.step()
            tot[0] += float(seq.detach())
            tot[1] += float(tag.detach())
            tot[2] += 1
        models.eval()
        with torch.no_grad():
            vals = [_losses(models, b, 0.0) for b in val_batches]
        v_seq = float(np.mean([float(v[0]) for v in vals]))
        v_tag = float(np.mean([float(v[1]) for v in vals]))
        v_acc = float(np.mean([float(v[2]) for v in vals]))
        rows.append({"epoch": epoch + 1, "train_seq_loss": tot[0] / tot[2],
                     "train_tag_loss": tot[1] / tot[2], "val_seq_loss": v_seq,
                     "val_tag_loss": v_tag, "val_token_acc": v_acc})
        if hasattr(bar, "set_postfix"):
            bar.set_postfix(loss=f"{tot[0] / tot[2]:.3f}", val=f"{v_seq:.3f}")
        _write_metrics(out, rows)
        if v_seq + v_tag < best[0]:
            best = (v_seq + v_tag, epoch + 1)
            best_state = {k: v.detach().clone() for k, v in models.state_dict().items()}
    if best_state is not None:
        models.load_state_dict(best_state)
    rank_summary = (_train_ranker(models, rank_train, val, cfg, rng, progress_bar)
                    if models.ranker is not None else {})
    train_time = time.perf_counter() - start
    save_weights(models, out / "model.safetensors")
    meta = {"src_vocab": src_vocab.to_list(), "tag_vocab": tag_vocab.to_list(),
            "placeholders": list(D.PLACEHOLDERS), "format": 1,
            "formulas": formulas, "ranker": models.ranker is not None}
    if models.structure is not None:
        meta["skeletons"] = list(models.structure.skeletons)
    atomic_write(out / "meta.json", json.dumps(meta) + "\n", error=CheckpointError)
    summary = {"train_time_s": train_time, "best_epoch": best[1],
               "val_token_acc": rows[best[1] - 1]["val_token_acc"] if rows else 0.0,
               "n_train": len(train), "n_val": len(val), "n_test": len(parts["test"]),
               **rank_summary}
    doc = {"kind": "translator", "train": cfg.to_dict(), "summary": summary}
    atomic_write(out / "config.json", json.dumps(doc, indent=2, sort_keys=True) + "\n",
                 error=CheckpointError)
    return summary


def _train_ranker(models: TranslatorModels, train: Sequence[D.LiftedPair],
                  val: Sequence[D.LiftedPair], cfg: TrainConfig, rng: np.random.Generator,
                  progress_bar: bool, *, embedder: Any = None,
                  words: Sequence[tuple[str, ...]] | None = None) -> dict[str, Any]:
    """Train the formula ranker on the frozen MiniLM's states of each training utterance
    (as written and ``ranker_variants - 1`` augmented copies); keep the epoch with the least
    validation loss. Returns its figures for the run summary. ``embedder`` (an
    :class:`~ltlkit.neural.data.embeddings.Embedder` or one like it) and ``words`` (the
    ``ranker_variants`` word lists of each training pair, in order) are for the k-fold
    benchmark, which reads each utterance once for all folds."""
    from ltlkit.neural.data.embeddings import Embedder

    assert models.ranker is not None
    start = time.perf_counter()
    if embedder is None:
        embedder = Embedder(clean=False, cache=False, progress=False)
    K = cfg.ranker_variants
    if words is None:
        words = [p.words if k == 0 else D.augment(p, rng) for p in train for k in range(K)]
    texts = [ranker_text(w) for w in words]
    states: list[np.ndarray] = []
    chunks = range(0, len(texts), 256)
    for i in progress(chunks, desc="reading utterances (MiniLM)", unit="chunk",
                      enabled=progress_bar, start_line=False):
        states += [s.astype(np.float16) for s in embedder.token_states(texts[i:i + 256])]
    n_props = [p.n_props for p in train]
    v_states = embedder.token_states([ranker_text(p.words) for p in val])
    v_n = [p.n_props for p in val]
    ranker = models.ranker
    if isinstance(ranker, StructuredRanker):
        assert models.structure is not None
        tokenize = embedder.model.tokenizer.tokenize
        st = models.structure
        pieces = [placeholder_pieces(w, tokenize) for w in words]
        cells = [st.targets(p.formula, p.group) for p in train]
        v_pieces = [placeholder_pieces(p.words, tokenize) for p in val]
        v_cells = [st.targets(p.formula, p.group) for p in val]

        def batch_loss(rows: Sequence[int], picks: Sequence[int]) -> torch.Tensor:
            x, pad = ranker_inputs([states[j] for j in picks])
            pc = pieces_tensor([pieces[j] for j in picks], x.shape[1])
            return structured_loss(ranker, st, x, pad, pc, [n_props[r] for r in rows],
                                   [cells[r] for r in rows])

        def val_figures() -> tuple[float, float]:
            x, pad = ranker_inputs(v_states)
            pc = pieces_tensor(v_pieces, x.shape[1])
            loss = float(structured_loss(ranker, st, x, pad, pc, v_n, v_cells))
            best = structured_predict(ranker, st, x, pad, pc, v_n, keep=1)
            hits = [bool(b) and _same(b[0][0], p.formula) for b, p in zip(best, val,
                                                                            strict=True)]
            return loss, float(np.mean(hits)) if hits else 0.0
    else:
        index = {f: i for i, f in enumerate(models.formulas)}
        y = torch.tensor([index[p.formula] for p in train], dtype=torch.long)
        v_y = torch.tensor([index.get(p.formula, -100) for p in val], dtype=torch.long)

        def batch_loss(rows: Sequence[int], picks: Sequence[int]) -> torch.Tensor:
            logp = models.ranker_logprobs([states[j] for j in picks],
                                          [n_props[r] for r in rows])
            return nn.functional.nll_loss(logp, y[list(rows)])

        def val_figures() -> tuple[float, float]:
            v_logp = models.ranker_logprobs(v_states, v_n)
            known = v_y >= 0
            if not known.any():
                return 0.0, 0.0
            return (float(nn.functional.nll_loss(v_logp[known], v_y[known])),
                    float((v_logp.argmax(-1) == v_y)[known].float().mean()))

    assert ranker is not None
    opt = torch.optim.AdamW(ranker.parameters(), lr=1e-3, weight_decay=cfg.weight_decay)
    best: tuple[float, int, float] = (float("inf"), 0, 0.0)
    best_state = None
    for epoch in progress(range(cfg.ranker_epochs), desc="training formula ranker",
                          unit="epoch", enabled=progress_bar, start_line=False):
        ranker.train()
        for chunk in np.array_split(rng.permutation(len(train)),
                                    max(1, len(train) // cfg.batch_size // 2)):
            rows = [int(j) for j in chunk]
            loss = batch_loss(rows, [r * K + int(rng.integers(K)) for r in rows])
            opt.zero_grad()
            loss.backward()
            opt.step()
        ranker.eval()
        with torch.no_grad():
            v_loss, v_acc = val_figures()
        if v_loss < best[0] or cfg.ranker_keep == "last" or cfg.ranker_fit_val:
            best = (v_loss, epoch + 1, v_acc)
            best_state = {k: v.detach().clone() for k, v in ranker.state_dict().items()}
    if best_state is not None:
        ranker.load_state_dict(best_state)
    return {"ranker_best_epoch": best[1], "ranker_val_loss": best[0],
            "ranker_val_acc": best[2], "ranker_time_s": time.perf_counter() - start}


def _same(formula: str, gold: str) -> bool:
    """Whether two lifted formula texts are equivalent (string, else Spot)."""
    from ltlkit.formula import parse

    return formula == gold or str(parse(formula)) == str(parse(gold)) or parse(
        formula).equivalent(gold, semantics="infinite")


def _write_metrics(out: Path, rows: list[dict[str, Any]]) -> None:
    """``metrics.csv`` so far (rewritten after every epoch)."""
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=list(rows[0]) if rows else ["epoch"])
    writer.writeheader()
    writer.writerows(rows)
    atomic_write(out / "metrics.csv", buf.getvalue(), error=CheckpointError)


def load_run(run: str | Path) -> tuple[TranslatorModels, TrainConfig]:
    """The models of a translator run folder (eval mode) and its training config."""
    from safetensors import SafetensorError
    from safetensors.torch import load_file

    from ltlkit import _io

    run = Path(run)
    try:
        doc = _io.loads_json(_io.read_text(run / "config.json", CheckpointError),
                             CheckpointError)
        meta = _io.loads_json(_io.read_text(run / "meta.json", CheckpointError),
                              CheckpointError)
    except CheckpointError as exc:
        raise CheckpointError(f"{run}: not a translator run ({exc})") from None
    if not isinstance(doc, dict) or doc.get("kind") != "translator":
        raise CheckpointError(f"{run}/config.json: not a translator run (kind "
                              f"{doc.get('kind') if isinstance(doc, dict) else None!r})")
    try:
        cfg = TrainConfig.from_dict(doc["train"])
        formulas = meta.get("formulas")
        if formulas is None:  # a run from before the inventory was saved: rebuild it
            formulas = _formulas(training_pairs(cfg))
        if not isinstance(formulas, list) or not all(isinstance(f, str) for f in formulas):
            raise CheckpointError(f"{run}/meta.json: 'formulas' must be a list of strings")
        structure = None
        if cfg.model.rank_structured and meta.get("ranker"):
            skeletons = meta.get("skeletons")
            if not isinstance(skeletons, list) or not all(isinstance(s, str)
                                                          for s in skeletons):
                raise CheckpointError(f"{run}/meta.json: a structured ranker's 'skeletons' "
                                      "must be a list of strings")
            structure = StructuredTargets(skeletons)
        models = TranslatorModels(Vocab(meta["src_vocab"]), Vocab(meta["tag_vocab"]),
                                  cfg.model, formulas, ranker=bool(meta.get("ranker")),
                                  structure=structure)
    except (KeyError, TypeError, ConfigError, FormulaError, FormulaSyntaxError) as exc:
        raise CheckpointError(f"{run}: malformed translator run ({exc})") from None
    try:
        state = load_file(str(run / "model.safetensors"))
        models.load_state_dict(state)
    except (FileNotFoundError, SafetensorError, OSError, RuntimeError) as exc:
        raise CheckpointError(f"{run}/model.safetensors: cannot load weights ({exc})") from None
    models.eval()
    return models, cfg


def train_default(*, progress_bar: bool = True) -> Path:
    """Train the default translator once into :func:`default_translator_dir` (the small
    :data:`FAST` configuration: about a minute or two on two cores) and return its folder."""
    run = default_translator_dir()
    if (run / "model.safetensors").is_file() and (run / "config.json").is_file():
        return run
    log.warning("training the default translator once into %s (about a minute or two)", run)
    cfg = TrainConfig(**FAST)  # type: ignore[arg-type]
    tmp = run.with_name(run.name + f".tmp{os.getpid()}")
    train_translator(tmp, cfg, progress_bar=progress_bar)
    run.parent.mkdir(parents=True, exist_ok=True)
    try:
        os.replace(tmp, run)
    except OSError:  # another process finished first: keep its run
        import shutil

        shutil.rmtree(tmp, ignore_errors=True)
    return run
