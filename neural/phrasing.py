"""Human-like instruction text: speaker styles and the disfluent, referential speech of NatSGLD.

A :class:`SpeakerStyle` is drawn once per synthetic participant (how often they use the robot's
name, fillers, repetitions, polite forms and references back to the previous step); then
:func:`render` turns a task phrasing into an utterance in that style, e.g.
``"uh Baxster, pick up the, pick up the potato"`` or ``"now chop it"``.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np

from ltlkit.errors import DataError
from ltlkit.neural.tasks import Task

__all__ = ["FILLERS", "SpeakerStyle", "render"]

FILLERS = ("uh", "um", "ok", "alright", "so", "now", "and", "ok so", "alright so", "oh")
_NAMES = ("Baxter", "Baxster", "robot")
_POLITE = ("can you {}", "could you {}", "please {}", "{} please", "I want you to {}",
           "go {}", "let's {}")
_NO_POLITE = ("we", "let's", "can ", "could ", "please", "i want", "go ", "a little", "some ",
              "lid ", "now ", "and ")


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

    def __post_init__(self) -> None:
        for key in ("p_address", "p_filler", "p_repeat", "p_polite", "p_referential", "p_lower"):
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
                   p_lower=float(rng.uniform(0.6, 1.0)))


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
    """
    style = style or SpeakerStyle()
    if split not in ("train", "heldout", "all"):
        raise DataError(f"render: split must be 'train', 'heldout' or 'all', got {split!r}")
    pool = task.phrasings(split) if split != "all" else task.paraphrases + task.heldout
    if allow_reference and task.referential and rng.random() < style.p_referential:
        core = str(rng.choice(task.referential))
    else:
        core = str(rng.choice(pool))
        if rng.random() < style.p_polite and not core.lower().startswith(_NO_POLITE):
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
