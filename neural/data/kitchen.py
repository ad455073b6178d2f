"""The embedded kitchen dataset: instructions, gestures, scenes and verified demonstrations.

``KitchenDataset.build(n, seed)`` makes ``n`` samples of synthetic participants cooking the
NatSGLD soup: each participant has a speaking style (:mod:`.phrasing`) and sessions that walk
through the storyline, one to three utterances per task (later ones may refer back: "now chop
it"). Each sample has the instruction, the task's formula, a demonstration of 50 steps
(planner + smoother + variation, every one verified by the Monitor), usually a synthetic
gesture (:mod:`.gestures`), and, when an :class:`~ltlkit.neural.data.embeddings.Embedder` is
given, the speech embedding.

Version 2 (the default, :mod:`.episode_dataset`): every sample is an episode in its own kitchen
layout (:mod:`.layouts`) with a top-down scene image (:mod:`.scenes`), a gesture computed from
that layout's geometry, and a demonstration planned in it; the splits are by layout, speaker and
phrasing at once (val and test have their own held-out phrasings, no near-duplicates across
splits). Version 1 (``DatasetConfig(version=1)``): the fixed kitchen, split by speaker, test
speakers also using the held-out phrasings. Everything is deterministic from ``seed``.
"""
from __future__ import annotations

import logging
import time
from collections import defaultdict
from collections.abc import Iterator
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import TYPE_CHECKING, Literal

import numpy as np

from ltlkit import _progress
from ltlkit.errors import ConfigError, DataError, InfeasibleError
from ltlkit.neural.data.demonstrations import START_CLUSTERS, DemoConfig, DemoGenerator
from ltlkit.neural.data.episode_dataset import build_episodes
from ltlkit.neural.data.gestures import synth_gesture
from ltlkit.neural.data.layouts import LayoutConfig, layout_id
from ltlkit.neural.data.phrasing import SpeakerStyle, render
from ltlkit.neural.data.sample import Sample
from ltlkit.neural.data.tasks import TASKS, Task
from ltlkit.workspace import Workspace

if TYPE_CHECKING:  # pragma: no cover
    from ltlkit.neural.data.embeddings import Embedder

__all__ = ["SPLITS", "DatasetConfig", "KitchenDataset", "Sample"]

log = logging.getLogger(__name__)

Split = Literal["train", "val", "test"]
SPLITS: tuple[Split, ...] = ("train", "val", "test")


@dataclass(frozen=True)
class DatasetConfig:
    """Options of :meth:`KitchenDataset.build`."""

    participants: int = 20  # synthetic speakers
    fractions: tuple[float, float, float] = (0.7, 0.15, 0.15)  # train / val / test speakers
    p_gesture: float = 0.8  # fraction of samples with a gesture
    utterances_per_task: tuple[int, int] = (1, 3)  # min, max per task in a session
    tasks_per_session: tuple[int, int] = (4, 28)  # consecutive storyline tasks per session
    demo: DemoConfig = field(default_factory=DemoConfig)  # demonstration options
    # 2: episodes, each in its own layout, split by layout, speaker and phrasing
    # (:mod:`.episode_dataset`); 1: the fixed kitchen, split by speaker only
    version: Literal[1, 2] = 2
    layout: LayoutConfig = field(default_factory=LayoutConfig)  # v2: random layouts
    p_deictic: float = 0.15  # v2: share of deictic utterances ("chop that one", pointing)
    p_other: float = 0.5  # v2: "the other bowl" when the referent is a copy not nearest
    p_iconic: float = 0.25  # v2: share of (non-deictic) gestures that mime the motion
    p_scene: float = 1.0  # v2: share of samples with a scene image
    observed: int = 10  # v2: H, the observed history length (predict the other 50 - H)
    workers: int = 1  # v2: processes drawing episodes (the samples do not depend on it)
    # v2: where the episodes are drawn: "local" (here, or in ``workers`` processes) or "ray"
    # (Ray tasks on the cluster at ``address``; the samples are the same)
    engine: Literal["local", "ray"] = "local"
    address: str | None = None  # with engine="ray": the cluster (None: RAY_ADDRESS or local)

    def __post_init__(self) -> None:
        if self.version not in (1, 2):
            raise ConfigError(f"DatasetConfig.version must be 1 or 2, got {self.version!r}")
        if isinstance(self.workers, bool) or not isinstance(self.workers, int) \
                or self.workers < 1:
            raise ConfigError(f"DatasetConfig.workers must be an integer >= 1, "
                              f"got {self.workers!r}")
        if self.engine not in ("local", "ray"):
            raise ConfigError(f"DatasetConfig.engine must be 'local' or 'ray', "
                              f"got {self.engine!r}")
        if self.address is not None and self.engine != "ray":
            raise ConfigError("DatasetConfig.address goes with engine='ray'")
        if self.engine == "ray" and self.version != 2:
            raise ConfigError("DatasetConfig(engine='ray') draws v2 episodes; version 1 has "
                              "no per-sample episodes to distribute")
        for key in ("p_deictic", "p_other", "p_iconic", "p_scene"):
            if not 0 <= getattr(self, key) <= 1:
                raise ConfigError(f"DatasetConfig.{key} must be in [0, 1]")
        if isinstance(self.observed, bool) or not isinstance(self.observed, int) \
                or not 1 <= self.observed < self.demo.steps:
            raise ConfigError(f"DatasetConfig.observed must be an integer in "
                              f"1..{self.demo.steps - 1}, got {self.observed!r}")
        if self.participants < 3:
            raise ConfigError("DatasetConfig.participants must be >= 3 (one per split)")
        if len(self.fractions) != 3 or min(self.fractions) <= 0:
            raise ConfigError("DatasetConfig.fractions must be three positive numbers")
        if not 0 <= self.p_gesture <= 1:
            raise ConfigError("DatasetConfig.p_gesture must be in [0, 1]")
        lo, hi = self.utterances_per_task
        if not 1 <= lo <= hi:
            raise ConfigError("DatasetConfig.utterances_per_task must satisfy 1 <= min <= max")
        lo, hi = self.tasks_per_session
        if not 1 <= lo <= hi <= len(TASKS):
            raise ConfigError(f"DatasetConfig.tasks_per_session must be within 1..{len(TASKS)}")


@dataclass(frozen=True)
class _Draft:
    task: Task
    text: str
    participant: str
    session: str
    cluster: int
    gesture: bool


def _split_participants(names: list[str], fractions: tuple[float, float, float],
                        rng: np.random.Generator) -> dict[str, tuple[str, ...]]:
    order = [names[i] for i in rng.permutation(len(names))]
    total = sum(fractions)
    n_val = max(1, round(len(names) * fractions[1] / total))
    n_test = max(1, round(len(names) * fractions[2] / total))
    n_train = len(names) - n_val - n_test
    return {"train": tuple(sorted(order[:n_train])),
            "val": tuple(sorted(order[n_train:n_train + n_val])),
            "test": tuple(sorted(order[n_train + n_val:]))}


def _drafts(n: int, cfg: DatasetConfig, rng: np.random.Generator,
            splits: dict[str, tuple[str, ...]]) -> list[_Draft]:
    """The text side of ``n`` samples: sessions of participants walking the storyline."""
    names = [p for s in SPLITS for p in splits[s]]
    styles = {p: SpeakerStyle.sample(rng) for p in sorted(names)}
    test = set(splits["test"])
    sessions: dict[str, int] = defaultdict(int)
    out: list[_Draft] = []
    while len(out) < n:
        pid = names[int(rng.integers(len(names)))]
        sessions[pid] += 1
        sid = f"{pid}-s{sessions[pid]}"
        length = int(rng.integers(cfg.tasks_per_session[0], cfg.tasks_per_session[1] + 1))
        # a window of the storyline, clipped at both ends: every task equally likely
        first = int(rng.integers(1 - length, len(TASKS)))
        length, first = length + min(first, 0), max(first, 0)
        cluster = int(rng.integers(len(START_CLUSTERS)))
        for t in TASKS[first:first + length]:
            for k in range(int(rng.integers(cfg.utterances_per_task[0],
                                            cfg.utterances_per_task[1] + 1))):
                text = render(t, rng, styles[pid], split="all" if pid in test else "train",
                              allow_reference=k > 0 or t.index > first)
                out.append(_Draft(t, text, pid, sid, cluster, rng.random() < cfg.p_gesture))
                if len(out) == n:
                    return out
            cluster = int(rng.integers(len(START_CLUSTERS))) if rng.random() < 0.3 else cluster
    return out


class KitchenDataset:
    """Samples of the embedded kitchen dataset with a split of participants."""

    def __init__(self, samples: list[Sample], splits: dict[str, tuple[str, ...]], *,
                 seed: int, config: DatasetConfig, stats: dict[str, float] | None = None) -> None:
        self.samples = samples
        self.splits = splits
        self.seed = seed
        self.config = config
        self.stats = dict(stats or {})

    def __len__(self) -> int:
        return len(self.samples)

    def __iter__(self) -> Iterator[Sample]:
        return iter(self.samples)

    def __getitem__(self, i: int) -> Sample:
        return self.samples[i]

    def __repr__(self) -> str:
        sizes = ", ".join(f"{s} {len(self.split(s))}" for s in SPLITS)
        return f"KitchenDataset(n={len(self)}, seed={self.seed}, {sizes})"

    def split(self, name: Split) -> list[Sample]:
        """Samples of the participants in split ``name`` ("train", "val", "test"); in v2 also
        the split of their layouts and phrasings (``Sample.split``)."""
        if name not in SPLITS:
            raise ConfigError(f"split must be one of {SPLITS}, got {name!r}")
        members = set(self.splits[name])
        return [s for s in self.samples if s.participant in members]

    @property
    def layouts(self) -> dict[str, set[str]]:
        """Layout ids per split."""
        return {name: {s.layout_id for s in self.split(name)} for name in SPLITS}

    def with_speech(self, embedder: Embedder) -> KitchenDataset:
        """A copy whose samples carry speech embeddings from ``embedder``."""
        emb = embedder.encode([s.instruction for s in self.samples])  # (N, E)
        samples = [replace(s, speech=e) for s, e in zip(self.samples, emb, strict=True)]
        return KitchenDataset(samples, self.splits, seed=self.seed, config=self.config,
                              stats=self.stats)

    @classmethod
    def build(cls, n: int, seed: int = 0, *, config: DatasetConfig | None = None,
              embedder: Embedder | None = None, workspace: Workspace | str | Path = "kitchen",
              plan_cache: str | Path | None = None, progress: bool = False) -> KitchenDataset:
        """Build ``n`` samples deterministically from ``seed`` (see the module docstring).

        ``embedder`` adds speech embeddings; ``plan_cache`` keeps plans on disk between runs;
        ``progress`` reports progress over (task, start) groups (a bar on a terminal, a few
        lines in a log: :func:`ltlkit._progress.progress`).
        """
        if n < 1:
            raise ConfigError(f"KitchenDataset.build needs n >= 1, got {n}")
        cfg = config or DatasetConfig()
        t0 = time.perf_counter()
        rng = np.random.default_rng(seed)
        names = [f"K{i + 1:02d}" for i in range(cfg.participants)]
        splits = _split_participants(names, cfg.fractions, rng)
        gen = DemoGenerator(workspace, cfg.demo, cache_dir=plan_cache)
        if cfg.version == 2:
            if gen.workspace != Workspace.kitchen():
                raise ConfigError("DatasetConfig(version=2) lays out the embedded kitchen; "
                                  "use version=1 for another workspace")
            samples = build_episodes(n, seed, cfg, gen, splits, rng, progress=progress)
        else:
            drafts = _drafts(n, cfg, rng, splits)
            trajs = _demonstrations(drafts, gen, seed, progress)
            g_rng = np.random.default_rng([seed, 1])
            split_of = {p: name for name in SPLITS for p in splits[name]}
            samples = [_sample(i, d, pts, gen, g_rng, split_of[d.participant])
                       for i, (d, pts) in enumerate(zip(drafts, trajs, strict=True))]
        stats = {**gen.stats, "build_seconds": round(time.perf_counter() - t0, 3)}
        data = cls(samples, splits, seed=seed, config=cfg, stats=stats)
        log.info("built %r in %.1f s (%s)", data, stats["build_seconds"], gen.stats)
        return data.with_speech(embedder) if embedder is not None else data

    def summary(self) -> dict[str, object]:
        """Counts per split, task and source; build statistics."""
        per_task: dict[str, int] = defaultdict(int)
        for s in self.samples:
            per_task[s.task] += 1
        return {"n": len(self), "seed": self.seed,
                "splits": {s: {"participants": list(self.splits[s]),
                               "samples": len(self.split(s))}
                       for s in SPLITS},
                "tasks": {t.label: per_task[t.label] for t in TASKS},
                "layouts": {s: len(v) for s, v in self.layouts.items()},
                "referential": {k: sum(s.referential == k for s in self.samples)
                                for k in ("session", "deictic", "scene")},
                "with_scene": sum(s.scene is not None for s in self.samples),
                "with_gesture": sum(s.gesture is not None for s in self.samples),
                "with_speech": sum(s.speech is not None for s in self.samples),
                "verified_demonstrations": sum(s.trajectory is not None for s in self.samples),
                "stats": dict(self.stats)}


def _demonstrations(drafts: list[_Draft], gen: DemoGenerator, seed: int,
                    progress: bool) -> list[np.ndarray]:
    """One verified trajectory ``(T, 2)`` per draft, generated per (task, cluster) group."""
    groups: dict[tuple[int, int], list[int]] = defaultdict(list)
    for i, d in enumerate(drafts):
        groups[(d.task.index, d.cluster)].append(i)
    out: list[np.ndarray | None] = [None] * len(drafts)
    for key in _progress.progress(sorted(groups), desc="demonstrations", unit="group",
                                  enabled=progress):
        idx = groups[key]
        task = TASKS[key[0]]
        rng = np.random.default_rng([seed, 2, *key])
        pts = None
        reasons = []
        # the drafted start first, then the other clusters (a plan may fail from one start)
        for c in [key[1]] + [c for c in range(len(START_CLUSTERS)) if c != key[1]]:
            try:
                pts = gen.variations(task.template, START_CLUSTERS[c], len(idx), rng)  # (b, T, 2)
                break
            except InfeasibleError as exc:
                reasons.append(f"from {START_CLUSTERS[c]}: {str(exc).splitlines()[0]}")
                gen.stats["start_changed"] = gen.stats.get("start_changed", 0) + len(idx)
                log.info("no plan for %s from %s; trying another start", task.label,
                         START_CLUSTERS[c])
        if pts is None:
            raise InfeasibleError(f"no demonstration for task {task.label}", reasons)
        for i, p in zip(idx, pts, strict=True):
            out[i] = p
    if any(p is None for p in out):
        raise DataError("internal: a sample got no demonstration")
    return out  # type: ignore[return-value]


def _target(task: Task, gen: DemoGenerator) -> np.ndarray:
    """The point a gesture refers to: the centre of the task object's region."""
    r = gen.workspace.region(task.object)
    if getattr(r, "center", None) is not None:
        return np.asarray(r.center, dtype=float)
    if getattr(r, "vertices", None) is not None:
        return np.asarray(r.vertices, dtype=float).mean(0)
    return (np.asarray(r.lo, dtype=float) + np.asarray(r.hi, dtype=float)) / 2


def _sample(i: int, d: _Draft, pts: np.ndarray, gen: DemoGenerator,
            rng: np.random.Generator, split: Split) -> Sample:
    from ltlkit.trajectory import Trajectory

    gesture = synth_gesture(_target(d.task, gen), rng) if d.gesture else None
    return Sample(instruction=d.text, task=d.task.label, action=d.task.action,
                  object=d.task.object, formula=d.task.formula,
                  trajectory=Trajectory(pts, dt=gen.config.dt), gesture=gesture,
                  participant=d.participant, session=d.session, source="kitchen",
                  uid=f"kitchen:{i}", workspace=gen.workspace,
                  layout_id=layout_id(gen.workspace), split=split, referent=d.task.object)
