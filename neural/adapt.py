"""Adapted sentence embeddings: the bundled MiniLM fine-tuned contrastively on kitchen phrasings.

:func:`adapt_embedder` fine-tunes the bundled all-MiniLM-L6-v2 with sentence-transformers'
:class:`~sentence_transformers.losses.MultipleNegativesRankingLoss` on pairs drawn from the
kitchen phrasing library's **training** phrasings only (``Task.paraphrases``, said by synthetic
speakers through :func:`~ltlkit.neural.data.phrasing.render` with ``split="train"``; never the
held-out or referential phrasings, never real NatSGLD speech): each pair is an utterance and
either its task's description or another training phrasing of the same task. Each batch holds
one pair per task, so the in-batch negatives are always other tasks. Training runs on the CPU
in ``threads`` threads, deterministic from ``seed`` (weights, dropout, pairs and their order).

The run folder holds the model as sentence-transformers saves it with **safetensors** weights
(``model.safetensors``, JSON configs, the tokenizer) and ``adapt.json`` (seed, steps, losses,
base model, timings). It is written in a temporary folder and moved in place when complete.
:func:`load_embedder` opens a run safely: it refuses a folder without ``adapt.json`` and
``model.safetensors`` or with any pickle-capable weight file (``*.bin``, ``*.pt``, ``*.pth``,
``*.pkl``, ``*.pickle``, ``*.ckpt``), and returns an
:class:`~ltlkit.neural.data.embeddings.Embedder` whose disk cache is keyed by the weights' hash.
"""
from __future__ import annotations

import hashlib
import json
import logging
import os
import shutil
import tempfile
import time
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from ltlkit._progress import progress as progress_bar
from ltlkit.errors import ConfigError, DataError, MissingDependencyError
from ltlkit.neural.data.tasks import TASKS

if TYPE_CHECKING:  # pragma: no cover
    from ltlkit.neural.data.embeddings import Embedder

__all__ = ["ADAPT_FILE", "AdaptConfig", "adapt_embedder", "adaptation_pairs", "load_embedder"]

log = logging.getLogger(__name__)

ADAPT_FILE = "adapt.json"
WEIGHTS = "model.safetensors"
_PICKLE_SUFFIXES = (".bin", ".pt", ".pth", ".pkl", ".pickle", ".ckpt")


@dataclass(frozen=True)
class AdaptConfig:
    """Options of :func:`adapt_embedder`."""

    steps: int = 120  # optimiser steps, one batch of one pair per task each
    lr: float = 2e-5
    scale: float = 20.0  # MultipleNegativesRankingLoss similarity scale
    p_description: float = 0.5  # share of pairs whose positive is the task description
    warmup: int = 10  # linear warm-up steps
    seed: int = 0
    threads: int = 1  # torch CPU threads (the machine is shared)

    def __post_init__(self) -> None:
        if isinstance(self.steps, bool) or not isinstance(self.steps, int) or self.steps < 1:
            raise ConfigError(f"AdaptConfig.steps must be an integer >= 1, got {self.steps!r}")
        if not self.lr > 0 or not self.scale > 0 or not 0 <= self.p_description <= 1:
            raise ConfigError("AdaptConfig: lr > 0, scale > 0 and 0 <= p_description <= 1")
        if self.warmup < 0 or self.threads < 1:
            raise ConfigError("AdaptConfig: warmup >= 0 and threads >= 1 needed")


def adaptation_pairs(steps: int, seed: int = 0, *, p_description: float = 0.5
                     ) -> list[list[tuple[str, str]]]:
    """``steps`` batches, each ``[(anchor, positive)]`` with one pair per task (storyline
    order shuffled per batch), from the training phrasings only; deterministic from ``seed``."""
    from ltlkit.neural.data.phrasing import SpeakerStyle, render

    rng = np.random.default_rng([seed, 19])
    styles = [SpeakerStyle.sample(rng) for _ in range(12)]
    batches = []
    for _ in range(steps):
        batch = []
        for t in (TASKS[i] for i in rng.permutation(len(TASKS))):
            style = styles[int(rng.integers(len(styles)))]
            anchor = render(t, rng, style, split="train")
            if rng.random() < p_description:
                positive = t.description
            else:
                positive = str(rng.choice(t.paraphrases))
            batch.append((anchor, positive))
        batches.append(batch)
    return batches


def adapt_embedder(out: str | Path, config: AdaptConfig | None = None, *,
                   base: str | Path | None = None, progress: bool = True) -> dict[str, Any]:
    """Fine-tune ``base`` (default: the bundled MiniLM) into the run folder ``out`` (see the
    module docstring); returns what ``adapt.json`` records."""
    cfg = config or AdaptConfig()
    os.environ.setdefault("HF_HUB_OFFLINE", "1")
    os.environ.setdefault("TRANSFORMERS_OFFLINE", "1")
    try:
        import torch
        from sentence_transformers import SentenceTransformer
        try:  # sentence-transformers >= 5.2
            from sentence_transformers.sentence_transformer.losses import (
                MultipleNegativesRankingLoss,
            )
        except ImportError:
            from sentence_transformers.losses import (  # type: ignore[no-redef]
                MultipleNegativesRankingLoss,
            )
    except ImportError as exc:
        raise MissingDependencyError("sentence-transformers", "neural") from exc
    from ltlkit.neural.data.embeddings import default_model_path
    from ltlkit.neural.data.phrasing import clean_utterance

    out = Path(out)
    if out.exists() and not (out.is_dir() and (out / ADAPT_FILE).is_file()):
        raise ConfigError(f"{out}: exists and is not an adapted-embedder run folder; "
                          f"refusing to replace it")
    base_path = str(base) if base is not None else str(default_model_path())
    t0 = time.perf_counter()
    threads = torch.get_num_threads()
    torch.set_num_threads(cfg.threads)
    try:
        torch.manual_seed(cfg.seed)
        model = SentenceTransformer(base_path, device="cpu")
        loss_fn = MultipleNegativesRankingLoss(model, scale=cfg.scale)
        batches = adaptation_pairs(cfg.steps, cfg.seed, p_description=cfg.p_description)
        params = [p for p in model.parameters() if p.requires_grad]
        opt = torch.optim.AdamW(params, lr=cfg.lr)
        sched = torch.optim.lr_scheduler.LambdaLR(
            opt, lambda i: min(1.0, (i + 1) / (cfg.warmup + 1)))
        model.train()
        losses = []
        for batch in progress_bar(batches, desc="adapting MiniLM", unit="step",
                                  enabled=progress):
            # the Embedder embeds cleaned utterances: train on what it will see
            anchors = [clean_utterance(a) for a, _ in batch]
            positives = [clean_utterance(p) for _, p in batch]
            prep = getattr(model, "preprocess", None) or model.tokenize
            features = [prep(anchors), prep(positives)]
            loss = loss_fn(features, None)
            opt.zero_grad()
            loss.backward()
            torch.nn.utils.clip_grad_norm_(params, 1.0)
            opt.step()
            sched.step()
            losses.append(float(loss.detach()))
        model.eval()
        train_s = time.perf_counter() - t0
        record: dict[str, Any] = {
            "format": "ltlkit-adapted-embedder", "version": 1, "base": base_path,
            "config": asdict(cfg), "pairs": cfg.steps * len(TASKS),
            "loss_first": losses[0], "loss_last": float(np.mean(losses[-10:])),
            "losses": [round(v, 5) for v in losses], "train_seconds": round(train_s, 2),
            "data": "kitchen training phrasings and task descriptions (no held-out, "
                    "referential or real NatSGLD speech)"}
        out.parent.mkdir(parents=True, exist_ok=True)
        tmp = Path(tempfile.mkdtemp(prefix=f".{out.name}.", dir=out.parent))
        try:
            model.save(str(tmp), safe_serialization=True)
            record["weights_sha256"] = _sha256(tmp / WEIGHTS)
            (tmp / ADAPT_FILE).write_text(json.dumps(record, indent=2, sort_keys=True) + "\n")
            _check_run(tmp)
            _replace_dir(tmp, out)
        except BaseException:
            shutil.rmtree(tmp, ignore_errors=True)
            raise
    finally:
        torch.set_num_threads(threads)
    log.info("adapted MiniLM into %s in %.1f s (loss %.3f -> %.3f)", out, train_s,
             record["loss_first"], record["loss_last"])
    return record


def _replace_dir(new: Path, out: Path) -> None:
    """Move the finished folder ``new`` to ``out`` (an earlier run there is replaced)."""
    old = None
    if out.exists():
        old = out.with_name(f".{out.name}.old-{os.getpid()}")
        os.replace(out, old)
    os.replace(new, out)
    if old is not None:
        shutil.rmtree(old, ignore_errors=True)


def _sha256(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for chunk in iter(lambda: fh.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def _check_run(run: Path) -> dict[str, Any]:
    """``adapt.json`` of a run folder that is safe to load, else :class:`DataError`."""
    if not run.is_dir():
        raise DataError(f"{run}: adapted-embedder run folder not found")
    meta_path = run / ADAPT_FILE
    if not meta_path.is_file():
        raise DataError(f"{run}: not an adapted-embedder run ({ADAPT_FILE} missing)")
    unsafe = sorted(str(p.relative_to(run)) for p in run.rglob("*")
                    if p.suffix.lower() in _PICKLE_SUFFIXES)
    if unsafe:
        raise DataError(f"{run}: refusing to load pickle-capable weight files {unsafe}; "
                        f"a run holds safetensors weights only")
    if not (run / WEIGHTS).is_file():
        raise DataError(f"{run}: {WEIGHTS} missing")
    from ltlkit import _io

    try:
        meta = _io.loads_json(meta_path.read_text(encoding="utf-8"), DataError)
    except (OSError, UnicodeDecodeError) as exc:
        raise DataError(f"{meta_path}: cannot read: {exc}") from exc
    except DataError as exc:
        raise DataError(f"{meta_path}: not valid JSON ({exc})") from None
    if not isinstance(meta, dict) or meta.get("format") != "ltlkit-adapted-embedder":
        raise DataError(f"{meta_path}: field format: expected 'ltlkit-adapted-embedder'")
    return meta


def load_embedder(run: str | Path, *, cache: bool = True, progress: bool = False) -> Embedder:
    """An :class:`~ltlkit.neural.data.embeddings.Embedder` on an adapted run folder, checked
    by safety rules (module docstring); its embedding cache is keyed by the weights' hash,
    which must match ``adapt.json`` (field ``weights_sha256``)."""
    from ltlkit.neural.data.embeddings import Embedder, default_cache_dir

    run = Path(run)
    meta = _check_run(run)
    digest = _sha256(run / WEIGHTS)
    if meta.get("weights_sha256") != digest:
        raise DataError(f"{run / ADAPT_FILE}: field weights_sha256 does not match "
                        f"{WEIGHTS} (the weights changed after the run was saved)")
    cache_dir = default_cache_dir() / f"adapted-{digest[:16]}"
    return Embedder(run.resolve(), cache_dir=cache_dir, cache=cache, progress=progress)
