"""Episodes (dataset v2): one kitchen layout, referent, start and verified demonstration each.

:class:`EpisodeMaker` draws an episode for a task: a layout (:func:`.layouts.random_layout`,
never without the task's objects), the referent (when the task's object has distractor copies,
one instance at random: the one the speaker means), a start near one of the robot's start
clusters, a plan (:func:`ltlkit.synthesis.planner.plan`, cached by layout and start) in the
*planning view* of the layout (:func:`planning_view`: the other instances of the referent's class
do not count, so the plan goes to the referent), and a human-like variation of it:

- a speed profile (faster or slower in the middle) and, sometimes, a hesitation (the hand slows
  almost to a stop and goes on);
- a lateral detour and a smooth wobble, both faded out where a formula proposition changes (so
  region visits and avoidances are kept);
- the end point moved to a random point inside the goal region (the approach bends to it), and
  sometimes an overshoot past it and back.

Candidates at full, half and quarter variation are projected onto the velocity and acceleration
bounds by the smoother and checked by the Monitor in both the layout and its planning view (and
the bounds); the largest verified one is kept, else the verified plan itself. Nothing unverified
is returned. Everything is drawn from the generator passed in, so an episode is a pure function
of it.
"""
from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np

from ltlkit.errors import DataError, InfeasibleError, WorkspaceError
from ltlkit.neural.data.demonstrations import START_CLUSTERS, DemoGenerator
from ltlkit.neural.data.layouts import LayoutConfig, instances, layout_id, random_layout
from ltlkit.neural.data.tasks import Task
from ltlkit.region import Region
from ltlkit.workspace import Workspace

__all__ = ["Episode", "EpisodeMaker", "instance_at", "planning_view"]

log = logging.getLogger(__name__)

_SCALES = (1.0, 1.0, 0.5, 0.25)  # variation of the candidates tried per episode


@dataclass(frozen=True, eq=False)
class Episode:
    """One episode's layout and verified demonstration."""

    layout: Workspace
    referent: str  # the region the task's object means (e.g. "bowl_2")
    goal: str  # the region the demonstration ends in
    start: np.ndarray  # (2,)
    points: np.ndarray  # (T, 2), verified in the layout
    varied: bool  # False when the verified plan itself was kept


def planning_view(layout: Workspace, cls: str, referent: str) -> Workspace:
    """``layout`` where the instances of class ``cls`` other than ``referent`` no longer carry
    ``cls`` (renamed ``<name>_other``): a plan to ``cls`` in it goes to the referent."""
    regions = []
    for r in layout.regions:
        if r in instances(layout, cls) and r.name != referent:
            r = Region(f"{r.name}_other", r.kind, lo=r.lo, hi=r.hi, center=r.center,
                       radius=r.radius, vertices=r.vertices,
                       props=tuple(p for p in r.props if p != cls), color=r.color)
        regions.append(r)
    return Workspace(tuple(regions), bounds=layout.bounds, name=layout.name,
                     description=layout.description)


def instance_at(layout: Workspace, cls: str, point: np.ndarray) -> str:
    """The instance of ``cls`` containing ``point``, else the one whose centroid is nearest."""
    regions = instances(layout, cls)
    if not regions:
        raise WorkspaceError(f"layout {layout.name!r} has no {cls!r}")
    inside = [r for r in regions if bool(r.contains(point))]
    if inside:
        return inside[0].name
    return min(regions, key=lambda r: float(np.linalg.norm(r.centroid - point))).name


class EpisodeMaker:
    """Draws episodes for tasks; ``gen`` provides the config, the smoother and the plan cache."""

    def __init__(self, gen: DemoGenerator, layout: LayoutConfig | None = None, *,
                 tries: int = 6) -> None:
        self.gen = gen
        self.layout_config = layout or LayoutConfig()
        self.tries = tries

    def make(self, task: Task, rng: np.random.Generator, *, cluster: int,
             taken: frozenset[str] | set[str] = frozenset()) -> Episode:
        """An episode of ``task`` starting near ``START_CLUSTERS[cluster]``; a layout whose
        id is in ``taken`` is redrawn, as is one where the task has no plan."""
        reasons = []
        for _ in range(self.tries):
            layout = random_layout(rng, keep=task.formula.aps, config=self.layout_config)
            if layout_id(layout) in taken:
                continue
            try:
                return self._episode(task, layout, rng, cluster)
            except (InfeasibleError, DataError) as exc:
                reasons.append(str(exc).splitlines()[0])
                self.gen.stats["layouts_redrawn"] = self.gen.stats.get("layouts_redrawn", 0) + 1
        raise InfeasibleError(f"no episode of {task.label} in {self.tries} layouts", reasons)

    def _episode(self, task: Task, layout: Workspace, rng: np.random.Generator,
                 cluster: int) -> Episode:
        c = self.gen.config
        names = [r.name for r in instances(layout, task.object)]
        referent = str(names[int(rng.integers(len(names)))])
        view = planning_view(layout, task.object, referent) if len(names) > 1 else layout
        offset = rng.normal(0.0, c.start_jitter, 2)
        offset *= min(1.0, 0.035 / (np.linalg.norm(offset) + 1e-12))  # within the free disc
        start = np.round(np.asarray(START_CLUSTERS[cluster]) + offset, 4)
        g_view, g_full = self.gen.with_workspace(view), self.gen.with_workspace(layout)
        base = g_view.plan_points(task.template, tuple(start))  # (T, 2), verified in view
        if not g_full.satisfied(task.template, base[None])[0]:
            raise DataError(f"the plan of {task.label} fails in the full layout")
        goal = layout.region(instance_at(layout, task.goal, base[-1]))
        cand = self._vary(g_view, task.template, base, goal, rng)  # (b, T, 2)
        cand = self.gen.smoother.project(cand).points  # start kept, within the bounds
        lo, hi = (np.asarray(v) for v in layout.bounds)
        ok = (g_view.satisfied(task.template, cand) & g_full.satisfied(task.template, cand)
              & np.all((cand >= lo) & (cand <= hi), axis=(1, 2)))  # (b,)
        self.gen.stats["checked"] += len(cand)
        varied = bool(ok.any())
        points = cand[int(np.argmax(ok))] if varied else base
        if not varied:
            self.gen.stats["fallback_to_plan"] += 1
        end_goal = instance_at(layout, task.goal, points[-1])
        return Episode(layout, referent, end_goal, start, points, varied)

    def _vary(self, g: DemoGenerator, formula: str, base: np.ndarray, goal: Region,
              rng: np.random.Generator) -> np.ndarray:
        """Human-like candidates ``(b, T, 2)`` of ``base (T, 2)`` (see the module docstring)."""
        c = self.gen.config
        scale = np.array(_SCALES)[:, None]  # (b, 1)
        cols = g.columns(formula)
        keys = _key_steps(g.workspace.label(base)[:, cols])
        u = _progress(rng, scale, base.shape[0], c.hesitate)  # (b, T)
        path = np.stack([_warp(base, ub, keys) for ub in u])  # (b, T, 2)
        damp = g._damping(path, cols)[..., None]  # (b, T, 1): 0 where a proposition changes
        path = path + _lateral(rng, path, scale, c.detour, c.wobble) * damp
        # the end point moves inside the goal region; the final approach bends toward it
        inner = goal.sample(len(scale), rng)  # (b, 2)
        target = goal.centroid + rng.uniform(0.0, c.end_spread, scale.shape) * (
            inner - goal.centroid)
        t0 = _approach_start(g.workspace.label(path)[..., cols])  # (b,)
        path = path + _ramp(t0, base.shape[0])[..., None] * (
            (target - path[:, -1]) * scale)[:, None]
        path = path + _overshoot(rng, path, scale, c.overshoot)
        lo, hi = (np.asarray(v, dtype=float) for v in g.workspace.bounds)
        path[:, 0] = base[0]
        return np.clip(path, lo, hi)


def _progress(rng: np.random.Generator, scale: np.ndarray, T: int, hesitate: float
              ) -> np.ndarray:
    """The share of the path done at each step ``(b, T)``: the normalized integral of a positive
    speed with a profile (faster or slower mid-way) and, with probability ``hesitate``, a dip
    almost to a stop."""
    b = len(scale)
    s = np.linspace(0.0, 1.0, T)  # (T,)
    speed = 1 + rng.uniform(-0.3, 0.6, (b, 1)) * scale * np.sin(np.pi * s) ** 2  # (b, T)
    pause = (rng.random((b, 1)) < hesitate) * rng.uniform(0.5, 0.9, (b, 1))
    where, width = rng.uniform(0.2, 0.8, (b, 1)), rng.uniform(0.03, 0.08, (b, 1))
    speed *= 1 - np.minimum(1.0, 2 * scale) * pause * np.exp(-((s - where) / width) ** 2)
    speed = np.clip(speed, 0.05, None)
    u = np.concatenate([np.zeros((b, 1)), np.cumsum(speed[:, 1:] + speed[:, :-1], 1)], 1)
    return u / u[:, -1:]


def _lateral(rng: np.random.Generator, path: np.ndarray, scale: np.ndarray, detour: float,
             wobble: float) -> np.ndarray:
    """A detour (a bump across the path somewhere mid-way) plus a smooth wobble, ``(b, T, 2)``."""
    b, T = path.shape[:2]
    s, t = np.linspace(0.0, 1.0, T), np.arange(T)
    tang = np.gradient(path, axis=1)  # (b, T, 2)
    normal = np.stack([-tang[..., 1], tang[..., 0]], -1)
    normal /= np.linalg.norm(normal, axis=-1, keepdims=True) + 1e-12
    centre, sigma = rng.uniform(0.25, 0.75, (b, 1)) * (T - 1), rng.uniform(3, 8, (b, 1))
    amp = rng.normal(0.0, detour, (b, 1)) * scale
    bump = (amp * np.exp(-((t - centre) / sigma) ** 2))[..., None] * normal
    k = np.arange(1, 4)  # sine modes vanishing at both ends
    coef = rng.normal(0.0, wobble, (b, 3, 2)) * scale[..., None] / k[None, :, None]
    return bump + np.einsum("tk,bkd->btd", np.sin(np.pi * s[:, None] * k[None]), coef)


def _ramp(t0: np.ndarray, T: int) -> np.ndarray:
    """Smoothstep weights ``(b, T)``: 0 up to step ``t0 (b,)``, rising to 1 at the last step."""
    t = np.arange(T)
    r = np.clip((t[None] - t0[:, None]) / np.maximum(T - 1 - t0[:, None], 1), 0, 1)
    return 3 * r**2 - 2 * r**3


def _overshoot(rng: np.random.Generator, path: np.ndarray, scale: np.ndarray, most: float
               ) -> np.ndarray:
    """For about half the paths, a push past the end along the approach over the last 4-8
    steps and back (zero at the end), up to ``most``; ``(b, T, 2)``."""
    b, T = path.shape[:2]
    t = np.arange(T)
    heading = path[:, -1] - path[:, -6]
    heading /= np.linalg.norm(heading, axis=-1, keepdims=True) + 1e-12
    last = rng.integers(4, 9, (b, 1))
    bump = np.where(t >= T - 1 - last, np.sin(np.pi * (t - (T - 1 - last)) / last), 0.0)
    beta = rng.uniform(0.0, most, (b, 1)) * (rng.random((b, 1)) < 0.5) * scale
    return (beta * bump)[..., None] * heading[:, None]


def _key_steps(labels: np.ndarray) -> np.ndarray:
    """Steps of ``labels (T, k)`` next to a change of a formula proposition, with both ends."""
    T = len(labels)
    change = np.flatnonzero((labels[1:] != labels[:-1]).any(-1))  # change between i and i + 1
    return np.unique(np.concatenate([[0, T - 1], change, change + 1]))


def _warp(base: np.ndarray, u: np.ndarray, keys: np.ndarray) -> np.ndarray:
    """``base (T, d)`` re-timed by the progress ``u (T,)`` (0 → 1, increasing) so that every
    key step of ``base`` still falls on a step: a visit of one sample is never skipped."""
    T = len(base)
    # the new step of each key: where the re-timed progress reaches it, kept strictly increasing
    new = np.round(np.interp(keys / (T - 1), u, np.arange(T))).astype(int)
    for i in range(1, len(new)):
        new[i] = max(new[i], new[i - 1] + 1)
    for i in range(len(new) - 1, -1, -1):
        new[i] = min(new[i], T - 1 - (len(new) - 1 - i))
    new[0] = 0
    for i in range(1, len(new)):
        new[i] = max(new[i], new[i - 1] + 1)
    idx = np.arange(T)
    phi = u * (T - 1)  # (T,) the old (fractional) step reached at each new step
    # shift phi so that it passes through (new step, key) exactly, keeping its local shape
    old = phi + np.interp(idx, new, keys - phi[new])
    old = np.clip(np.maximum.accumulate(old), 0, T - 1)
    return np.stack([np.interp(old, idx, base[:, k]) for k in range(base.shape[1])], -1)


def _approach_start(labels: np.ndarray) -> np.ndarray:
    """Per trajectory ``labels (b, T, k)``: the first step of the free stretch (no formula
    proposition true) just before the final run of labels, else the final run's start."""
    b = labels.shape[0]
    out = np.zeros(b, dtype=int)
    for i in range(b):
        change = np.flatnonzero((labels[i, 1:] != labels[i, :-1]).any(-1)) + 1
        final = int(change[-1]) if len(change) else 0
        prev = int(change[-2]) if len(change) > 1 else 0
        out[i] = prev if not labels[i, final - 1].any() else final
    return out
