"""Guided refinement: line-searched, time-smoothed gradient steps on the satisfaction surrogate.

:func:`refine` moves a batch of samples ``(B, T, d)`` (all K at once, vectorised) toward
satisfying their formula, inside the velocity and acceleration bounds, and as little as it
can. One step, for every sample still active:

1. the gradient of the soft robustness (:class:`~ltlkit.neural.evaluation.surrogate.Surrogate`
   at this step's temperature) with respect to the points, the start's row zeroed;
2. smoothed along time with a Gaussian kernel (``smooth_steps`` steps wide) and normalised so
   that its largest row moves one unit: a soft max puts almost all of the gradient on one
   step, and a one-step spike is what the acceleration bound cuts off, so the smoothing turns
   it into a bump the bounds let through;
3. a vectorised line search over ``step_size × LINE_SEARCH``: each candidate is projected onto
   the bounds (``projection="smoother"``: the OSQP smoother, one batch, the nearest
   trajectory within the per-axis bounds; ``"clamp"``: :func:`clamp_to_bounds`) and scored;
   each sample keeps the shortest candidate whose exact robustness reaches ``margin``, else
   its best one if that raises the score; if none does it stays and its step size halves
   (a step size never grows past ``step_size``: a long step overshoots, and overshooting is
   displacement).

The temperature is annealed geometrically from ``temperature[0]`` (a smooth, far-reaching
guide) to ``temperature[1]`` (close to the exact robustness). A sample is *done* once its exact
robustness (temperature 0, whose sign is the Monitor's verdict) reaches ``margin``: its points
then sit at least ``margin`` inside the regions it must reach and outside those it must avoid,
so points on a region's border (where the labelling flips) are not what certifies it. A sample
whose mean per-step distance from its raw self (``origin``) would exceed ``max_displacement``
stops there (it is no longer a refinement of that sample). ``accept`` (points ``(m, T, d)`` of
newly done samples → bool ``(m,)``, e.g. the exact Monitor) ends the whole batch at the first
step where it accepts one.
"""
from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Literal, Protocol

import numpy as np
import torch
from torch import Tensor

from ltlkit.errors import ConfigError
from ltlkit.synthesis import Smoother
from ltlkit.synthesis.smoother import motion_stats

__all__ = ["LINE_SEARCH", "Projection", "Refinement", "Robustness", "clamp_to_bounds", "refine"]

#: how a step is mapped back into the bounds (see :func:`refine`)
Projection = Literal["smoother", "clamp"]


class Robustness(Protocol):
    """What :func:`refine` needs of a surrogate (:class:`~ltlkit.neural.evaluation.surrogate.
    Surrogate` is one): robustness ``(B,)`` of points ``(B, T, d)`` at a given temperature."""

    def robustness(self, points: Tensor, *, temperature: float | None = None) -> Tensor: ...


#: step-size multipliers tried per step (vectorised line search)
LINE_SEARCH = (0.5, 1.0, 2.0)


@dataclass(frozen=True)
class Refinement:
    """What :func:`refine` returns: the refined points ``(B, T, d)``, the exact robustness
    before and after ``(B,)``, whether each sample moved, its mean per-step distance to its
    ``origin`` (``displacement``, workspace units), which samples reached the margin
    (``done``) and which of those ``accept`` accepted (``accepted``), and the steps taken."""

    points: np.ndarray
    before: np.ndarray
    after: np.ndarray
    moved: np.ndarray
    displacement: np.ndarray
    steps: int
    done: np.ndarray | None = None
    accepted: np.ndarray | None = None


def clamp_to_bounds(x: Tensor, *, dt: float, vmax: float, amax: float) -> Tensor:
    """Points ``(B, T, d)`` mapped into the per-axis (box) bounds, the start kept: each step's
    velocity is the previous one plus the clamped change (``|Δv| <= amax·dt``), clamped to
    ``|v| <= vmax``, and integrated from ``x[:, 0]``. A trajectory already inside the bounds is
    returned unchanged."""
    v = torch.diff(x, dim=1) / dt  # (B, T-1, d)
    out = [v[:, 0].clamp(-vmax, vmax)]
    dv = amax * dt
    for t in range(1, v.shape[1]):
        change = (v[:, t] - out[-1]).clamp(-dv, dv)
        out.append((out[-1] + change).clamp(-vmax, vmax))
    vel = torch.stack(out, dim=1)  # (B, T-1, d)
    return torch.cat([x[:, :1], x[:, :1] + torch.cumsum(vel * dt, dim=1)], dim=1)


def _kernel(width: float) -> Tensor | None:
    """A normalised Gaussian kernel ``(1, 1, k)`` of ``width`` steps (None: no smoothing)."""
    if width <= 0:
        return None
    half = max(1, math.ceil(3 * width))
    t = torch.arange(-half, half + 1, dtype=torch.float64)
    k = torch.exp(-0.5 * (t / width) ** 2)
    return (k / k.sum())[None, None]


def _smooth(g: Tensor, kernel: Tensor | None) -> Tensor:
    """``g (B, T, d)`` convolved along T (edges replicated)."""
    if kernel is None:
        return g
    B, T, d = g.shape
    flat = g.permute(0, 2, 1).reshape(B * d, 1, T)  # (B·d, 1, T)
    half = kernel.shape[-1] // 2
    padded = torch.nn.functional.pad(flat, (half, half), mode="replicate")
    return torch.nn.functional.conv1d(padded, kernel.to(g)).reshape(B, d, T).permute(0, 2, 1)


def _check(steps: int, temperature: tuple[float, float], max_displacement: float | None
           ) -> None:
    if isinstance(steps, bool) or not isinstance(steps, int) or steps < 0:
        raise ConfigError(f"steps must be an integer >= 0, got {steps!r}")
    if len(temperature) != 2 or not all(isinstance(t, (int, float)) and t >= 0
                                        for t in temperature):
        raise ConfigError(f"temperature must be (start, end), each >= 0, got {temperature!r}")
    if max_displacement is not None and not max_displacement > 0:
        raise ConfigError(f"max_displacement must be > 0 or None, got {max_displacement!r}")


def _schedule(temperature: tuple[float, float], steps: int) -> list[float]:
    """Geometric annealing from ``temperature[0]`` to ``temperature[1]`` over ``steps``."""
    hi, lo = float(temperature[0]), float(temperature[1])
    if steps <= 1 or hi == lo or lo == 0 or hi == 0:
        return [lo if steps <= 1 else hi] * max(steps - 1, 0) + [lo] * min(steps, 1)
    return [hi * (lo / hi) ** (k / (steps - 1)) for k in range(steps)]


def refine(points: np.ndarray, surrogate: Robustness, *, dt: float, vmax: float, amax: float,
           steps: int = 10, step_size: float = 0.03, margin: float = 0.02,
           temperature: tuple[float, float] = (0.01, 0.001), smooth_steps: float = 2.0,
           origin: np.ndarray | None = None, max_displacement: float | None = None,
           accept: Callable[[np.ndarray], np.ndarray] | None = None,
           projection: Projection = "smoother") -> Refinement:
    """Refine samples ``(B, T, d)`` on ``surrogate`` (see the module docstring).

    ``origin`` (default: ``points``) is what ``displacement`` and ``max_displacement`` are
    measured from. Samples whose exact robustness is at or above ``margin`` already are left
    as they are. Stops early once no sample is active, or at the first step ``accept``
    accepts a done sample.
    """
    _check(steps, temperature, max_displacement)
    if projection not in ("smoother", "clamp"):
        raise ConfigError(f"projection must be 'smoother' or 'clamp', got {projection!r}")
    start = torch.as_tensor(np.asarray(points, dtype=float), dtype=torch.float64)
    raw = start if origin is None else torch.as_tensor(np.asarray(origin, dtype=float),
                                                        dtype=torch.float64)
    exact = _scorer(surrogate, 0.0)
    x = start.clone()
    with torch.no_grad():
        before = exact(x)  # (B,)
    done = before >= margin  # (B,)
    active = ~done
    accepted = torch.zeros_like(done)
    moved = torch.zeros_like(done)
    rate = torch.full((x.shape[0],), float(step_size), dtype=torch.float64)  # (B,)
    kernel = _kernel(smooth_steps)
    project = _projector(projection, x.shape[1], dt, vmax, amax)
    taken = 0
    for tau in _schedule(temperature, steps):
        if not active.any():
            break
        idx = torch.nonzero(active).flatten()
        x_new, rate_new = _step(surrogate, x[idx], rate[idx], tau, kernel, project, margin,
                                exact)
        rate_new = rate_new.clamp_max(step_size)  # no growth: a long step overshoots
        x[idx], rate[idx] = x_new, rate_new
        moved[idx] = True
        taken += 1
        with torch.no_grad():
            rho = exact(x[idx])  # (m,)
            disp = torch.linalg.vector_norm(x[idx] - raw[idx], dim=-1).mean(-1)  # (m,)
        reached = rho >= margin
        within = disp <= max_displacement if max_displacement is not None \
            else torch.ones_like(reached)
        done[idx] = reached
        active[idx] = ~reached & within
        if accept is not None and (reached & within).any():
            newly = idx[reached & within]
            ok = torch.as_tensor(np.asarray(accept(x[newly].numpy()), dtype=bool))
            accepted[newly] = ok
            if ok.any():
                break
    with torch.no_grad():
        after = exact(x)
    disp = torch.linalg.vector_norm(x - raw, dim=-1).mean(-1)  # (B,)
    return Refinement(x.numpy(), before.numpy(), after.numpy(), moved.numpy(), disp.numpy(),
                      taken, done.numpy(), accepted.numpy() if accept is not None else None)


def _scorer(surrogate: Robustness, tau: float) -> Callable[[Tensor], Tensor]:
    """Robustness ``(B,)`` of points ``(B, T, d)`` at temperature ``tau``."""
    def score(x: Tensor) -> Tensor:
        return surrogate.robustness(x, temperature=tau)
    return score


def _projector(kind: Projection, T: int, dt: float, vmax: float, amax: float
               ) -> Callable[[Tensor], Tensor]:
    """Points ``(B, T, d)`` into the bounds: the exact Euclidean projection (the OSQP
    :class:`~ltlkit.synthesis.Smoother`, one batch: the nearest trajectory within the bounds,
    so a local correction stays local) or :func:`clamp_to_bounds` (velocities clamped and
    integrated: a clamp at one step shifts every later point)."""
    if kind == "clamp":
        return lambda x: clamp_to_bounds(x, dt=dt, vmax=vmax, amax=amax)
    smoother = Smoother(T, dt, vmax, amax)

    def project(x: Tensor) -> Tensor:
        pts = x.numpy()  # (B, T, d)
        speed, accel = motion_stats(pts, dt)
        out = (speed > vmax) | (accel > amax)  # (B,) a feasible one is its own projection
        if not out.any():
            return x
        pts = pts.copy()
        pts[out] = np.asarray(smoother.project(pts[out]).points)
        return torch.as_tensor(pts, dtype=x.dtype)
    return project


def _step(surrogate: Robustness, x: Tensor, rate: Tensor, tau: float, kernel: Tensor | None,
          project: Callable[[Tensor], Tensor], margin: float,
          exact: Callable[[Tensor], Tensor]) -> tuple[Tensor, Tensor]:
    """One line-searched step of ``m`` samples ``(m, T, d)`` at temperature ``tau``: the
    shortest candidate step whose exact robustness reaches ``margin``, else the candidate
    with the best soft robustness if it gains; returns the new points and per-sample step
    sizes ``(m,)``."""
    score = _scorer(surrogate, tau)
    x = x.detach().requires_grad_(True)
    rho = score(x)  # (m,)
    (grad,) = torch.autograd.grad(rho.sum(), x)
    with torch.no_grad():
        grad[:, 0] = 0.0  # the robot is where it is
        direction = _smooth(grad, kernel)
        direction[:, 0] = 0.0
        norm = torch.linalg.vector_norm(direction, dim=-1).amax(-1).clamp_min(1e-12)  # (m,)
        direction = direction / norm[:, None, None]
        factors = torch.as_tensor(LINE_SEARCH, dtype=x.dtype)  # (L,)
        m, L = x.shape[0], len(LINE_SEARCH)
        sizes = rate[None, :] * factors[:, None]  # (L, m)
        tries = x.detach()[None] + sizes[..., None, None] * direction[None]  # (L, m, T, d)
        tries = project(tries.reshape(L * m, *x.shape[1:]))
        scores = score(tries).reshape(L, m)  # (L, m)
        reach = exact(tries).reshape(L, m) >= margin  # (L, m)
        first = reach.to(torch.int8).argmax(0)  # (m,) the shortest step that reaches
        best = torch.where(reach.any(0), first, scores.argmax(0))  # (m,)
        gain = (scores[best, torch.arange(m)] > rho.detach()) | reach.any(0)
        picked = tries.reshape(L, m, *x.shape[1:])[best, torch.arange(m)]  # (m, T, d)
        new_x = torch.where(gain[:, None, None], picked, x.detach())
        new_rate = torch.where(gain, sizes[best, torch.arange(m)], rate / 2)
    return new_x, new_rate
