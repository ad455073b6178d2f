"""Near-duplicate phrasings across splits: content words, Jaccard, and the leak report.

Two utterances are near-duplicates when their cleaned texts
(:func:`~ltlkit.neural.data.phrasing.clean_utterance`) are equal or their content words (the
words left after removing :data:`STOPWORDS`: articles, pronouns, prepositions, fillers, request
forms) have a Jaccard similarity of at least 0.8. The kitchen build keeps a val or test utterance
off every near-duplicate of the splits before it (:func:`near_duplicate`); the leak tests also
compare MiniLM embeddings (cosine >= 0.95), which need the model.
"""
from __future__ import annotations

import functools
import re
from collections.abc import Iterable, Sequence

import numpy as np

from ltlkit.neural.data.phrasing import clean_utterance

__all__ = ["JACCARD_LIMIT", "STOPWORDS", "TextIndex", "content_words", "jaccard", "leak_pairs",
           "max_cosine", "near_duplicate"]

JACCARD_LIMIT = 0.8  # content-word Jaccard at or above this is a near-duplicate

STOPWORDS = frozenset("""
a an the some any this that these those it its them they one ones i me my you your we us our
to into in on onto off over of from with at for by up down out back here there where what
whatever which is are be been do does can could would will should please now then so and or
ok okay alright uh um oh well just also too again let let's lets s go going gonna want need
get got i'm it's that's there's thing bit little
""".split())


@functools.lru_cache(maxsize=65536)
def content_words(text: str) -> frozenset[str]:
    """The content words of an utterance after cleaning (lower case, no stopwords)."""
    words = re.findall(r"[a-z']+", clean_utterance(text))
    return frozenset(w for w in words if w not in STOPWORDS)


def jaccard(a: frozenset[str], b: frozenset[str]) -> float:
    """|a & b| / |a | b|; 1.0 for two empty sets (nothing tells them apart)."""
    if not a and not b:
        return 1.0
    return len(a & b) / len(a | b)


def near_duplicate(a: str, b: str, *, limit: float = JACCARD_LIMIT) -> bool:
    """Whether two utterances are the same cleaned text or share >= ``limit`` content words."""
    return clean_utterance(a) == clean_utterance(b) or \
        jaccard(content_words(a), content_words(b)) >= limit


class TextIndex:
    """The utterances of earlier splits, to ask whether a new one nearly duplicates any."""

    def __init__(self, texts: Iterable[str] = ()) -> None:
        self._clean: set[str] = set()
        self._by_word: dict[str, list[frozenset[str]]] = {}
        self._empty = False
        for t in texts:
            self.add(t)

    def add(self, text: str) -> None:
        """Remember ``text``."""
        self._clean.add(clean_utterance(text))
        words = content_words(text)
        self._empty |= not words
        for w in words:
            self._by_word.setdefault(w, []).append(words)

    def hits(self, text: str, *, limit: float = JACCARD_LIMIT) -> bool:
        """Whether ``text`` nearly duplicates a remembered utterance."""
        if clean_utterance(text) in self._clean:
            return True
        words = content_words(text)
        if not words:
            return self._empty
        return any(jaccard(words, other) >= limit
                   for w in words for other in self._by_word.get(w, ()))


def max_cosine(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """For each row of ``a (N, E)``, the largest cosine with a row of ``b (M, E)``; ``(N,)``."""
    a = a / (np.linalg.norm(a, axis=1, keepdims=True) + 1e-12)
    b = b / (np.linalg.norm(b, axis=1, keepdims=True) + 1e-12)
    out = np.full(len(a), -1.0)
    for i in range(0, len(b), 4096):
        out = np.maximum(out, (a @ b[i:i + 4096].T).max(1, initial=-1.0))
    return out


def leak_pairs(test: Sequence[str], train: Sequence[str], *, limit: float = JACCARD_LIMIT
               ) -> list[tuple[str, str]]:
    """Pairs ``(test utterance, train utterance)`` that are near-duplicates (no embeddings)."""
    index: dict[str, list[str]] = {}
    for t in train:
        index.setdefault(clean_utterance(t), []).append(t)
    by_word: dict[str, list[str]] = {}
    for t in train:
        for w in content_words(t):
            by_word.setdefault(w, []).append(t)
    out = []
    for t in test:
        same = index.get(clean_utterance(t))
        if same:
            out.append((t, same[0]))
            continue
        words = content_words(t)
        cands = {o for w in words for o in by_word.get(w, ())}
        hit = next((o for o in sorted(cands) if jaccard(words, content_words(o)) >= limit),
                   None)
        if hit is not None:
            out.append((t, hit))
    return out
