"""Trained models bundled for :func:`ltlkit.generate`: a trajectory generator and an
instruction→LTL translator, opened from run folders, sharing one speech embedder."""
from __future__ import annotations

import functools
import logging
from pathlib import Path
from typing import Any

import numpy as np

from ltlkit.errors import CheckpointError
from ltlkit.formula import Formula

__all__ = ["ModelBundle", "shared_embedder"]

log = logging.getLogger(__name__)


class ModelBundle:
    """Trained models for :func:`generate`: a trajectory generator and/or an LTL translator.

    ``ModelBundle.open(path)`` reads a run folder of ``ltlkit train`` (``gan``, ``staged`` or
    ``ltl``) or a folder holding such runs (``gan/``, ``ltl/``, or the demo's ``gan-fast/``,
    ``ltl-fast/``); with no path, the default cache (``ltlkit demo`` trains it). The speech
    embedder is shared with the intent classifier.

    A run this version cannot load (trained by an older ltlkit, see
    :func:`~ltlkit.neural.training.experiment.run_is_current`) raises
    :class:`~ltlkit.errors.CheckpointError` saying to retrain it; in the default cache it is
    skipped with a warning instead, so :func:`ltlkit.generate` falls back to the planner.
    """

    def __init__(self, generator: Any = None, translator: Any = None) -> None:
        self.generator = generator
        self.translator = translator

    def __repr__(self) -> str:
        return f"ModelBundle(generator={self.generator!r}, translator={self.translator!r})"

    @classmethod
    def open(cls, path: str | Path | None = None) -> ModelBundle | None:
        """The models under ``path`` (default: the cache), or None when there are none."""
        from ltlkit.neural.pretrained import default_run_dir
        from ltlkit.neural.training.experiment import run_is_current

        root = Path(path) if path is not None else default_run_dir()
        runs = [root] if (root / "config.json").is_file() else [
            root / name for name in ("gan", "gan-fast", "staged", "ltl", "ltl-fast")]
        runs = [r for r in runs if (r / "model.safetensors").is_file()]
        if not runs:
            if path is not None:
                raise CheckpointError(f"{root}: no trained run (model.safetensors) found")
            return None
        if path is None:
            stale = [r for r in runs if not run_is_current(r)]
            for run in stale:
                log.warning("ignoring the cached run %s: this ltlkit cannot load it; retrain "
                            "it (`ltlkit demo --retrain`)", run)
            runs = [r for r in runs if r not in stale]
            if not runs:
                return None
        from ltlkit.neural.training.experiment import read_run

        generator = translator = None
        for run in runs:
            kind = read_run(run)[0].kind
            if kind in ("gan", "staged") and generator is None:
                from ltlkit.neural.pretrained import load_generator

                generator = load_generator(run)
            elif kind == "ltl" and translator is None:
                from ltlkit.neural.pretrained import load_ltl_model

                translator = load_ltl_model(run, embedder=shared_embedder())
        return cls(generator, translator)

    def sample(self, task: str, speech: np.ndarray | None, start: np.ndarray,
               n: int, *, workspace: Any = None, seed: int | None = None,
               formula: Any = None) -> np.ndarray | None:
        """``n`` generator samples ``(n, T, d)`` (in ``workspace``, shown to the model as its
        scene and, for a grounded model, as ``formula``'s regions; the noise drawn from
        ``seed``), or None without a generator."""
        if self.generator is None:
            return None
        return np.asarray(self.generator.sample(task, speech, start, n, workspace=workspace,
                                                seed=seed, formula=formula))

    def translate(self, texts: list[str]) -> list[Formula] | None:
        """Decoded formulas, or None without a translator."""
        return None if self.translator is None else self.translator.translate(texts)


@functools.cache
def shared_embedder() -> Any:
    from ltlkit.neural.data.embeddings import Embedder

    return Embedder(progress=False)
