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
"""
from __future__ import annotations

from collections import defaultdict
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Literal

import numpy as np

from ltlkit.errors import ConfigError, DataError
from ltlkit.neural.data.tasks import TASKS, task

if TYPE_CHECKING:  # pragma: no cover
    from ltlkit.formula import Formula
    from ltlkit.neural.data.embeddings import Embedder
    from ltlkit.neural.data.sample import Sample

__all__ = ["Intent", "IntentClassifier", "IntentReport", "SessionContext", "evaluate_intent"]

Prototypes = Literal["description", "centroid", "both"]


@dataclass(frozen=True)
class SessionContext:
    """What is known of the session before the utterances to classify."""

    participant: str = ""
    previous_texts: tuple[str, ...] = ()  # earlier utterances, in order
    previous_tasks: tuple[str, ...] = ()  # tasks known to be done/under way, in order

    def __post_init__(self) -> None:
        for label in self.previous_tasks:
            task(label)  # raises DataError for an unknown label


@dataclass(frozen=True, eq=False)
class Intent:
    """The classified intent of one utterance."""

    text: str
    task: str  # NatSGLD label
    action: str
    object: str
    formula: Formula  # the task's LTL template
    score: float  # cosine similarity (no context) or posterior probability (session)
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

    def __init__(self, embedder: Embedder | None = None, *, prototypes: Prototypes = "both",
                 temperature: float = 0.05, stay: float = 0.55, advance: float = 0.42,
                 back: float = 0.03, decay: float = 0.5,
                 session_start: Literal["beginning", "anywhere"] = "beginning") -> None:
        if prototypes not in ("description", "centroid", "both"):
            raise ConfigError(f"prototypes must be 'description', 'centroid' or 'both', "
                              f"got {prototypes!r}")
        if session_start not in ("beginning", "anywhere"):
            raise ConfigError(f"session_start must be 'beginning' or 'anywhere', "
                              f"got {session_start!r}")
        if temperature <= 0 or min(stay, advance, back) < 0 or not 0 < decay < 1:
            raise ConfigError("temperature > 0, stay/advance/back >= 0 and 0 < decay < 1 needed")
        if embedder is None:
            from ltlkit.neural.data.embeddings import Embedder

            embedder = Embedder(progress=False)
        self.embedder = embedder
        self.prototypes = prototypes
        self.temperature = temperature
        self.session_start = session_start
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
                context: SessionContext | Literal["session"] | None = None) -> list[Intent]:
        """One :class:`Intent` per text.

        ``context=None``: each text on its own. A :class:`SessionContext` (or "session" for
        an empty one): the texts are the next utterances of one session, in order.
        """
        items = [texts] if isinstance(texts, str) else list(texts)
        sims = self.similarities(items)  # (N, K)
        if context is None:
            return [self._intent(t, s, s, "zero-shot") for t, s in zip(items, sims, strict=False)]
        if context == "session":
            context = SessionContext()
        if not isinstance(context, SessionContext):
            raise ConfigError(f"context must be None, 'session' or a SessionContext, "
                              f"got {context!r}")
        prior = self._initial(context)  # (K,) belief before the next utterance
        out = []
        for text, sim in zip(items, sims, strict=False):
            post = self._posterior(prior, sim)
            out.append(self._intent(text, post, sim, "session"))
            prior = post @ self.transition
        return out

    def _initial(self, context: SessionContext) -> np.ndarray:
        """The prior over tasks for the first utterance after ``context``."""
        k = len(TASKS)
        if context.previous_tasks:
            known = np.full(k, 0.02 / k)
            known[task(context.previous_tasks[-1]).index] += 0.98
            prior = known @ self.transition
        elif self.session_start == "beginning":
            prior = 0.5 ** np.arange(k)  # sessions start at the beginning of the storyline
        else:
            prior = np.ones(k)
        prior = prior / prior.sum()
        for sim in self.similarities(list(context.previous_texts)):
            prior = self._posterior(prior, sim) @ self.transition
        return prior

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
