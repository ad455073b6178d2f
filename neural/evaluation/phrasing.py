"""The held-out phrasing suite: every held-out phrasing of every task, said by unseen speakers.

The kitchen test split holds only the held-out phrasings its few test speakers happened to draw
(a few dozen utterances), too few to tell 93% from 97%. :func:`heldout_suite` renders *each*
held-out phrasing of the 28 tasks (``Task.heldout``, never used in training nor varied)
``renderings`` times in the styles of fresh synthetic speakers (fillers, the robot's name,
repetitions, polite forms), with a gesture toward the task's object as often as in the dataset.
:func:`suite_report` translates them with a trained instruction → LTL model through the grammar
constraint and scores semantic accuracy by Spot equivalence, with the gestures and speech only.
"""
from __future__ import annotations

from collections import defaultdict
from collections.abc import Sequence
from dataclasses import replace
from typing import Any

import numpy as np

from ltlkit.errors import ConfigError

__all__ = ["heldout_suite", "suite_report", "translate_samples"]


def _target(workspace: Any, name: str) -> np.ndarray:
    """The centre of region ``name`` (what a pointing gesture aims at)."""
    r = workspace.region(name)
    if getattr(r, "center", None) is not None:
        return np.asarray(r.center, dtype=float)
    if getattr(r, "vertices", None) is not None:
        return np.asarray(r.vertices, dtype=float).mean(0)
    return (np.asarray(r.lo, dtype=float) + np.asarray(r.hi, dtype=float)) / 2


def heldout_suite(renderings: int = 2, seed: int = 0, *, p_gesture: float = 0.8,
                  workspace: Any = "kitchen") -> list[Any]:
    """Samples (no trajectory, no speech yet) of every held-out phrasing, ``renderings`` each.

    Deterministic from ``seed``; each rendering has its own random speaker style. ``uid`` is
    ``"suite:<task>:<phrasing index>:<rendering>"``.
    """
    from ltlkit.neural.data.gestures import synth_gesture
    from ltlkit.neural.data.phrasing import SpeakerStyle, speak
    from ltlkit.neural.data.sample import Sample
    from ltlkit.neural.data.tasks import TASKS
    from ltlkit.workspace import Workspace

    if isinstance(renderings, bool) or not isinstance(renderings, int) or renderings < 1:
        raise ConfigError(f"renderings must be an integer >= 1, got {renderings!r}")
    if not 0 <= p_gesture <= 1:
        raise ConfigError(f"p_gesture must be in [0, 1], got {p_gesture!r}")
    ws = Workspace.resolve(workspace)
    rng = np.random.default_rng([seed, 9])
    out = []
    for t in TASKS:
        target = _target(ws, t.object)
        for j, phrase in enumerate(t.heldout):
            for k in range(renderings):
                style = SpeakerStyle.sample(rng)
                gesture = synth_gesture(target, rng) if rng.random() < p_gesture \
                    else None
                out.append(Sample(instruction=speak(phrase, rng, style), task=t.label,
                                  action=t.action, object=t.object, formula=t.formula,
                                  gesture=gesture, participant=f"suite{k}",
                                  session=f"suite{k}-{t.label}", uid=f"suite:{t.label}:{j}:{k}"))
    return out


def translate_samples(model: Any, tokenizer: Any, samples: Sequence[Any], *, embedder: Any,
                      batch_size: int = 64) -> list[str]:
    """Formula texts decoded (grammar-constrained) for ``samples``, embedding their speech."""
    from ltlkit.neural.data.loaders import SampleDataset, collate
    from ltlkit.neural.data.preprocess import TrajectoryScaler
    from ltlkit.neural.models.ltl_decoder import decode_ltl

    emb = embedder.encode([s.instruction for s in samples])  # (N, E)
    items = [replace(s, speech=e) for s, e in zip(samples, emb, strict=False)]
    ds = SampleDataset(items, tokenizer=tokenizer, scaler=TrajectoryScaler((0.0, 0.0), (1.0, 1.0)),
                       speech_dim=int(emb.shape[1]))
    out: list[str] = []
    for i in range(0, len(ds), batch_size):
        batch = collate([ds[j] for j in range(i, min(i + batch_size, len(ds)))],
                        pad_id=tokenizer.pad_id)
        out += [str(tokenizer.decode(ids)) for ids in decode_ltl(model, batch, tokenizer)]
    return out


def suite_report(model: Any, tokenizer: Any, *, embedder: Any = None, renderings: int = 2,
                 seed: int = 0) -> dict[str, Any]:
    """Semantic accuracy of ``model`` on :func:`heldout_suite`, with gestures and speech only.

    Keys: ``n_suite``, ``semantic_accuracy_suite``, ``semantic_accuracy_suite_speech``,
    ``validity_suite`` (both passes) and ``suite`` (per-task accuracy and the errors).
    """
    from ltlkit.neural.data.embeddings import Embedder
    from ltlkit.neural.evaluation.metrics import semantic_accuracy, validity

    embedder = embedder if embedder is not None else Embedder(progress=False)
    samples = heldout_suite(renderings, seed)
    ref = [s.formula for s in samples]
    with_gesture = translate_samples(model, tokenizer, samples, embedder=embedder)
    speech_only = translate_samples(model, tokenizer, [replace(s, gesture=None) for s in samples],
                                    embedder=embedder)
    right = [bool(_equivalent(p, r)) for p, r in zip(with_gesture, ref, strict=False)]
    per_task: dict[str, list[int]] = defaultdict(lambda: [0, 0])
    for s, ok in zip(samples, right, strict=False):
        per_task[s.task][0] += ok
        per_task[s.task][1] += 1
    errors = [{"instruction": s.instruction, "task": s.task, "reference": str(s.formula),
               "predicted": p, "gesture": s.gesture is not None}
              for s, p, ok in zip(samples, with_gesture, right, strict=False) if not ok]
    return {"n_suite": len(samples),
            "semantic_accuracy_suite": float(np.mean(right)),
            "semantic_accuracy_suite_speech": semantic_accuracy(speech_only, ref)[
                "semantic_accuracy"],
            "validity_suite": validity(with_gesture + speech_only),
            "suite": {"renderings": renderings, "seed": seed,
                      "per_task": {k: round(c / n, 4) for k, (c, n) in per_task.items()},
                      "errors": errors}}


def _equivalent(pred: str, ref: Any) -> bool:
    from ltlkit.errors import LtlkitError
    from ltlkit.formula import parse

    try:
        return bool(parse(pred).equivalent(ref))
    except LtlkitError:
        return False
