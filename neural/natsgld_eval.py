"""Evaluation protocol of intent on real NatSGLD speech: leave one participant out.

The labelled NatSGLD sessions (P40 and P49 in ``../shared/natsgld``) are few, so every choice
of the session model (temperature, duration scale, the robot factors) is made on the *other*
participants and scored once on the held-out one, both ways (:func:`lopo_select`); the
transition masses come from the kitchen dataset's synthetic sessions
(:mod:`~ltlkit.neural.session_model`) and the adapted embedder from the kitchen training
phrasings (:mod:`~ltlkit.neural.adapt`), so nothing is fitted on the speech it is scored on.

:func:`classify_session` predicts one participant's utterances in one of three contexts:
``"none"`` (each utterance alone), ``"session"`` (the participant's earlier utterances, the
storyline and task durations) and ``"session+robot"`` (also the robot's actions completed by
each utterance's start). :func:`score` compares with the labels, counts the confusion pairs and
checks every predicted formula. ``benchmarks/natsgld_speech.py`` prints the tables.
"""
from __future__ import annotations

import itertools
from collections import Counter
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Literal

from ltlkit.errors import ConfigError

if TYPE_CHECKING:  # pragma: no cover
    from ltlkit.neural.data.robot_events import RobotAction
    from ltlkit.neural.data.sample import Sample
    from ltlkit.neural.intent import Intent, IntentClassifier

__all__ = ["CONTEXTS", "Fold", "Score", "classify_session", "lopo_select", "param_grid",
           "score"]

Context = Literal["none", "session", "session+robot"]
CONTEXTS: tuple[Context, ...] = ("none", "session", "session+robot")


def param_grid(context: Context) -> list[dict[str, Any]]:
    """The classifier options chosen on the tuning participant(s), per context."""
    temps = (0.03, 0.05, 0.08, 0.12)
    if context == "none":
        return [{}]  # the argmax of cosine similarity has nothing to tune
    durations = (None, 15.0, 30.0, 60.0)
    if context == "session":
        return [{"temperature": t, "duration_s": d} for t, d in itertools.product(temps,
                                                                                 durations)]
    if context == "session+robot":
        return [{"temperature": t, "duration_s": d, "robot_stay": s, "robot_ahead": a}
                for t, d, s, a in itertools.product(temps, durations, (0.1, 0.3),
                                                    (0.1, 0.3, 1.0))]
    raise ConfigError(f"context must be one of {CONTEXTS}, got {context!r}")


@dataclass(frozen=True)
class Fold:
    """One leave-one-participant-out fold: the options chosen on ``tuned_on``."""

    scored: str
    tuned_on: tuple[str, ...]
    params: dict[str, Any]
    tune_accuracy: float


def lopo_select(participants: Sequence[str], configs: Sequence[dict[str, Any]],
                accuracy: Callable[[dict[str, Any], str], float]) -> list[Fold]:
    """For each participant, the config of ``configs`` with the best mean ``accuracy(config,
    p)`` over the *other* participants (ties: the earlier config). ``accuracy`` is never
    called with the scored participant while its fold is chosen."""
    if len(participants) < 2:
        raise ConfigError("leave-one-participant-out needs at least two participants")
    if not configs:
        raise ConfigError("lopo_select: no configs")
    folds = []
    for scored in participants:
        tune = tuple(p for p in participants if p != scored)
        best_i, best = 0, -1.0
        for i, cfg in enumerate(configs):
            acc = sum(accuracy(cfg, p) for p in tune) / len(tune)
            if acc > best:
                best_i, best = i, acc
        folds.append(Fold(scored, tune, dict(configs[best_i]), best))
    return folds


def classify_session(classifier: IntentClassifier, samples: Sequence[Sample], context: Context,
                     robot: Sequence[RobotAction] = ()) -> list[Intent]:
    """Predictions for one participant's ``samples`` (in session order) in ``context``."""
    from ltlkit.neural.intent import SessionContext

    texts = [s.instruction for s in samples]
    if context == "none":
        return classifier.predict(texts)
    if context not in CONTEXTS:
        raise ConfigError(f"context must be one of {CONTEXTS}, got {context!r}")
    starts = [float(s.start_ms) if s.start_ms is not None else 0.0 for s in samples]
    ctx = SessionContext(participant=samples[0].participant if samples else "",
                         robot=tuple(robot) if context == "session+robot" else ())
    return classifier.predict(texts, ctx, start_ms=starts)


@dataclass(frozen=True)
class Score:
    """Accuracy of predictions against labels, the confusion pairs and formula validity."""

    n: int
    correct: int
    valid: int  # predicted formulas that parse back to themselves over kitchen propositions
    confusions: Counter[tuple[str, str]]  # (label, predicted) -> count, errors only
    errors: tuple[tuple[str, str, str], ...]  # (text, label, predicted)

    @property
    def accuracy(self) -> float:
        """Fraction correct (0 when empty)."""
        return self.correct / self.n if self.n else 0.0

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready summary."""
        return {"n": self.n, "correct": self.correct, "accuracy": round(self.accuracy, 4),
                "valid": self.valid,
                "confusions": [[a, b, c] for (a, b), c in self.confusions.most_common()]}


def score(samples: Sequence[Sample], predictions: Sequence[Intent]) -> Score:
    """Compare ``predictions`` with the samples' task labels; every formula is re-parsed from
    its text and must equal itself and use only the kitchen's propositions."""
    from ltlkit.formula import parse
    from ltlkit.neural.data.tasks import KITCHEN_APS

    if len(samples) != len(predictions):
        raise ConfigError(f"score: {len(predictions)} predictions for {len(samples)} samples")
    correct = valid = 0
    confusions: Counter[tuple[str, str]] = Counter()
    errors = []
    for s, p in zip(samples, predictions, strict=True):
        text = str(p.formula)
        again = parse(text)
        if str(again) == text and set(again.aps) <= set(KITCHEN_APS):
            valid += 1
        if p.task == s.task:
            correct += 1
        else:
            confusions[(s.task, p.task)] += 1
            errors.append((s.instruction, s.task, p.task))
    return Score(len(samples), correct, valid, confusions, tuple(errors))


def merge(scores: Mapping[str, Score]) -> Score:
    """The scores of several participants as one."""
    total: Counter[tuple[str, str]] = Counter()
    for s in scores.values():
        total.update(s.confusions)
    return Score(sum(s.n for s in scores.values()), sum(s.correct for s in scores.values()),
                 sum(s.valid for s in scores.values()), total,
                 tuple(e for s in scores.values() for e in s.errors))
