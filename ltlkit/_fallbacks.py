"""The stages of :func:`ltlkit.generate` after the generator's own samples: keep-in-cell repair
(``"repaired"``), pulling samples toward the product-automaton plan (``"blended"``) and the
plan itself (``"planner"``), with what every stage shares (:class:`Job`, :class:`Found`).

Each stage returns a :class:`Found` or None, adding its reason to ``reasons``; only
:func:`ltlkit.generate` certifies what it returns.
"""
from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Literal

import numpy as np

from ltlkit._types import Semantics
from ltlkit.errors import InfeasibleError, LtlkitError
from ltlkit.formula import Formula
from ltlkit.trajectory import Trajectory
from ltlkit.workspace import Workspace

__all__ = ["BLEND_WEIGHTS", "SOURCES", "Found", "Job", "Source", "blend", "distance",
           "plan_itself", "plan_route", "repair", "why"]

#: where a certified trajectory came from, in the order :func:`generate` tries them:
#: ``"generator"`` a sample as drawn (after smoothing onto the bounds), ``"refined"`` a sample
#: after guided gradient steps on the satisfaction surrogate, ``"repaired"`` a sample through
#: keep-in-cell repair (:func:`ltlkit.synthesis.project`), ``"blended"`` a sample pulled toward
#: the plan (``(1 - w)·sample + w·plan``; ``Generation.blend_weight`` is ``w``), ``"planner"``
#: the product-automaton plan itself.
Source = Literal["generator", "refined", "repaired", "blended", "planner"]
SOURCES: tuple[str, ...] = ("generator", "refined", "repaired", "blended", "planner")


@dataclass(frozen=True)
class Job:
    """What every stage needs: the formula, the workspace and the bounds."""

    formula: Formula
    ws: Workspace
    vmax: float
    amax: float
    dt: float
    semantics: Semantics


@dataclass(frozen=True)
class Found:
    """A stage's verified candidate."""

    trajectory: Trajectory
    source: Source
    rounds: int
    statuses: tuple[str, ...]
    blend_weight: float | None = None
    displacement: float | None = None  # mean per-step distance from the raw sample


def distance(a: np.ndarray, b: np.ndarray) -> float:
    """Mean per-step distance between two trajectories ``(T, d)``."""
    return float(np.linalg.norm(a - b, axis=-1).mean())


def repair(job: Job, samples: np.ndarray, origin: np.ndarray, counts: dict[str, int],
            timings: dict[str, float], reasons: list[str], *, tries: int = 3) -> Found | None:
    """Keep-in-cell repair of the samples that satisfy the formula as drawn (closest to the
    mean first): project() keeps a sample's labels, so it cannot fix a violating one.
    ``origin[i]`` is the raw sample that ``samples[i]`` came from (itself, or before
    refinement)."""
    from ltlkit.monitor import Monitor
    from ltlkit.synthesis import project

    t0 = time.perf_counter()
    monitor = Monitor(job.formula, job.semantics, aps=job.ws.aps)
    raw_ok = monitor.check_batch(job.ws.label(samples)).satisfied  # (n,)
    if not raw_ok.any():
        reasons.append("repair: no sample satisfies the formula as drawn, and keep-in-cell "
                       "repair only keeps a satisfying sample's labels; skipped")
        return None
    dist = np.linalg.norm(samples - samples.mean(axis=0), axis=-1).mean(axis=-1)  # (n,)
    order = np.argsort(np.where(raw_ok, dist, np.inf))[:int(raw_ok.sum())]
    found = None
    for index in order[:tries]:
        counts["repair_tries"] += 1
        try:  # project() returns a certified trajectory or raises
            projection = project(samples[index], job.formula, job.ws, vmax=job.vmax,
                                 amax=job.amax, dt=job.dt, semantics=job.semantics)
        except InfeasibleError as exc:
            reasons.append(f"repair of sample {int(index)}: {why(exc)}")
            continue
        found = Found(projection.trajectory, "repaired", int(projection.rounds),
                       projection.certificate.solver_statuses,
                       displacement=distance(projection.trajectory.points, origin[index]))
        break
    timings["repair"] = time.perf_counter() - t0
    return found


def plan_route(job: Job, start: np.ndarray, horizon: int, timings: dict[str, float],
               reasons: list[str]) -> Trajectory | None:
    """The product-automaton planner's trajectory (monitor-checked; under lasso semantics it
    may be a real cycle, ``loop`` set), or None."""
    from ltlkit.synthesis import plan

    t0 = time.perf_counter()
    try:
        planned = plan(job.formula, job.ws, start, semantics=job.semantics, horizon=horizon,
                       dt=job.dt)
    except LtlkitError as exc:
        reasons.append(f"planner: {exc}")
        return None
    finally:
        timings["plan"] = time.perf_counter() - t0
    return planned.trajectory


#: weights tried when pulling generator samples toward the plan (0 = sample, 1 = plan)
BLEND_WEIGHTS = (0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9)


def blend(job: Job, samples: np.ndarray, origin: np.ndarray, plan: Trajectory,
           counts: dict[str, int], timings: dict[str, float], reasons: list[str], *,
           top: int = 4) -> Found | None:
    """Repair by pulling the best samples toward the plan: ``(1 - w)·y + w·plan`` for
    increasing ``w``, smoothed and checked in one batch; the smallest ``w`` that verifies
    keeps the most of the generator's motion. Not for a plan that is a real cycle (the
    samples have no loop to blend with)."""
    from ltlkit.monitor import Monitor
    from ltlkit.synthesis import Smoother

    if plan.loop is not None and plan.loop < plan.T - 1:
        reasons.append("blend toward the plan: skipped, the plan is a cycle "
                       f"(loop at step {plan.loop}) and the samples are not")
        return None
    route = np.asarray(plan.points, dtype=float)                     # (T, d)
    t0 = time.perf_counter()
    order = np.argsort(np.linalg.norm(samples - samples.mean(axis=0), axis=-1).mean(axis=-1))
    picked = samples[order[:top]]                                    # (k, T, d)
    w = np.asarray(BLEND_WEIGHTS)[:, None, None, None]               # (W, 1, 1, 1)
    blends = ((1 - w) * picked[None] + w * route[None, None]).reshape(-1, *route.shape)
    smoothed = Smoother(route.shape[0], job.dt, job.vmax, job.amax).project(blends)
    points = np.asarray(smoothed.points)                             # (W·k, T, d)
    monitor = Monitor(job.formula, job.semantics, aps=job.ws.aps)
    ok = monitor.check_batch(job.ws.label(points)).satisfied
    timings["blend"] = time.perf_counter() - t0
    if not ok.any():
        reasons.append(f"blend toward the plan: no weight up to {BLEND_WEIGHTS[-1]} verified")
        return None
    best = int(np.argmax(ok))  # weights ascend, so the first hit is the smallest weight
    weight = BLEND_WEIGHTS[best // len(picked)]
    counts["blend_weight_pct"] = round(100 * weight)
    status = smoothed.statuses[best] if len(smoothed.statuses) > best else smoothed.status
    return Found(Trajectory(points[best], dt=job.dt), "blended", 0, (f"osqp:{status}",),
                  blend_weight=float(weight),
                  displacement=distance(points[best], origin[order[best % len(picked)]]))


def plan_itself(job: Job, route: Trajectory, timings: dict[str, float],
          reasons: list[str]) -> Found | None:
    """The plan itself (its loop kept), projected onto the bounds by the verify-and-repair
    loop."""
    from ltlkit.synthesis import project

    t0 = time.perf_counter()
    try:  # project() returns a certified trajectory or raises
        projection = project(route, job.formula, job.ws, vmax=job.vmax, amax=job.amax,
                             dt=job.dt, semantics=job.semantics)
    except InfeasibleError as exc:
        reasons.append(f"planner + smoothing: {why(exc)}")
        return None
    except LtlkitError as exc:
        reasons.append(f"planner + smoothing: {exc}")
        return None
    finally:
        timings["plan_smooth"] = time.perf_counter() - t0
    return Found(projection.trajectory, "planner", int(projection.rounds),
                  projection.certificate.solver_statuses)


def why(exc: InfeasibleError) -> str:
    """An InfeasibleError on one line: its message and its last reason (what failed last)."""
    head = str(exc).splitlines()[0]
    return f"{head} [{exc.reasons[-1].splitlines()[0]}]" if exc.reasons else head
