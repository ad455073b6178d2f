"""The storyline session model, calibrated on the kitchen dataset's synthetic sessions.

The intent classifier's session mode (:class:`~ltlkit.neural.intent.IntentClassifier`) is an
HMM over storyline positions: between two utterances the task stays, moves forward (nearer
steps likelier, ``decay`` per extra step) or, rarely, back. :func:`calibrate_session` counts
those moves between consecutive utterances of the kitchen dataset's synthetic sessions
(:func:`synthetic_sessions`: exactly the text side of ``KitchenDataset.build(n, seed)``, its
*training* participants by default) with add-``smoothing`` counts, so the transition masses are
never fitted on the real utterances they are scored on. The synthetic sessions carry no times:
the duration scale (``duration_s``, how fast staying becomes unlikely as the gap between
utterances grows) is chosen on a tuning participant (``benchmarks/natsgld_speech.py``).
"""
from __future__ import annotations

import itertools
from collections.abc import Iterable, Sequence
from dataclasses import dataclass

import numpy as np

from ltlkit.errors import ConfigError, DataError
from ltlkit.neural.data.tasks import task

__all__ = ["SessionCalibration", "calibrate_session", "synthetic_sessions"]


def synthetic_sessions(n: int = 1500, seed: int = 0, *, split: str = "train"
                       ) -> list[list[tuple[str, str]]]:
    """The sessions ``[(text, task label), ...]`` of the kitchen dataset ``build(n, seed)``
    (default configuration) whose participants are in ``split`` ("train", "val", "test" or
    "all"), in order. Only the text side is drawn (no planning: milliseconds)."""
    from ltlkit.neural.data.kitchen import SPLITS, DatasetConfig, _drafts, _split_participants

    if split not in (*SPLITS, "all"):
        raise ConfigError(f"split must be one of {(*SPLITS, 'all')}, got {split!r}")
    if n < 1:
        raise ConfigError(f"synthetic_sessions needs n >= 1, got {n}")
    cfg = DatasetConfig()
    rng = np.random.default_rng(seed)  # the same draws, in the same order, as build()
    names = [f"K{i + 1:02d}" for i in range(cfg.participants)]
    splits = _split_participants(names, cfg.fractions, rng)
    members = set(names) if split == "all" else set(splits[split])
    sessions: dict[str, list[tuple[str, str]]] = {}
    for d in _drafts(n, cfg, rng, splits):
        if d.participant in members:
            sessions.setdefault(d.session, []).append((d.text, d.task.label))
    return list(sessions.values())


@dataclass(frozen=True)
class SessionCalibration:
    """Transition masses counted on sessions (see :func:`calibrate_session`)."""

    stay: float
    advance: float
    back: float
    decay: float  # P(forward by d + 1) / P(forward by d)
    transitions: int  # consecutive-utterance pairs counted
    sessions: int

    def params(self) -> dict[str, float]:
        """Keyword arguments of :class:`~ltlkit.neural.intent.IntentClassifier`."""
        return {"stay": self.stay, "advance": self.advance, "back": self.back,
                "decay": self.decay}


def calibrate_session(sessions: Iterable[Sequence[tuple[str, str]]], *, smoothing: float = 1.0,
                      max_jump: int = 4) -> SessionCalibration:
    """Stay / advance / back masses and the forward ``decay`` from the task moves between
    consecutive utterances of ``sessions`` (each ``[(text, task label), ...]``), each count
    plus ``smoothing``; ``decay`` is the geometric fit of forward jumps 1..``max_jump``
    (``sum(d - 1) / sum(d)`` over forward moves with ``smoothing`` added per jump size),
    clipped to [0.01, 0.9]."""
    if smoothing < 0 or max_jump < 2:
        raise ConfigError("smoothing >= 0 and max_jump >= 2 needed")
    stay = back = 0
    jumps = np.zeros(max_jump + 1)
    n_sessions = 0
    for session in sessions:
        n_sessions += 1
        idx = [task(label).index for _, label in session]
        for a, b in itertools.pairwise(idx):
            if b == a:
                stay += 1
            elif b < a:
                back += 1
            else:
                jumps[min(b - a, max_jump)] += 1
    total = stay + back + jumps.sum()
    if total == 0:
        raise DataError("calibrate_session: no consecutive utterances in the sessions")
    counts = jumps[1:] + smoothing  # forward jumps 1..max_jump
    sizes = np.arange(1, max_jump + 1)
    mean = float((counts * sizes).sum() / counts.sum())  # geometric: mean = 1 / (1 - decay)
    decay = float(np.clip(1.0 - 1.0 / mean, 0.01, 0.9))
    s, a, k = stay + smoothing, jumps.sum() + smoothing, back + smoothing
    z = s + a + k
    return SessionCalibration(stay=s / z, advance=a / z, back=k / z, decay=decay,
                              transitions=int(total), sessions=n_sessions)
