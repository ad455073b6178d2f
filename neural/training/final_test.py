"""The benchmark part of a run's final test: the test split scored once, at the end of a run.

:func:`benchmark` adds to ``test.json`` (key ``benchmark``) the rows of one table on the run's
test episodes (:mod:`ltlkit.neural.evaluation.benchmark` says what each column means):

- trajectory runs (``staged``, ``gan``): the model's row (the generator with K samples per
  episode, mean and best-of-K), one ``ablation:no-<modality>`` row per modality it reads,
  removed at test time (``drop_modalities``: vision = the scene image, gesture, speech, the
  observed history, and the pathway's own LTL tokens or symbolic intent), and the baselines and
  the planner reference (their choices made on val);
- instruction → LTL runs: semantic accuracy overall and on referential utterances, with every
  modality and speech only, with the template re-ranking and without it (greedy).

Ablation rows use ``ablation_samples`` samples per episode (their mean errors estimate the same
expectation as the model row's mean; their best-of-K is not comparable and is left out).
"""
from __future__ import annotations

import dataclasses
import logging
from collections.abc import Collection, Sequence
from typing import Any

import numpy as np

from ltlkit.errors import LtlkitError
from ltlkit.neural.evaluation.benchmark import baseline_rows, episodes_id, score

__all__ = ["ABLATIONS", "ABLATION_SAMPLES", "benchmark", "ltl_rows", "trajectory_rows"]

log = logging.getLogger(__name__)

# row name -> the modality removed (drop_modalities names); "vision" is the scene image
ABLATIONS = {"ablation:no-vision": "scene", "ablation:no-gesture": "gesture",
             "ablation:no-speech": "speech", "ablation:no-history": "history",
             "ablation:no-ltl": "ltl", "ablation:no-intent": "intent"}
ABLATION_SAMPLES = 2  # generator samples per episode in an ablation row (decoding is costly)


def _droppable(pathway: Any) -> list[str]:
    """The modalities the pathway's model reads: its own (LTL tokens or intent), its context."""
    model = getattr(pathway.model, "generator", pathway.model)  # the GAN's generator
    own = "ltl" if "ltl" in model.modality_names else "intent"
    return [own, *pathway.cfg.modalities]


def trajectory_rows(kind: str, pathway: Any, samples: Sequence[Any], *, bounds: dict[str, Any],
                    n_samples: int, full: np.ndarray | None = None,
                    ablation_samples: int = ABLATION_SAMPLES,
                    ablations: Collection[str] | None = None) -> list[dict[str, Any]]:
    """The model's row and its ablation rows on the test ``samples`` (loader order).

    ``full`` (K, N, T, 2): the model's test predictions when already made; ``ablations``:
    the modalities to remove (default every one the model reads).
    """
    if full is None:
        full = pathway.predict("test", n_samples)[0]
    k = int(full.shape[0])
    note = ("staged decoder given the gold formula's tokens" if kind == "staged" else
            f"generator: mean over {k} samples per episode; *_best = best of {k}")
    rows = [score(kind, full, samples, bounds=bounds, pathway=kind, dropped=[], note=note)]
    drop = _droppable(pathway) if ablations is None else list(ablations)
    reps = 1 if kind == "staged" else ablation_samples
    for name, modality in ABLATIONS.items():
        if modality not in drop:
            continue
        pred = pathway.predict("test", reps, (modality,))[0]  # (K, N, T, 2)
        row = score(name, pred, samples, bounds=bounds, smooth=False, pathway=kind,
                    dropped=[modality])
        if reps > 1:
            row["ade_best"] = row["fde_best"] = None
        rows.append(row)
    return rows


def _texts(tokenizer: Any, ids: list[list[int]]) -> list[str]:
    out = []
    for row in ids:
        try:
            out.append(str(tokenizer.decode(row)))
        except LtlkitError:
            out.append(" ".join(map(str, row)))
    return out


def ltl_rows(pathway: Any, samples: Sequence[Any]) -> list[dict[str, Any]]:
    """Instruction → LTL on the test ``samples``: every modality vs speech only, with the
    configured decoding (re-ranking) and, when it re-ranks, greedy decoding too."""
    from ltlkit.neural.evaluation.metrics import semantic_accuracy, validity

    model = pathway.model
    cfg = model.cfg
    refs = [s.formula for s in samples]
    kinds = {k: [i for i, s in enumerate(samples) if s.referential == k]
             for k in ("deictic", "scene", "session")}
    referential = sorted(i for idx in kinds.values() for i in idx)
    speech_only = [m for m in cfg.modalities if m != "speech"]
    decodes = [cfg.decode] + (["greedy"] if cfg.decode == "rerank" else [])
    rows = []
    try:
        for decode in decodes:
            model.cfg = dataclasses.replace(cfg, decode=decode)
            for drop, label in (([], "ltl"), (speech_only, "ltl:speech-only")):
                name = label if decode == cfg.decode else f"{label}:{decode}"
                texts = _texts(pathway.tokenizer, pathway.predict("test", drop)[0])

                def acc(idx: list[int], texts: list[str] = texts) -> float | None:
                    if not idx:
                        return None
                    return semantic_accuracy([texts[i] for i in idx],
                                             [refs[i] for i in idx])["semantic_accuracy"]

                rows.append({"name": name, "pathway": "ltl", "split": "test", "n": len(texts),
                             "decode": decode, "dropped": sorted(drop),
                             "semantic": acc(list(range(len(texts)))),
                             "semantic_referential": acc(referential),
                             "n_referential": len(referential),
                             "semantic_by_kind": {k: acc(v) for k, v in kinds.items() if v},
                             "validity": validity(texts)})
    finally:
        model.cfg = cfg
    return rows


def benchmark(kind: str, pathway: Any, data: Any, *, bounds: dict[str, Any], n_samples: int,
              full: np.ndarray | None = None, gen: Any = None,
              ablation_samples: int = ABLATION_SAMPLES) -> dict[str, Any]:
    """``{"episodes", "split", "rows"}`` of a run (see the module docstring); ``gen`` (a
    :class:`~ltlkit.neural.data.demonstrations.DemoGenerator` with the run's plan cache) adds
    the planner reference."""
    test = data.samples["test"]
    out: dict[str, Any] = {"episodes": episodes_id(test), "split": "test", "n": len(test)}
    if kind == "ltl":
        out["rows"] = ltl_rows(pathway, test)
        return out
    steps = int(pathway.cfg.horizon)
    rows = trajectory_rows(kind, pathway, test, bounds=bounds, n_samples=n_samples, full=full,
                           ablation_samples=ablation_samples)
    rows += baseline_rows(data.samples["train"], data.samples["val"], test, steps=steps,
                          bounds=bounds, gen=gen, workspace=data.workspace)
    out["rows"] = rows
    return out
