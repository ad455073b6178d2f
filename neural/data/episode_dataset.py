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
never change another's, and the episodes (the costly part: planning, smoothing, checking) can be
drawn anywhere: here, in worker processes (``DatasetConfig.workers``) or as Ray tasks over
chunks of consecutive samples (``DatasetConfig(engine="ray")``, :func:`episode_chunk`),
assembled in sample order; the samples are the same every way. The text side (drafts,
near-duplicate redraws) and the gestures and scenes stay in this process: they are cheap, and
the near-duplicate screen reads the whole split.
"""
from __future__ import annotations

import logging
import multiprocessing
from collections import defaultdict
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING, Any, Literal

import numpy as np

from ltlkit import _progress
from ltlkit.errors import DataError, LtlkitError
from ltlkit.neural.data.demonstrations import START_CLUSTERS
from ltlkit.neural.data.episodes import Episode, EpisodeMaker
from ltlkit.neural.data.gestures import Person, mime, point_at
from ltlkit.neural.data.layouts import LayoutConfig, instances, layout_id
from ltlkit.neural.data.leaks import TextIndex
from ltlkit.neural.data.phrasing import SpeakerStyle, speak, vary
from ltlkit.neural.data.references import deictic, other_reference, pool
from ltlkit.neural.data.sample import Sample
from ltlkit.neural.data.scenes import render_scene
from ltlkit.neural.data.tasks import TASKS, Task
from ltlkit.neural.data.tasks import task as task_of

if TYPE_CHECKING:  # pragma: no cover
    from ltlkit.neural.data.demonstrations import DemoConfig, DemoGenerator
    from ltlkit.neural.data.kitchen import DatasetConfig

__all__ = ["build_episodes", "episode_chunk"]

log = logging.getLogger(__name__)

Split = Literal["train", "val", "test"]
Engine = Literal["local", "ray"]
Kind = Literal["", "session", "deictic", "scene"]
_RETEXT = 20  # redraws of an utterance that nearly duplicates an earlier split's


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
    split_of: dict[str, Split] = {p: s for s in ("train", "val", "test") for p in splits[s]}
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
                out.append(_Draft(t, pid, f"{pid}-s{sessions[pid]}", split_of[pid], cluster,
                                  kind, gesture, styles[pid]))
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


_WORKER: dict[str, EpisodeMaker] = {}
_MAKERS: dict[tuple[Any, ...], EpisodeMaker] = {}  # a Ray worker's makers, by their options

Job = tuple[str, int, int, int]  # (task label, start cluster, seed, sample index)


def _init_worker(demo: DemoConfig, layout: LayoutConfig, cache_dir: str | None) -> None:
    """A worker process's own maker (its smoother, plan cache folder and statistics)."""
    from ltlkit.neural.data.demonstrations import DemoGenerator

    _WORKER["maker"] = EpisodeMaker(DemoGenerator("kitchen", demo, cache_dir=cache_dir), layout)


def _draw(maker: EpisodeMaker, job: Job) -> Episode:
    """The episode of one job: drawn from the stream ``(seed, 3, sample index)`` alone."""
    label, cluster, seed, i = job
    return maker.make(task_of(label), np.random.default_rng([seed, 3, i]), cluster=cluster)


def _taken_stats(maker: EpisodeMaker) -> dict[str, int]:
    """The maker's statistics so far, then reset (a worker reports each batch's own)."""
    stats = dict(maker.gen.stats)
    for k in maker.gen.stats:
        maker.gen.stats[k] = 0
    return stats


def _one(job: Job) -> tuple[Episode, dict[str, int]]:
    """One episode in a worker; returns it and the worker's statistics so far (then reset)."""
    maker = _WORKER["maker"]
    return _draw(maker, job), _taken_stats(maker)


def episode_chunk(jobs: list[Job], demo: DemoConfig, layout: LayoutConfig,
                  cache_dir: str | None) -> tuple[list[Episode], dict[str, int]]:
    """The episodes of consecutive jobs, as one Ray task of ``data build --engine ray`` runs
    them (a maker per worker process and options, kept between tasks), and the statistics."""
    from ltlkit.neural.data.demonstrations import DemoGenerator

    key = (demo, layout, cache_dir)
    if key not in _MAKERS:
        _MAKERS.clear()
        _MAKERS[key] = EpisodeMaker(DemoGenerator("kitchen", demo, cache_dir=cache_dir), layout)
    maker = _MAKERS[key]
    return [_draw(maker, job) for job in jobs], _taken_stats(maker)


def _ray_episodes(jobs: list[Job], maker: EpisodeMaker, address: str | None,
                  bar: _progress.Progress[Any]) -> list[Episode]:
    """The episodes as Ray tasks over chunks of consecutive jobs, put back in job order."""
    from ltlkit._ray import Failed, run_chunks

    gen = maker.gen
    size = max(1, min(16, -(-len(jobs) // 8)))
    chunks = [jobs[i:i + size] for i in range(0, len(jobs), size)]
    done: list[list[Episode] | None] = [None] * len(chunks)
    cache = str(gen.cache_dir) if gen.cache_dir else None
    for index, result in run_chunks(episode_chunk, chunks, gen.config, maker.layout_config,
                                    cache, address=address, retry_exceptions=False,
                                    alternative="use engine='local' (ltlkit data build "
                                                "without --engine ray)"):
        if isinstance(result, Failed):
            first, last = chunks[index][0][3], chunks[index][-1][3]
            if isinstance(result.cause, LtlkitError):
                raise result.cause
            raise DataError(f"samples {first}..{last}: the episode task {result}")
        episodes, stats = result
        for k, v in stats.items():
            gen.stats[k] = gen.stats.get(k, 0) + v
        done[index] = episodes
        bar.update(len(episodes))
    return [ep for chunk in done if chunk is not None for ep in chunk]


def _episodes(drafts: list[_Draft], maker: EpisodeMaker, seed: int, progress: bool,
              workers: int, engine: Engine = "local", address: str | None = None
              ) -> list[Episode]:
    """One episode per draft: here, in ``workers`` processes, or as Ray tasks (``engine``);
    the same every way: each is drawn from its own stream, and a repeated layout id is
    redrawn here afterwards."""
    jobs: list[Job] = [(d.task.label, d.cluster, seed, i) for i, d in enumerate(drafts)]
    bar: _progress.Progress[Any] = _progress.progress(total=len(jobs), desc="demonstrations",
                                                      unit="episode", enabled=progress)
    out: list[Episode] = []
    if engine == "ray":
        out = _ray_episodes(jobs, maker, address, bar)
    elif workers > 1 and len(jobs) > 1:
        gen = maker.gen
        # fork as torch's DataLoader workers do (spawn would re-run a caller's main script)
        methods = multiprocessing.get_all_start_methods()
        ctx = multiprocessing.get_context("fork" if "fork" in methods else "spawn")
        with ProcessPoolExecutor(workers, mp_context=ctx, initializer=_init_worker,
                                 initargs=(gen.config, maker.layout_config,
                                           str(gen.cache_dir) if gen.cache_dir else None)) as ex:
            for ep, stats in ex.map(_one, jobs, chunksize=8):
                for k, v in stats.items():
                    gen.stats[k] = gen.stats.get(k, 0) + v
                out.append(ep)
                bar.update(1)
    else:
        for job in jobs:
            out.append(_draw(maker, job))
            bar.update(1)
    bar.close()
    if len(out) != len(jobs):
        raise DataError(f"internal: {len(out)} episodes for {len(jobs)} samples")
    taken: set[str] = set()
    for i, ep in enumerate(out):
        if layout_id(ep.layout) in taken:  # practically never: redraw it, knowing the others
            out[i] = maker.make(drafts[i].task, np.random.default_rng([seed, 3, i, 1]),
                                cluster=drafts[i].cluster, taken=taken)
        taken.add(layout_id(out[i].layout))
    return out


def _texts(drafts: list[_Draft], others: list[bool], seed: int) -> list[str]:
    """Utterances, with val and test ones redrawn off near-duplicates of earlier splits.

    A draft whose every redraw collides becomes deictic (with a pointing gesture): the deictic
    phrasings of each split share no content words with another split's. ``drafts`` is
    updated in place."""
    texts = [_utterance(d, np.random.default_rng([seed, 5, i, 0]), o)
             for i, (d, o) in enumerate(zip(drafts, others, strict=True))]
    index = TextIndex(t for t, d in zip(texts, drafts, strict=True) if d.split == "train")
    redrawn = 0
    for split in ("val", "test"):
        mine = [i for i, d in enumerate(drafts) if d.split == split]
        for i in mine:
            attempt = 0
            while index.hits(texts[i]):
                attempt += 1
                if attempt == _RETEXT and drafts[i].kind != "deictic":
                    drafts[i] = replace(drafts[i], kind="deictic", gesture=True)
                    others[i] = False
                elif attempt > 2 * _RETEXT:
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
    episodes = _episodes(drafts, maker, seed, progress, cfg.workers, cfg.engine,
                         cfg.address)
    others = [_says_other(d, ep, np.random.default_rng([seed, 4, i]), cfg.p_other)
              for i, (d, ep) in enumerate(zip(drafts, episodes, strict=True))]
    texts = _texts(drafts, others, seed)
    samples = []
    for i, (d, ep, text, other) in enumerate(zip(drafts, episodes, texts, others, strict=True)):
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
