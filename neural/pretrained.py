"""Trained models as plain Python objects, for ``ltlkit.generate`` and the demo.

- :func:`load_generator` (a ``gan`` or ``staged`` run) → :class:`TrajectorySampler` with
  ``.sample(task_or_intent, speech_embedding, start, n_samples) -> (n, 50, 2)`` absolute
  normalized coordinates;
- :func:`load_ltl_model` (an ``ltl`` run) → :class:`LTLTranslator` with
  ``.translate(texts) -> list[Formula]`` (grammar-constrained, so every output is valid);
- :func:`default_run_dir` (``$LTLKIT_CACHE/runs`` or ``~/.cache/ltlkit/runs``) and
  :func:`train_default`, which trains a default (or ``fast``) run there once.
"""
from __future__ import annotations

import logging
import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from ltlkit.errors import CheckpointError, ConfigError, DataError

__all__ = [
    "LTLTranslator",
    "TrajectorySampler",
    "default_run_dir",
    "load_generator",
    "load_ltl_model",
    "train_default",
]

log = logging.getLogger(__name__)


def default_run_dir() -> Path:
    """``$LTLKIT_CACHE/runs`` (or ``~/.cache/ltlkit/runs``): where default runs are kept."""
    base = os.environ.get("LTLKIT_CACHE") or Path.home() / ".cache" / "ltlkit"
    return Path(base) / "runs"


def _load(run_dir: str | Path, kinds: tuple[str, ...]) -> tuple[Any, Any, dict[str, Any]]:
    from ltlkit.neural.training.experiment import build_model, load_weights, read_run

    run = Path(run_dir)
    cfg, meta = read_run(run)
    if cfg.kind not in kinds:
        raise CheckpointError(f"{run} is a {cfg.kind!r} run; expected {' or '.join(kinds)}")
    model = build_model(cfg.kind, cfg.model, meta)
    load_weights(model, run / "model.safetensors")
    model.eval()
    return cfg, model, meta


def _resolve_task(task_or_intent: Any) -> Any:
    """A :class:`~ltlkit.neural.data.tasks.Task` from a label, a Task or an Intent (``.task``)."""
    from ltlkit.neural.data.tasks import Task, task

    if isinstance(task_or_intent, Task):
        return task_or_intent
    label = getattr(task_or_intent, "task", task_or_intent)
    if isinstance(label, Task):
        return label
    if not isinstance(label, str):
        raise DataError(f"expected a task label, Task or Intent, got {type(task_or_intent)}")
    return task(label)


class TrajectorySampler:
    """A trained trajectory generator (adversarial or staged) in workspace coordinates."""

    def __init__(self, run_dir: str | Path) -> None:
        from ltlkit.neural.data.preprocess import TrajectoryScaler

        self.run_dir = Path(run_dir)
        self.config, self.model, self.meta = _load(self.run_dir, ("gan", "staged"))
        self.kind = self.config.kind
        self.scaler = TrajectoryScaler.load(self.run_dir / "scaler.json")
        self._tokenizer: Any = None

    def __repr__(self) -> str:
        return f"TrajectorySampler({str(self.run_dir)!r}, kind={self.kind!r})"

    def _batch(self, t: Any, speech: np.ndarray | None, start: np.ndarray, b: int,
               workspace: Any = None, formula: Any = None) -> dict[str, Any]:
        import torch

        dim = int(self.meta["speech_dim"])
        if speech is not None and np.asarray(speech).shape != (dim,):
            raise DataError(f"speech embedding must have shape ({dim},), "
                            f"got {np.asarray(speech).shape}")
        emb = np.zeros(dim, np.float32) if speech is None else np.asarray(speech, np.float32)
        batch = {"speech": torch.from_numpy(emb).expand(b, dim),
                 "has_speech": torch.full((b,), speech is not None),
                 "start": torch.tensor(start, dtype=torch.float32).expand(b, 2),
                 "task_id": torch.full((b,), self.meta["tasks"].index(t.label)),
                 "action_id": torch.full((b,), self.meta["actions"].index(t.action)),
                 "object_id": torch.full((b,), self.meta["objects"].index(t.object))}
        if self.kind == "staged":
            if self._tokenizer is None:
                from ltlkit.grammar.tokenizer import LTLTokenizer

                self._tokenizer = LTLTokenizer(tuple(self.meta["aps"]))
            ids = torch.tensor(list(self._tokenizer.encode(t.formula)), dtype=torch.long)
            batch["ltl_ids"] = ids.expand(b, -1)
        if getattr(self.config.model, "grounding", False):
            # the formula's regions in this layout, built as the data loader builds them
            from ltlkit.neural.data.grounding import grounding_features

            if workspace is None:
                from ltlkit.workspace import Workspace

                workspace = Workspace.kitchen()  # what a training sample without one used
            feats, slots, mask = grounding_features(
                formula if formula is not None else t.formula, workspace, start)
            batch["ground"] = torch.from_numpy(feats).expand(b, -1, -1)
            batch["ground_slot"] = torch.from_numpy(slots).expand(b, -1)
            batch["ground_mask"] = torch.from_numpy(mask).expand(b, -1)
        return batch

    def sample(self, task_or_intent: Any, speech_embedding: np.ndarray | None,
               start: Sequence[float], n_samples: int = 1, *, seed: int | None = None,
               workspace: Any = None, formula: Any = None) -> np.ndarray:
        """``n_samples`` trajectories (n, 50, 2) in absolute normalized coordinates.

        ``task_or_intent``: a NatSGLD task label, a ``Task`` or an ``Intent``;
        ``speech_embedding`` (E,) or None (the speech modality is then masked); ``start`` (2,);
        ``workspace``: the layout to generate in, shown to the model as its top-down scene
        (:func:`~ltlkit.neural.data.scenes.render_scene`; None: the scene is masked) and,
        for a model with ``grounding``, its regions of ``formula``'s propositions (default the
        task's formula; None workspace: the embedded kitchen, as in training).
        A staged model is deterministic: its samples are identical copies.
        """
        import torch

        if isinstance(n_samples, bool) or not isinstance(n_samples, int) or n_samples < 1:
            raise ConfigError(f"n_samples must be an integer >= 1, got {n_samples!r}")
        start_arr = np.asarray(start, dtype=float).reshape(-1)
        if start_arr.shape != (2,) or not np.isfinite(start_arr).all():
            raise DataError(f"start must be a finite 2-D point, got {start!r}")
        t = _resolve_task(task_or_intent)
        gen = torch.Generator().manual_seed(seed) if seed is not None else None
        batch = self._batch(t, speech_embedding, start_arr, 1, workspace, formula)
        if workspace is not None and getattr(workspace, "dim", 0) == 2:
            from ltlkit.neural.data.loaders import scene_pixels
            from ltlkit.neural.data.scenes import render_scene

            pixels = scene_pixels(render_scene(workspace))  # (3, 64, 64) uint8, as in training
            batch["scene"] = torch.from_numpy(pixels).float()[None] / 255.0
            batch["has_scene"] = torch.ones(1, dtype=torch.bool)
        with torch.no_grad():
            if self.kind == "gan":
                disp = self.model.sample(batch, n_samples, generator=gen)[:, 0]  # (n, T, 2)
            else:
                disp = self.model.generate(batch)
                disp = disp.expand(n_samples, -1, -1)  # (n, T, 2)
        from ltlkit.neural.training.pathways import to_absolute

        return to_absolute(self.scaler, disp.numpy(), start_arr[None])  # (n, T, 2)


    def discriminator_score(self, task_or_intent: Any, speech_embedding: np.ndarray | None,
                            points: np.ndarray) -> np.ndarray | None:
        """The adversarial model's discriminator on trajectories ``(n, T, 2)`` (absolute,
        T = the model's horizon), as the probability ``(n,)`` that each is a real
        demonstration of the task from its start; None for a staged model (no
        discriminator)."""
        import torch

        if self.kind != "gan":
            return None
        from ltlkit.neural.data.preprocess import displacements

        pts = np.asarray(points, dtype=float)
        if pts.ndim != 3 or pts.shape[2] != 2:
            raise DataError(f"points must be (n, T, 2), got {pts.shape}")
        t = _resolve_task(task_or_intent)
        scaled = torch.from_numpy(self.scaler.transform(displacements(pts)))  # (n, T, 2)
        out = []
        with torch.no_grad():
            for row, start in zip(scaled, pts[:, 0], strict=True):
                batch = self._batch(t, speech_embedding, start, 1)
                out.append(float(torch.sigmoid(self.model.discriminator(row[None], batch))[0]))
        return np.asarray(out)


class LTLTranslator:
    """A trained instruction → LTL model with grammar-constrained decoding."""

    def __init__(self, run_dir: str | Path, *, embedder: Any = None) -> None:
        self.run_dir = Path(run_dir)
        self.config, self.model, self.meta = _load(self.run_dir, ("ltl",))
        from ltlkit.grammar.tokenizer import LTLTokenizer

        self.tokenizer = LTLTokenizer(tuple(self.meta["aps"]))
        self._embedder = embedder

    def __repr__(self) -> str:
        return f"LTLTranslator({str(self.run_dir)!r})"

    @property
    def embedder(self) -> Any:
        if self._embedder is None:
            from ltlkit.neural.data.embeddings import Embedder

            self._embedder = Embedder(progress=False)
        return self._embedder

    def translate_samples(self, samples: Sequence[Any], batch_size: int = 64) -> list[Any]:
        """Formulas for samples (their speech and gesture, embedding speech where missing)."""
        from dataclasses import replace

        from ltlkit.neural.data.loaders import SampleDataset, collate
        from ltlkit.neural.models.ltl_decoder import decode_ltl

        need = [i for i, s in enumerate(samples) if s.speech is None]
        if need:
            emb = self.embedder.encode([samples[i].instruction for i in need])
            samples = list(samples)
            for i, e in zip(need, emb, strict=False):
                samples[i] = replace(samples[i], speech=e)
        from ltlkit.neural.data.preprocess import TrajectoryScaler

        ds = SampleDataset(samples, tokenizer=self.tokenizer, scaler=TrajectoryScaler(
            (0.0, 0.0), (1.0, 1.0)), speech_dim=int(self.meta["speech_dim"]))
        out = []
        for i in range(0, len(ds), batch_size):
            batch = collate([ds[j] for j in range(i, min(i + batch_size, len(ds)))],
                            pad_id=self.tokenizer.pad_id)
            out += [self.tokenizer.decode(ids) for ids in decode_ltl(self.model, batch,
                                                                     self.tokenizer)]
        return out

    def translate(self, texts: Sequence[str] | str) -> list[Any]:
        """One :class:`~ltlkit.Formula` per instruction text (always a valid formula)."""
        from ltlkit.neural.data.sample import Sample
        from ltlkit.neural.data.tasks import TASKS

        items = [texts] if isinstance(texts, str) else list(texts)
        if not items:
            return []
        dummy = TASKS[0]
        samples = [Sample(instruction=t, task=dummy.label, action=dummy.action,
                          object=dummy.object, formula=dummy.formula) for t in items]
        return self.translate_samples(samples)


def load_generator(run_dir: str | Path) -> TrajectorySampler:
    """The trajectory generator of a ``gan`` (or ``staged``) run folder."""
    return TrajectorySampler(run_dir)


def load_ltl_model(run_dir: str | Path, *, embedder: Any = None) -> LTLTranslator:
    """The instruction → LTL model of an ``ltl`` run folder."""
    return LTLTranslator(run_dir, embedder=embedder)


def train_default(kind: str, out: str | Path | None = None, fast: bool = False, *,
                  force: bool = False, progress: bool = False) -> Path:
    """Train ``kind`` with the default (or the demo's ``fast``) config once; returns the run.

    ``out`` defaults to ``default_run_dir() / kind`` (``kind-fast`` when fast). An existing
    finished run (``test.json`` present) this ltlkit can load is reused unless ``force``.
    """
    from ltlkit.neural.models.config import load_run_config
    from ltlkit.neural.training.experiment import FAST_OVERRIDES, run_is_current, train_run

    if kind not in FAST_OVERRIDES:
        raise ConfigError(f"unknown model kind {kind!r}; expected one of {sorted(FAST_OVERRIDES)}")
    run = Path(out) if out is not None else default_run_dir() / (f"{kind}-fast" if fast else kind)
    if (run / "test.json").exists() and run_is_current(run) and not force:
        return run
    cfg = load_run_config(kind, overrides=FAST_OVERRIDES[kind] if fast else None)
    train_run(cfg, run, progress=progress)
    return run
