"""The samples of the kitchen dataset v2: episodes split by layout, speaker and phrasing at once.

:func:`build_episodes` drafts the text side as v1 does (participants walking the storyline in
sessions, one to three utterances per task) but with each split's own phrasings
(:func:`.references.pool`): train speakers use the training paraphrases (varied) and refer back
inside a session ("now chop it"); val and test speakers use their own held-out phrasings and
their own deictic phrasings. A share of utterances is deictic ("chop that one", always with a
pointing gesture), and when the referent is a distractor copy not nearest the robot, a share
says "the other bowl" (the scene resolves it).

Each sample then gets its own episode (:class:`.episodes.EpisodeMaker`: layout, referent,
verified demonstration; a layout id never repeats), a gesture computed from that layout's
geometry (:mod:`.gestures`: pointing at the referent, or miming the motion from the referent to
the goal) and the top-down scene (:func:`.scenes.render_scene`). Finally no val utterance may
nearly duplicate a train one, nor a test utterance a train or val one (:mod:`.leaks`: equal
after cleaning, or content-word Jaccard >= 0.8); such an utterance is drawn again.

Random streams are keyed by ``(seed, purpose, sample index, attempt)``, so one sample's redraws
never change another's.
"""
from __future__ import annotations

import logging
from collections import defaultdict
from dataclasses import dataclass
from typing import TYPE_CHECKING, Literal

import numpy as np

from ltlkit import _progress
from ltlkit.errors import DataError
from ltlkit.neural.data.demonstrations import START_CLUSTERS
from ltlkit.neural.data.episodes import Episode, EpisodeMaker
from ltlkit.neural.data.gestures import Person, mime, point_at
from ltlkit.neural.data.layouts import instances, layout_id
from ltlkit.neural.data.leaks import TextIndex
from ltlkit.neural.data.phrasing import SpeakerStyle, speak, vary
from ltlkit.neural.data.references import deictic, other_reference, pool
from ltlkit.neural.data.sample import Sample
from ltlkit.neural.data.scenes import render_scene
from ltlkit.neural.data.tasks import TASKS, Task

if TYPE_CHECKING:  # pragma: no cover
    from ltlkit.neural.data.demonstrations import DemoGenerator
    from ltlkit.neural.data.kitchen import DatasetConfig

__all__ = ["build_episodes"]

log = logging.getLogger(__name__)

Split = Literal["train", "val", "test"]
Kind = Literal["", "session", "deictic", "scene"]
_RETEXT = 40  # redraws of an utterance that nearly duplicates an earlier split's


@dataclass(frozen=True)
class _Draft:
    task: Task
    participant: str
    session: str
    split: Split
    cluster: int
    kind: Kind  # "" names its object; "session" refers back; "deictic" points
    gesture: bool
    style: SpeakerStyle


def _drafts(n: int, cfg: DatasetConfig, rng: np.random.Generator,
            splits: dict[str, tuple[str, ...]]) -> list[_Draft]:
    """The text side of ``n`` samples: sessions of participants walking the storyline."""
    split_of = {p: s for s in ("train", "val", "test") for p in splits[s]}
    names = sorted(split_of)
    styles = {p: SpeakerStyle.sample(rng) for p in names}
    sessions: dict[str, int] = defaultdict(int)
    out: list[_Draft] = []
    while len(out) < n:
        pid = names[int(rng.integers(len(names)))]
        sessions[pid] += 1
        length = int(rng.integers(cfg.tasks_per_session[0], cfg.tasks_per_session[1] + 1))
        first = int(rng.integers(1 - length, len(TASKS)))
        length, first = length + min(first, 0), max(first, 0)
        cluster = int(rng.integers(len(START_CLUSTERS)))
        for t in TASKS[first:first + length]:
            for k in range(int(rng.integers(cfg.utterances_per_task[0],
                                            cfg.utterances_per_task[1] + 1))):
                refer = (k > 0 or t.index > first) and rng.random() < styles[pid].p_referential
                kind: Kind = "deictic" if rng.random() < cfg.p_deictic else ""
                if refer:  # a back-reference: val and test speakers use their deictic phrasings
                    kind = "session" if split_of[pid] == "train" else "deictic"
                gesture = kind == "deictic" or rng.random() < cfg.p_gesture
                out.append(_Draft(t, pid, f"{pid}-s{sessions[pid]}", split_of[pid],  # type: ignore
                                  cluster, kind, gesture, styles[pid]))
                if len(out) == n:
                    return out
            cluster = int(rng.integers(len(START_CLUSTERS))) if rng.random() < 0.3 else cluster
    return out


def _utterance(d: _Draft, rng: np.random.Generator, other: bool) -> str:
    """The instruction of a draft in its split's phrasings (``other``: add "the other X")."""
    t, style = d.task, d.style
    if d.kind == "session":
        return speak(str(rng.choice(t.referential)), rng, style, polite=False)
    if d.kind == "deictic":
        return deictic(t, rng, style, split=d.split)
    core = str(rng.choice(pool(t, d.split)))
    if d.split == "train" and rng.random() < style.p_vary:
        core = vary(core, rng)
    text = speak(core, rng, style)
    return other_reference(text, t.object, rng, split=d.split) if other else text


def _says_other(d: _Draft, ep: Episode, rng: np.random.Generator, p_other: float) -> bool:
    """Whether the speaker says "the other X": the referent is a copy not nearest the start."""
    if d.kind or rng.random() >= p_other:
        return False
    regions = instances(ep.layout, d.task.object)
    if len(regions) < 2:
        return False
    nearest = min(regions, key=lambda r: float(np.linalg.norm(r.centroid - ep.start)))
    return nearest.name != ep.referent


def _gesture(d: _Draft, ep: Episode, rng: np.random.Generator, p_iconic: float
             ) -> np.ndarray | None:
    """Pointing at the referent, or miming the motion from it to the goal: geometry only."""
    if not d.gesture:
        return None
    person = Person.sample(rng)
    here = ep.layout.region(ep.referent).centroid
    there = ep.layout.region(ep.goal).centroid
    if d.kind != "deictic" and np.linalg.norm(there - here) > 0.05 and rng.random() < p_iconic:
        return mime([here, there], rng, person=person)
    return point_at(here, rng, person=person)


def _episodes(drafts: list[_Draft], maker: EpisodeMaker, seed: int, progress: bool
              ) -> list[Episode]:
    taken: set[str] = set()
    out = []
    for i in _progress.progress(range(len(drafts)), desc="episodes", unit="episode",
                                enabled=progress):
        d = drafts[i]
        ep = maker.make(d.task, np.random.default_rng([seed, 3, i]), cluster=d.cluster,
                        taken=taken)
        taken.add(layout_id(ep.layout))
        out.append(ep)
    return out


def _texts(drafts: list[_Draft], others: list[bool], seed: int) -> list[str]:
    """Utterances, with val and test ones redrawn off near-duplicates of earlier splits."""
    texts = [_utterance(d, np.random.default_rng([seed, 5, i, 0]), o)
             for i, (d, o) in enumerate(zip(drafts, others))]
    index = TextIndex(t for t, d in zip(texts, drafts) if d.split == "train")
    redrawn = 0
    for split in ("val", "test"):
        mine = [i for i, d in enumerate(drafts) if d.split == split]
        for i in mine:
            attempt = 0
            while index.hits(texts[i]):
                attempt += 1
                if attempt > _RETEXT:
                    raise DataError(f"sample {i} ({drafts[i].task.label}, {split}): every "
                                    f"phrasing nearly duplicates an earlier split's")
                texts[i] = _utterance(drafts[i], np.random.default_rng([seed, 5, i, attempt]),
                                      others[i])
            redrawn += attempt > 0
        for i in mine:
            index.add(texts[i])
    log.info("%d val/test utterances redrawn off near-duplicates", redrawn)
    return texts


def build_episodes(n: int, seed: int, cfg: DatasetConfig, gen: DemoGenerator,
                   splits: dict[str, tuple[str, ...]], rng: np.random.Generator, *,
                   progress: bool = False) -> list[Sample]:
    """``n`` v2 samples (see the module docstring); ``rng`` drafts the text side."""
    from ltlkit.trajectory import Trajectory

    drafts = _drafts(n, cfg, rng, splits)
    maker = EpisodeMaker(gen, cfg.layout)
    episodes = _episodes(drafts, maker, seed, progress)
    others = [_says_other(d, ep, np.random.default_rng([seed, 4, i]), cfg.p_other)
              for i, (d, ep) in enumerate(zip(drafts, episodes))]
    texts = _texts(drafts, others, seed)
    samples = []
    for i, (d, ep, text, other) in enumerate(zip(drafts, episodes, texts, others)):
        g_rng = np.random.default_rng([seed, 6, i])
        gesture = _gesture(d, ep, g_rng, cfg.p_iconic)
        scene = render_scene(ep.layout) if g_rng.random() < cfg.p_scene else None
        t = d.task
        samples.append(Sample(
            instruction=text, task=t.label, action=t.action, object=t.object,
            formula=t.formula, trajectory=Trajectory(ep.points, dt=gen.config.dt),
            gesture=gesture, participant=d.participant, session=d.session, source="kitchen",
            uid=f"kitchen:{i}", workspace=ep.layout, layout_id=layout_id(ep.layout),
            split=d.split, scene=scene, observed=cfg.observed,
            referential="scene" if other else d.kind, referent=ep.referent))
    return samples
