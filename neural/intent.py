"""Zero-shot intent: utterance embedding → NatSGLD task → LTL template (valid by construction).

:class:`IntentClassifier` scores an utterance against every task by cosine similarity of
sentence embeddings with the task's prototypes (its description and, by default, the centroid
of its *training* paraphrases; held-out paraphrases and real speech are never used) and returns
the best task with its template formula.

Session mode (``context=SessionContext(...)`` or ``"session"``): a person cooking proceeds
through the recipe, so the tasks of one participant follow the storyline. The classifier then
runs a causal forward filter (an HMM over storyline positions): each utterance's similarities
become likelihoods ``exp(cos / temperature)``, and between utterances the belief stays on the
current task, moves forward along the storyline (nearer steps likelier) or, rarely, back. Only
the participant's *previous* utterances (and, where known, previously completed tasks) are used.

Two more sources of context (issue 19), both causal:

- **Task durations** (``duration_s``): with utterance start times, the mass of staying on the
  current task decays with the time since the previous utterance (``stay · exp(-Δt / τ)``),
  so an utterance long after the last one more likely advances.
- **What the robot knows** (``SessionContext.robot``): the robot's animations and status mapped
  to tasks (:mod:`~ltlkit.neural.data.robot_events`). Before each utterance the classifier
  reads only the actions *completed* by the utterance's start time (``end_ms <= start``) and
  the robot's progress along the storyline: tasks before the furthest one the robot has worked
  on become unlikely (``robot_floor``), and that task itself too once the robot has finished
  it (``robot_stay``); tasks more than one beyond the one the person should be at are
  discounted by ``robot_ahead``.

:meth:`IntentClassifier.predict_events` classifies every speech event of a NatSGLD event file,
each from that file's earlier speech and robot events only.
"""
from __future__ import annotations

import functools
import math
import re
from collections import defaultdict
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, Literal

import numpy as np

from ltlkit.errors import ConfigError, DataError
from ltlkit.neural.data.tasks import TASKS, task

if TYPE_CHECKING:  # pragma: no cover
    from ltlkit.formula import Formula
    from ltlkit.neural.data.embeddings import Embedder
    from ltlkit.neural.data.robot_events import RobotAction
    from ltlkit.neural.data.sample import Sample
    from ltlkit.workspace import Workspace

__all__ = ["Intent", "IntentClassifier", "IntentReport", "SessionContext", "evaluate_intent"]

Prototypes = Literal["description", "centroid", "both"]


@dataclass(frozen=True)
class SessionContext:
    """What is known of the session before the utterances to classify."""

    participant: str = ""
    previous_texts: tuple[str, ...] = ()  # earlier utterances, in order
    previous_tasks: tuple[str, ...] = ()  # tasks known to be done/under way, in order
    previous_start_ms: tuple[float, ...] = ()  # start times of previous_texts (optional)
    # the gestures that came with previous_texts (optional; one per text, None where there
    # was none) and the layouts they were said in (optional; one per text; default the
    # workspace of the utterances being classified), for the pointing and the layout rule
    previous_gestures: tuple[np.ndarray | None, ...] = ()
    previous_workspaces: tuple[Workspace, ...] = ()
    # the robot's actions (robot_events.robot_actions); each utterance reads only those
    # completed by its start time
    robot: tuple[RobotAction, ...] = ()
    # where the storyline stands at the session's first utterance, when nothing before it is
    # known: "beginning" (NatSGLD's sessions start at the top), "anywhere" (a session joined
    # midway, as the kitchen dataset's start at a random task); None: the classifier's own
    # ``session_start``
    session_start: Literal["beginning", "anywhere"] | None = None

    def __post_init__(self) -> None:
        if self.session_start not in (None, "beginning", "anywhere"):
            raise ConfigError(f"SessionContext: session_start must be 'beginning', 'anywhere' "
                              f"or None, got {self.session_start!r}")
        for label in self.previous_tasks:
            task(label)  # raises DataError for an unknown label
        if self.previous_start_ms and len(self.previous_start_ms) != len(self.previous_texts):
            raise ConfigError(f"SessionContext: {len(self.previous_start_ms)} previous_start_ms "
                              f"for {len(self.previous_texts)} previous_texts")
        for name in ("previous_gestures", "previous_workspaces"):
            given = getattr(self, name)
            if given and len(given) != len(self.previous_texts):
                raise ConfigError(f"SessionContext: {len(given)} {name} for "
                                  f"{len(self.previous_texts)} previous_texts")


@dataclass(frozen=True, eq=False)
class Intent:
    """The classified intent of one utterance."""

    text: str
    task: str  # NatSGLD label
    action: str
    object: str
    formula: Formula  # the task's LTL template
    score: float  # cosine similarity (no context; plus T * pointing factor with a gesture)
    # or posterior probability (session)
    mode: Literal["zero-shot", "session"]
    scores: np.ndarray = field(repr=False)  # (28,) per-task score, storyline order


class IntentClassifier:
    """Zero-shot classifier from utterances to the 28 NatSGLD tasks.

    Options: ``prototypes`` "description" (descriptions only), "centroid" (training
    paraphrase centroids) or "both" (the mean of the two similarities, default);
    ``temperature`` of the likelihood in session mode; ``stay``/``advance``/``back`` the
    transition masses (normalised) and ``decay`` how fast forward jumps lose probability;
    ``session_start`` "beginning" (a session with no context starts at the top of the
    storyline, as NatSGLD sessions do) or "anywhere" (uniform).
    """

    def __init__(self, embedder: Embedder | str | Path | None = None, *,
                 prototypes: Prototypes = "both",
                 temperature: float = 0.05, stay: float = 0.55, advance: float = 0.42,
                 back: float = 0.03, decay: float = 0.5,
                 session_start: Literal["beginning", "anywhere"] = "beginning",
                 duration_s: float | None = None, robot_floor: float = 0.01,
                 robot_stay: float = 0.1, robot_ahead: float = 0.1) -> None:
        if prototypes not in ("description", "centroid", "both"):
            raise ConfigError(f"prototypes must be 'description', 'centroid' or 'both', "
                              f"got {prototypes!r}")
        if session_start not in ("beginning", "anywhere"):
            raise ConfigError(f"session_start must be 'beginning' or 'anywhere', "
                              f"got {session_start!r}")
        if temperature <= 0 or min(stay, advance, back) < 0 or not 0 < decay < 1:
            raise ConfigError("temperature > 0, stay/advance/back >= 0 and 0 < decay < 1 needed")
        if duration_s is not None and not duration_s > 0:
            raise ConfigError(f"duration_s must be > 0 seconds or None, got {duration_s!r}")
        if not (0 < robot_floor <= 1 and 0 < robot_stay <= 1 and 0 < robot_ahead <= 1):
            raise ConfigError("robot_floor, robot_stay and robot_ahead must be in (0, 1]")
        if embedder is None:
            from ltlkit.neural.data.embeddings import Embedder

            embedder = Embedder(progress=False)
        elif isinstance(embedder, (str, Path)):  # an adapted embedder's run folder
            from ltlkit.neural.adapt import load_embedder

            embedder = load_embedder(embedder)
        assert not isinstance(embedder, (str, Path))
        self.embedder: Embedder = embedder
        self.prototypes = prototypes
        self.temperature = temperature
        self.session_start = session_start
        self.stay, self.advance, self.back, self.decay = stay, advance, back, decay
        self.duration_s = duration_s
        self.robot_floor, self.robot_stay = robot_floor, robot_stay
        self.robot_ahead = robot_ahead
        self.transition = _transition(len(TASKS), stay, advance, back, decay)  # (K, K)
        desc = embedder.encode([t.description for t in TASKS])  # (K, E)
        cent = np.stack([embedder.encode(list(t.paraphrases)).mean(0) for t in TASKS])
        cent /= np.linalg.norm(cent, axis=1, keepdims=True)
        self._protos = {"description": [desc], "centroid": [cent], "both": [desc, cent]}[
            prototypes]

    def similarities(self, texts: Sequence[str]) -> np.ndarray:
        """Cosine similarity of each text with each task, ``(N, 28)``."""
        emb = self.embedder.encode(list(texts))  # (N, E)
        if len(texts) == 0:
            return np.zeros((0, len(TASKS)), dtype=np.float32)
        return self.embedding_similarities(emb)

    @property
    def embedding_dim(self) -> int:
        """Size E of the embeddings the classifier compares."""
        return int(self._protos[0].shape[1])

    def embedding_similarities(self, emb: np.ndarray) -> np.ndarray:
        """Cosine similarity ``(N, 28)`` of unit speech embeddings ``(N, E)`` (from this
        classifier's embedder) with each task."""
        emb = np.asarray(emb, dtype=np.float32)
        if emb.ndim != 2 or emb.shape[1] != self.embedding_dim:
            raise DataError(f"expected embeddings (N, {self.embedding_dim}), got {emb.shape}")
        return np.mean([emb @ p.T for p in self._protos], axis=0)  # (N, K)

    def log_prior(self, emb: np.ndarray, temperature: float | None = None) -> np.ndarray:
        """``log softmax(cosine / T)`` over the 28 tasks, ``(N, 28)``, for embeddings ``(N, E)``
        (``T`` defaults to the classifier's temperature): the classifier as a prior."""
        t = self.temperature if temperature is None else temperature
        z = self.embedding_similarities(emb) / t  # (N, K)
        z = z - z.max(axis=1, keepdims=True)
        return z - np.log(np.exp(z).sum(axis=1, keepdims=True))

    def predict(self, texts: Sequence[str] | str,
                context: SessionContext | Literal["session"] | None = None, *,
                start_ms: Sequence[float] | None = None,
                gestures: Sequence[np.ndarray | None] | None = None,
                workspace: Workspace | Sequence[Workspace] | None = None) -> list[Intent]:
        """One :class:`Intent` per text.

        ``context=None``: each text on its own. A :class:`SessionContext` (or "session" for
        an empty one): the texts are the next utterances of one session, in order; each is
        classified from the context and the texts before it only. ``start_ms`` (one per text)
        enables the task durations (``duration_s``) and lets each text read only the robot
        actions of ``context.robot`` completed by its start; without it, the robot actions
        given are taken as completed before the first text.

        ``gestures`` (one per text, each ``(F, 18, 3)`` keypoints or None) resolve what the
        speaker points at in ``workspace`` (one, or one per text; default the kitchen): each
        task's text likelihood is multiplied by :func:`~ltlkit.neural.pointing.task_log_factors`
        of its object, so "dice this one here" pointing at the onion is CuttingOnion. The
        scores are then ``cosine + T * factor`` (``T`` the temperature), whose softmax over
        ``T`` is the product of the two likelihoods. A ``workspace`` also rules out (score
        ``-inf``) the tasks whose template names a proposition it lacks, unless it lacks one
        of every task's.
        """
        items = [texts] if isinstance(texts, str) else list(texts)
        if start_ms is not None and len(start_ms) != len(items):
            raise ConfigError(f"predict: {len(start_ms)} start_ms for {len(items)} texts")
        spaces = None if workspace is None else _per_text(workspace, len(items))
        sims = self._evidence(items, gestures, spaces)  # (N, K)
        if context is None:
            return [self._intent(t, s, s, "zero-shot") for t, s in zip(items, sims, strict=False)]
        if context == "session":
            context = SessionContext()
        if not isinstance(context, SessionContext):
            raise ConfigError(f"context must be None, 'session' or a SessionContext, "
                              f"got {context!r}")
        # (K,) belief before the next utterance; earlier gestures are read in the session's
        # workspace (the first text's)
        belief, last = self._initial(context, None if spaces is None else spaces[0])
        times: list[float | None] = list(start_ms) if start_ms is not None else [None] * len(
            items)
        out = []
        for text, sim, t in zip(items, sims, times, strict=True):
            belief = self._update(belief, last, text, sim, t, context)
            last = t
            out.append(self._intent(text, belief, sim, "session"))
        return out

    @classmethod
    def for_sessions(cls, embedder: Embedder | str | Path | None = None,
                     **options: object) -> IntentClassifier:
        """The best configuration measured on real NatSGLD sessions
        (``benchmarks/natsgld_speech.py``, leave one participant out): the storyline
        transitions calibrated on the kitchen dataset's synthetic training sessions
        (:mod:`~ltlkit.neural.session_model`), temperature 0.05, no duration decay (it did not
        help on the metadata utterances), ``robot_stay`` and ``robot_ahead`` 0.1. ``embedder``
        may be an adapted run folder (:mod:`~ltlkit.neural.adapt`); the bundled MiniLM is the
        default because it scored better in session mode. ``options`` override any of these."""
        params: dict[str, object] = {**dict(_session_calibration()),
                                     "temperature": 0.05, "duration_s": None,
                                     "robot_stay": 0.1, "robot_ahead": 0.1, **options}
        return cls(embedder, **params)  # type: ignore[arg-type]

    def predict_events(self, path: str | Path) -> dict[str, Intent]:
        """``{event id: Intent}`` for every speech event (category 3) of a NatSGLD event file
        (``events/pNN.dat``), in session mode with this classifier's options (use
        :meth:`for_sessions` for the best measured ones) and the robot's actions:
        each utterance is predicted from the file's earlier speech and from the robot events
        completed by its start time only (nothing later in the file is read for it)."""
        from ltlkit.neural.data.natsgld import load_events
        from ltlkit.neural.data.robot_events import robot_actions

        events = load_events(path)
        actions, _ = robot_actions(events.robot, where=str(path))
        texts = [re.sub(r"\s+", " ", text.replace("???", " ")).strip()
                 for _, _, _, text in events.speech]
        context = SessionContext(participant=events.participant, robot=tuple(actions))
        preds = self.predict(texts, context, start_ms=[s for _, s, _, _ in events.speech])
        return {uid: p for (uid, _, _, _), p in zip(events.speech, preds, strict=True)}

    def _evidence(self, texts: list[str], gestures: Sequence[np.ndarray | None] | None,
                  spaces: list[Workspace] | None) -> np.ndarray:
        """Each text's scores ``(N, K)`` before any context: the cosine similarities, plus
        ``T`` times the pointing factors of its gesture, ``-inf`` for the tasks its workspace
        rules out (:meth:`predict`)."""
        sims = self.similarities(texts)  # (N, K)
        if gestures is not None:
            sims = sims + self.temperature * self._pointing(gestures, spaces, len(texts))
        if spaces is not None:
            sims = sims + self._feasible(spaces)
        return sims

    @staticmethod
    def _pointing(gestures: Sequence[np.ndarray | None], spaces: list[Workspace] | None,
                  n: int) -> np.ndarray:
        """The pointing factors ``(N, K)`` of :meth:`predict` (zeros for a None gesture) in
        each text's workspace (None: the kitchen)."""
        from ltlkit.neural.pointing import check_gesture, task_log_factors
        from ltlkit.workspace import Workspace

        if len(gestures) != n:
            raise ConfigError(f"predict: {len(gestures)} gestures for {n} texts")
        spaces = spaces if spaces is not None else [Workspace.kitchen()] * n
        objects = [t.object for t in TASKS]
        out = np.zeros((n, len(TASKS)), dtype=np.float32)
        for i, (g, ws) in enumerate(zip(gestures, spaces, strict=True)):
            if g is not None:
                out[i] = task_log_factors(check_gesture(g, f"gestures[{i}]"), ws, objects)
        return out

    @staticmethod
    def _feasible(spaces: list[Workspace]) -> np.ndarray:
        """``(N, K)``: 0 for a task whose template's propositions the text's workspace has,
        ``-inf`` for the others (all 0 where no task is possible there)."""
        out = np.zeros((len(spaces), len(TASKS)), dtype=np.float32)
        for i, ws in enumerate(spaces):
            have = set(ws.aps)
            ok = np.array([set(t.formula.aps) <= have for t in TASKS])
            if ok.any():
                out[i, ~ok] = -np.inf
        return out

    def _start(self, where: str | None = None) -> np.ndarray:
        """The prior of a session's first utterance when nothing is known before it
        (``where``: a :class:`SessionContext`'s ``session_start``, None for the classifier's)."""
        k = len(TASKS)
        where = where or self.session_start
        prior = 0.5 ** np.arange(k) if where == "beginning" else np.ones(k)
        return prior / prior.sum()

    def _transition_after(self, gap_s: float | None) -> np.ndarray:
        """The storyline transition over a gap of ``gap_s`` seconds between utterances
        (``None`` or no ``duration_s``: the fixed transition)."""
        if gap_s is None or self.duration_s is None:
            return self.transition
        stay = self.stay * math.exp(-max(gap_s, 0.0) / self.duration_s)
        return _transition(len(TASKS), stay, self.advance, self.back, self.decay)

    def _robot_factor(self, actions: Sequence[RobotAction], start_ms: float | None
                      ) -> np.ndarray:
        """Per-task factor ``(K,)`` from the robot's progress by ``start_ms`` (all of
        ``actions`` when ``None``): earlier tasks ``robot_floor``, the furthest task the robot
        has worked on ``robot_stay`` once finished, ``robot_ahead`` for tasks more than one
        beyond the one the person should be at (the robot's task while unfinished, the next
        one once finished), 1 elsewhere."""
        out = np.ones(len(TASKS))
        if not actions:
            return out
        from ltlkit.neural.data.robot_events import robot_progress

        progress = robot_progress(actions, math.inf if start_ms is None else start_ms)
        if progress is not None:
            out[:progress.index] = self.robot_floor
            if progress.finished:
                out[progress.index] = self.robot_stay
            out[progress.index + 2 + int(progress.finished):] *= self.robot_ahead
        return out

    def _initial(self, context: SessionContext, space: Workspace | None = None
                 ) -> tuple[np.ndarray | None, float | None]:
        """The belief after ``context`` (``None`` when nothing is known) and the start time
        of its last utterance (``None`` when unknown); its texts' gestures and the layout
        rule are read in their ``previous_workspaces``, else in ``space`` (None: gestures in
        the kitchen, no layout rule)."""
        k = len(TASKS)
        belief: np.ndarray | None = None
        if context.previous_tasks:
            belief = np.full(k, 0.02 / k)
            belief[task(context.previous_tasks[-1]).index] += 0.98
            belief = belief / belief.sum()
        times: list[float | None] = list(context.previous_start_ms) or [None] * len(
            context.previous_texts)
        last: float | None = None
        previous = list(context.previous_texts)
        spaces = list(context.previous_workspaces) or (
            None if space is None else [space] * len(previous))
        sims = self._evidence(previous, context.previous_gestures or None, spaces)
        for text, sim, t in zip(previous, sims, times, strict=True):
            belief = self._update(belief, last, text, sim, t, context)
            last = t
        return belief, last

    def _update(self, belief: Any, last: float | None, text: str, sim: Any, t: float | None,
                context: SessionContext) -> Any:
        """The belief after one utterance at ``t`` (ms; ``last``: the previous one's), from the
        belief before it (None: the session's start, ``context.session_start``), the robot's
        progress by ``t`` (``context.robot``) and the utterance's similarities."""
        if belief is None:
            prior = self._start(context.session_start)
        else:
            gap = (t - last) / 1000.0 if t is not None and last is not None else None
            prior = belief @ self._transition_after(gap)
        prior = prior * self._robot_factor(context.robot, t)
        # fillers ("ok", "yup") say nothing of the task: their belief is the prior
        return self._posterior(prior, sim) if _informative(text) else prior / prior.sum()

    def _posterior(self, prior: np.ndarray, sim: np.ndarray) -> np.ndarray:
        like = np.exp((sim - sim.max()) / self.temperature)  # (K,)
        post = prior * like
        return post / post.sum()

    def _intent(self, text: str, score: np.ndarray, sim: np.ndarray,
                mode: Literal["zero-shot", "session"]) -> Intent:
        t = TASKS[int(np.argmax(score))]
        return Intent(text=text, task=t.label, action=t.action, object=t.object,
                      formula=t.formula, score=float(score.max()), mode=mode,
                      scores=np.asarray(score, dtype=np.float32))


@functools.lru_cache(maxsize=1)
def _session_calibration() -> tuple[tuple[str, object], ...]:
    """The storyline transitions of :meth:`IntentClassifier.for_sessions`, counted once per
    process on the synthetic training sessions (drawing them takes about 0.4 s)."""
    from ltlkit.neural.session_model import calibrate_session, synthetic_sessions

    return tuple(calibrate_session(synthetic_sessions()).params().items())


def _per_text(workspace: Workspace | Sequence[Workspace], n: int) -> list[Workspace]:
    """One workspace per text: ``workspace`` repeated, or the sequence given (ConfigError
    when its length is not ``n``)."""
    from ltlkit.workspace import Workspace

    if isinstance(workspace, Workspace):
        return [workspace] * n
    spaces = list(workspace)
    if len(spaces) != n:
        raise ConfigError(f"predict: {len(spaces)} workspaces for {n} texts")
    return spaces


def _informative(text: str) -> bool:
    """False for an utterance of fillers only ("ok", "yup", "there you go")."""
    from ltlkit.neural.data.natsgld import is_instruction

    return is_instruction(text, min_words=1)


def _transition(k: int, stay: float, advance: float, back: float, decay: float) -> np.ndarray:
    """Row-stochastic storyline transition matrix ``(K, K)``."""
    total = stay + advance + back
    if total <= 0:
        raise ConfigError("stay + advance + back must be > 0")
    out = np.zeros((k, k))
    for i in range(k):
        out[i, i] = stay / total
        fwd = decay ** np.arange(k - i - 1)
        if fwd.size:
            out[i, i + 1:] = advance / total * fwd / fwd.sum()
        if i:
            out[i, :i] = back / total / i
        out[i] /= out[i].sum()
    return out


@dataclass(frozen=True)
class IntentReport:
    """Accuracy of intent prediction, overall and per participant."""

    mode: str
    n: int
    correct: int
    per_participant: dict[str, tuple[int, int]]  # participant -> (correct, n)

    @property
    def accuracy(self) -> float:
        """Fraction correct (0 when empty)."""
        return self.correct / self.n if self.n else 0.0

    def to_dict(self) -> dict[str, object]:
        """JSON-ready summary."""
        return {"mode": self.mode, "n": self.n, "accuracy": round(self.accuracy, 4),
                "per_participant": {p: {"correct": c, "n": n, "accuracy": round(c / n, 4)}
                                    for p, (c, n) in sorted(self.per_participant.items())}}


def evaluate_intent(classifier: IntentClassifier, samples: Iterable[Sample], *,
                    context: Literal["none", "session"] = "none") -> IntentReport:
    """Accuracy of ``classifier`` on labelled samples (session mode: per session, in order)."""
    if context not in ("none", "session"):
        raise ConfigError(f"context must be 'none' or 'session', got {context!r}")
    groups: dict[tuple[str, str], list[Sample]] = defaultdict(list)
    for s in samples:
        groups[(s.participant, s.session)].append(s)
    if not groups:
        raise DataError("evaluate_intent: no samples")
    per: dict[str, list[int]] = defaultdict(lambda: [0, 0])
    for (pid, _), group in sorted(groups.items()):
        group.sort(key=lambda s: (s.start_ms if s.start_ms is not None else 0.0))
        ctx = SessionContext(participant=pid) if context == "session" else None
        preds = classifier.predict([s.instruction for s in group], context=ctx)
        for s, p in zip(group, preds, strict=False):
            per[pid][0] += int(p.task == s.task)
            per[pid][1] += 1
    correct, n = sum(c for c, _ in per.values()), sum(m for _, m in per.values())
    return IntentReport(mode="session context" if context == "session" else "no context",
                        n=n, correct=correct,
                        per_participant={p: (c, m) for p, (c, m) in per.items()})
