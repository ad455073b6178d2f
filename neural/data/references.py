"""Phrasing pools per split, and utterances that only the gesture or the scene can resolve.

The kitchen dataset splits phrasings as it splits speakers and layouts (:func:`pool`): train
speakers use a task's training paraphrases (varied by :func:`~.phrasing.vary`), val and test
speakers its held-out phrasings, a third for val and the rest for test, after dropping those
that nearly duplicate a training phrasing once interchangeable words are identified
(:func:`canonical_words`: "chop up that tomato" ~ "dice the tomato").

Two kinds of referential utterance name no object:

- **deictic** (:func:`deictic`): the action and a pointing word, "chop that one", "turn that
  on", "pour it into the pan": the object is wherever the speaker points (the sample always has
  a pointing gesture). Each split has its own phrasings (:data:`DEICTIC`), with no content word
  set shared across splits;
- **scene** (:func:`other_reference`): "grab the other bowl" when the layout has two bowls and
  the referent is not the one nearest the robot: the scene says which.
"""
from __future__ import annotations

import functools
from typing import Literal

import numpy as np

from ltlkit.errors import DataError
from ltlkit.neural.data.leaks import content_words, jaccard
from ltlkit.neural.data.phrasing import AFFIXES, SpeakerStyle, speak
from ltlkit.neural.data.tasks import TASKS, Task

__all__ = ["DEICTIC", "PhrasingSplit", "canonical_words", "deictic", "other_reference", "pool"]

PhrasingSplit = Literal["train", "val", "test"]
_SPLITS = ("train", "val", "test")

# Per action and split: utterances that need the pointing gesture to name their object.
# "{goal}" is replaced by the task's last region ("pour it into the pan").
DEICTIC: dict[str, dict[str, tuple[str, ...]]] = {
    "move": {"train": ("move over that way", "head that way"),
             "val": ("walk toward that spot",), "test": ("travel to where i'm pointing",)},
    "cut": {"train": ("chop that one", "cut this one up", "slice that"),
            "val": ("dice this one here",), "test": ("use the knife on that one over there",)},
    "pick": {"train": ("grab that one", "pick this up", "bring that over"),
             "val": ("fetch this one here",), "test": ("hand me the one i'm pointing at",)},
    "turn_on": {"train": ("turn that on", "switch this one on"),
                "val": ("start that burner",), "test": ("light up the one over there",)},
    "turn_off": {"train": ("turn that off", "switch this one off"),
                 "val": ("shut that burner off",), "test": ("kill the heat on that one",)},
    "place": {"train": ("put that on the {goal}", "set this on the {goal}"),
              "val": ("move that onto the {goal}",), "test": ("drop the one there on the {goal}",)},
    "remove": {"train": ("take that off", "lift this off"),
               "val": ("pull that one away",), "test": ("raise that up and away",)},
    "pour": {"train": ("pour that into the {goal}", "dump this in the {goal}"),
             "val": ("empty that one into the {goal}",),
             "test": ("tip the one there over the {goal}",)},
    "sprinkle": {"train": ("sprinkle that on", "shake this into the {goal}"),
                 "val": ("add a pinch of that",), "test": ("season the {goal} using that",)},
    "grind": {"train": ("grind that over the {goal}", "twist this one"),
              "val": ("crack some of that on",), "test": ("mill that onto the {goal}",)},
    "stir": {"train": ("stir that", "mix this one"),
             "val": ("swirl that around",), "test": ("give the one there a whirl",)},
    "serve": {"train": ("serve into that", "fill this one"),
              "val": ("ladle soup into that one",), "test": ("dish out into the one there",)},
    "clean": {"train": ("clean that up", "wash this one"),
              "val": ("rinse that off",), "test": ("scrub the one over there",)},
}
# "the other <noun>" (scene-resolved), per split
_OTHER: dict[str, tuple[str, ...]] = {
    "train": ("the other {noun}", "grab the other {noun}"),
    "val": ("no, the second {noun}",),
    "test": ("not that {noun}, the far one",),
}
_CANON = {w: g[0] for g in (
    ("grab", "get", "fetch", "pick"), ("put", "place", "set"), ("chop", "cut", "slice", "dice"),
    ("pour", "dump", "empty", "tip"), ("stir", "mix"), ("bring", "carry"),
    ("sprinkle", "shake"), ("vegetables", "veggies"), ("lid", "cover"), ("skillet", "pan"),
    ("chopping", "cutting"), ("switch", "turn")) for w in g}
_NEAR = 0.7  # canonical-word Jaccard that keeps a held-out phrasing out of the val/test pools


# words that the training variations add around a phrasing (openers and closers of vary)
_AFFIX_WORDS = frozenset(w for t in AFFIXES for w in t.split())


def canonical_words(text: str) -> frozenset[str]:
    """Content words with interchangeable kitchen words identified ("dice" → "chop") and the
    words of the training variations' openers and closers ("next", "quick") dropped."""
    return frozenset(_CANON.get(w, w) for w in content_words(text)
                     if w != "frying" and w not in _AFFIX_WORDS)


@functools.cache
def _train_words() -> tuple[frozenset[str], ...]:
    return tuple(canonical_words(p) for t in TASKS for p in t.paraphrases + t.referential)


@functools.cache
def _heldout_pools(label: str) -> tuple[tuple[str, ...], tuple[str, ...]]:
    t = next(t for t in TASKS if t.label == label)
    train = _train_words()
    clean = [p for p in t.heldout
             if max(jaccard(canonical_words(p), w) for w in train) < _NEAR]
    if len(clean) < 2:  # keep two at least: the build's near-duplicate guard still applies
        clean = list(dict.fromkeys(clean + list(t.heldout)))[:2]
    n_val = max(1, len(clean) // 3)
    return tuple(clean[:n_val]), tuple(clean[n_val:])


def pool(task: Task, split: PhrasingSplit) -> tuple[str, ...]:
    """The phrasings of ``task`` that speakers of ``split`` use (see the module docstring)."""
    if split not in _SPLITS:
        raise DataError(f"unknown phrasing split {split!r}; expected one of {_SPLITS}")
    if split == "train":
        return task.paraphrases
    val, test = _heldout_pools(task.label)
    return val if split == "val" else test


def deictic(task: Task, rng: np.random.Generator, style: SpeakerStyle | None = None, *,
            split: PhrasingSplit = "train") -> str:
    """A deictic utterance for ``task`` in ``split``'s phrasings ("chop that one")."""
    if split not in _SPLITS:
        raise DataError(f"unknown phrasing split {split!r}; expected one of {_SPLITS}")
    goal = task.goal.replace("_", " ")
    core = str(rng.choice(DEICTIC[task.action][split])).replace("{goal}", goal)
    return speak(core, rng, style, polite=False)


def other_reference(utterance: str, noun: str, rng: np.random.Generator, *,
                    split: PhrasingSplit = "train") -> str:
    """``utterance`` followed by "the other bowl" in ``split``'s phrasings (``noun``: the
    object class)."""
    if split not in _SPLITS:
        raise DataError(f"unknown phrasing split {split!r}; expected one of {_SPLITS}")
    return f"{utterance}, " + str(rng.choice(_OTHER[split])).format(noun=noun.replace("_", " "))
