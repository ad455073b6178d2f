"""Human-like instruction text: speaker styles and the disfluent, referential speech of NatSGLD.

A :class:`SpeakerStyle` is drawn once per synthetic participant (how often they use the robot's
name, fillers, repetitions, polite forms and references back to the previous step); then
:func:`render` turns a task phrasing into an utterance in that style, e.g.
``"uh Baxster, pick up the, pick up the potato"`` or ``"now chop it"``.

Training phrasings are also varied by :func:`vary`, generic rules of spoken English rather than
new sentences: interchangeable kitchen words ("grab" / "fetch", "pan" / "skillet"), a fronted
object ("the onion, chop it"), dropped function words, added adverbs and openers. Held-out
phrasings are never varied and a variation that would contain one is discarded, so the held-out
phrasings stay a clean test of generalisation. :func:`clean_utterance` undoes the style (fillers,
the robot's name, repetitions, request forms): it is what the speech embedding reads.
"""
from __future__ import annotations

import functools
import re
from dataclasses import dataclass
from typing import Literal

import numpy as np

from ltlkit.errors import DataError
from ltlkit.neural.data.tasks import Task

__all__ = ["AFFIXES", "FILLERS", "SYNONYMS", "SpeakerStyle", "clean_utterance", "render", "speak",
           "vary"]

FILLERS = ("uh", "um", "ok", "alright", "so", "now", "and", "ok so", "alright so", "oh")
_NAMES = ("Baxter", "Baxster", "robot")
_POLITE = ("can you {}", "could you {}", "please {}", "{} please", "I want you to {}",
           "go {}", "let's {}")
_NO_POLITE = ("we", "let's", "can ", "could ", "please", "i want", "go ", "a little", "some ",
              "lid ", "now ", "and ")
# Interchangeable words and phrases (each group one meaning in this kitchen); generic
# vocabulary, not sentences. Multi-word members first so "frying pan" wins over "pan".
SYNONYMS: tuple[tuple[str, ...], ...] = (
    ("pick up", "grab", "get", "fetch"), ("put", "place", "set"),
    ("chop", "cut", "slice", "dice"), ("pour", "dump", "empty", "tip"),
    ("turn on", "switch on"), ("turn off", "switch off", "shut off"), ("stir", "mix"),
    ("bring", "carry"), ("sprinkle", "shake"), ("vegetables", "veggies"),
    ("the frying pan", "the skillet", "the pan"), ("the cutting board", "the chopping board",
                                                  "the board"),
    ("the lid", "the cover"), ("spices", "herbs"), ("some", "a bit of"),
)
_DROPPABLE = ("the", "a", "an", "some", "up", "please", "now", "and")
_OPENERS = ("i need you to", "go ahead and", "you can", "time to", "next", "then", "ok let's",
            "try to", "we should")
_CLOSERS = ("for me", "now", "please", "real quick", "right now", "when you can", "if you can",
            "thanks", "thank you")
AFFIXES = _OPENERS + _CLOSERS  # what :func:`vary` may put before or after a phrasing
_FRONTED = re.compile(r"(?P<verb>[a-z]+(?: up)?) (?P<np>(?:the|a|an|some|that) [a-z]+(?: [a-z]+)?)")


@dataclass(frozen=True)
class SpeakerStyle:
    """How one synthetic participant talks (probabilities per utterance)."""

    name: str = "Baxter"  # how they address the robot
    p_address: float = 0.3  # "Baxter, ..."
    p_filler: float = 0.3  # leading "uh" / "ok" / "alright"
    p_repeat: float = 0.05  # "pick up the, pick up the potato"
    p_polite: float = 0.1  # "can you ..."
    p_referential: float = 0.2  # "now chop it" when the session allows a reference
    p_lower: float = 0.8  # all lower case (as transcribed)
    p_vary: float = 0.6  # a training phrasing is varied by :func:`vary`

    def __post_init__(self) -> None:
        for key in ("p_address", "p_filler", "p_repeat", "p_polite", "p_referential", "p_lower",
                    "p_vary"):
            value = getattr(self, key)
            if not 0.0 <= value <= 1.0:
                raise DataError(f"SpeakerStyle.{key} must be in [0, 1], got {value}")

    @classmethod
    def sample(cls, rng: np.random.Generator) -> SpeakerStyle:
        """A random style (one per synthetic participant)."""
        return cls(name=str(rng.choice(_NAMES, p=[0.5, 0.4, 0.1])),
                   p_address=float(rng.uniform(0.0, 0.6)),
                   p_filler=float(rng.uniform(0.1, 0.6)),
                   p_repeat=float(rng.uniform(0.0, 0.15)),
                   p_polite=float(rng.uniform(0.0, 0.35)),
                   p_referential=float(rng.uniform(0.0, 0.35)),
                   p_lower=float(rng.uniform(0.6, 1.0)),
                   p_vary=float(rng.uniform(0.4, 0.8)))


@functools.cache
def _synonym_pattern() -> re.Pattern[str]:
    words = sorted({w for group in SYNONYMS for w in group}, key=len, reverse=True)
    return re.compile(r"\b(" + "|".join(map(re.escape, words)) + r")\b")


@functools.cache
def _heldout_texts() -> tuple[str, ...]:
    from ltlkit.neural.data.tasks import TASKS

    return tuple(sorted({_norm(p) for t in TASKS for p in t.heldout}))


def _norm(text: str) -> str:
    return " ".join(re.findall(r"[a-z']+", text.lower()))


def _swap_synonym(text: str, rng: np.random.Generator) -> str:
    hits = list(_synonym_pattern().finditer(text))
    if not hits:
        return text
    hit = hits[int(rng.integers(len(hits)))]
    group = next(g for g in SYNONYMS if hit.group(1) in g)
    other = [w for w in group if w != hit.group(1)]
    return text[:hit.start()] + str(rng.choice(other)) + text[hit.end():]


def _drop_word(text: str, rng: np.random.Generator) -> str:
    words = text.split()
    idx = [i for i, w in enumerate(words) if w.strip(",") in _DROPPABLE]
    if not idx or len(words) < 3:
        return text
    del words[idx[int(rng.integers(len(idx)))]]
    return " ".join(words)


def _front_object(text: str, rng: np.random.Generator) -> str:
    m = _FRONTED.fullmatch(text)
    if m is None:
        return text
    return f"{m['np']}, {m['verb']} it" + str(rng.choice(("", " now", " please", " for me")))


def _affix(text: str, rng: np.random.Generator) -> str:
    if rng.random() < 0.5:
        return f"{rng.choice(_OPENERS)} {text}"
    return f"{text} {rng.choice(_CLOSERS)}"


_RULES = (_swap_synonym, _swap_synonym, _drop_word, _front_object, _affix)


def vary(text: str, rng: np.random.Generator, *, steps: int | None = None) -> str:
    """``text`` changed by one or two generic rules (synonym, dropped word, fronted object,
    opener or closer); never a text that contains a held-out phrasing (``text`` is returned
    unchanged instead)."""
    out = text.lower()
    n = steps if steps is not None else int(rng.integers(1, 3))
    for k in rng.choice(len(_RULES), size=min(n, len(_RULES)), replace=False):
        out = _RULES[int(k)](out, rng)
    norm = _norm(out)
    if any(h in norm for h in _heldout_texts()):
        return text
    return out


_DISFLUENT = frozenset({"uh", "um", "uhm", "er", "erm", "hmm", "baxter", "baxster"})
_LEADING = frozenset({"ok", "okay", "alright", "so", "oh", "now", "and", "well", "hey", "robot",
                      "please"})
_OPENING = ("can you", "could you", "would you", "will you", "i want you to",
            "i need you to", "go ahead and")


def clean_utterance(text: str) -> str:
    """``text`` without the disfluencies of speech: lower case, no punctuation, no "uh" / "um"
    or robot name, no immediately repeated words ("pick up the, pick up the potato" → "pick up
    the potato"), no leading filler ("ok so", "now") or request form ("can you", "please").

    What the speech embedding should see; returns the lower-cased text when nothing is left.
    """
    words = [w for w in re.findall(r"[a-z0-9']+", text.lower()) if w not in _DISFLUENT]
    words = _strip_openings(_collapse_repeats(words))
    return " ".join(words) if words else text.lower().strip()


def _collapse_repeats(words: list[str]) -> list[str]:
    """Drop the first of two identical adjacent n-grams (n <= 4), left to right."""
    words = list(words)
    i = 0
    while i < len(words):
        for n in (4, 3, 2, 1):
            if i + 2 * n <= len(words) and words[i:i + n] == words[i + n:i + 2 * n]:
                del words[i:i + n]
                break
        else:
            i += 1
    return words


def _strip_openings(words: list[str]) -> list[str]:
    """Drop leading fillers and request forms, and a final "please"."""
    changed = True
    while changed and len(words) > 1:
        changed = False
        if words[0] in _LEADING:
            words, changed = words[1:], True
        for opening in _OPENING:
            head = opening.split()
            if words[:len(head)] == head and len(words) > len(head):
                words, changed = words[len(head):], True
    if len(words) > 1 and words[-1] == "please":
        words = words[:-1]
    return words


def _repeat(core: str, rng: np.random.Generator) -> str:
    words = core.split()
    if len(words) < 3:
        return core
    k = int(rng.integers(1, min(3, len(words) - 1) + 1))
    return " ".join(words[:k]) + ", " + core


def render(task: Task, rng: np.random.Generator, style: SpeakerStyle | None = None, *,
           split: Literal["train", "heldout", "all"] = "train",
           allow_reference: bool = False) -> str:
    """One utterance asking for ``task`` in ``style``.

    ``split`` chooses the phrasing pool (held-out phrasings never appear with "train");
    ``allow_reference`` lets the speaker refer back ("now chop it") as inside a session.
    Training phrasings are varied (:func:`vary`) with probability ``style.p_vary``. Exactly one
    number is drawn from ``rng`` (it seeds the utterance's own generator), so a caller's other
    random choices never depend on the phrasings.
    """
    style = style or SpeakerStyle()
    if split not in ("train", "heldout", "all"):
        raise DataError(f"render: split must be 'train', 'heldout' or 'all', got {split!r}")
    own = np.random.default_rng(int(rng.integers(2**63)))
    if allow_reference and task.referential and own.random() < style.p_referential:
        return speak(str(own.choice(task.referential)), own, style, polite=False)
    pool = task.phrasings(split) if split != "all" else task.paraphrases + task.heldout
    core = str(own.choice(pool))
    if core in task.paraphrases and own.random() < style.p_vary:
        core = vary(core, own)
    return speak(core, own, style)


def speak(core: str, rng: np.random.Generator, style: SpeakerStyle | None = None, *,
          polite: bool = True) -> str:
    """``core`` as ``style`` says it: a polite form (unless ``polite`` is False or the phrasing
    has one), a repetition, the robot's name, a filler, lower case."""
    style = style or SpeakerStyle()
    if polite and rng.random() < style.p_polite and not core.lower().startswith(_NO_POLITE):
        core = str(rng.choice(_POLITE)).format(core)
    if rng.random() < style.p_repeat:
        core = _repeat(core, rng)
    if rng.random() < style.p_address:
        core = f"{style.name}, {core}" if rng.random() < 0.6 else f"{style.name} {core}"
    if rng.random() < style.p_filler:
        core = f"{rng.choice(FILLERS)} {core}" if rng.random() < 0.7 else (
            f"{rng.choice(FILLERS)}, {core}")
    if rng.random() < style.p_lower:
        core = core.lower().replace("baxter", "Baxter").replace("baxster", "Baxster")
    return core
