"""Project trajectories onto velocity and acceleration bounds.

:class:`Smoother` is the facade: one configuration ``(T, dt, vmax, amax, norm, jerk_weight,
loop)``, a backend set up once per dimension ``d`` and reused for every trajectory (only the
vectors change between solves). ``norm="box"`` solves a QP with OSQP
(:mod:`ltlkit.synthesis.smoother_box`), plain problems by default with a batched numpy exact
solver (:mod:`ltlkit.synthesis.smoother_exact`); ``norm="l2"`` an NLP with CasADi + IPOPT
(:mod:`ltlkit.synthesis.smoother_l2`; CasADi is imported only when one is built). The pieces
both share -- :class:`SmootherConfig`, :class:`SmoothResult`, :class:`CellConstraint`,
:func:`motion_stats` and the feasibility checks -- live in :mod:`.smoother_base` and are
re-exported here.

Velocity and acceleration are finite differences, exactly as in the CVXPY baseline:
``v_t = (x[t+1] - x[t]) / dt`` (T-1 of them) and ``a_t = (x[t+2] - 2 x[t+1] + x[t]) / dt**2``
(T-2 of them). ``loop=k`` smooths periodically: the last point steps back to ``x[k]`` and the
bounds hold across that seam too (:mod:`.smoother_base`). Every returned trajectory is checked
against the bounds (to 1e-9 relative); a solver answer that is slightly outside them is
repaired (re-solve with tighter tolerance, then an exact feasibility-restoring scaling about
the start point) and never reported as a clean "solved" with a broken bound.
"""
from __future__ import annotations

import logging
import threading
import time
from collections.abc import Sequence
from typing import Any

import numpy as np

from ltlkit.errors import ConfigError, InfeasibleError, InternalError, TrajectoryError

from .smoother_base import (
    BOUND_RTOL,
    COORD_MAX,
    STATUSES,
    CellConstraint,
    Norm,
    Pins,
    SmootherConfig,
    SmoothResult,
    Solver,
    motion_stats,
    restore_feasibility,
    within_bounds,
)
from .smoother_box import BoxQP
from .smoother_exact import numpy_applies, solve_numpy
from .smoother_l2 import L2NLP

__all__ = [
    "STATUSES",
    "CellConstraint",
    "Norm",
    "SmoothResult",
    "Smoother",
    "SmootherConfig",
    "motion_stats",
    "restore_feasibility",
    "within_bounds",
]

log = logging.getLogger(__name__)


class Smoother:
    """Project trajectories onto velocity/acceleration bounds, keeping the start point.

    ``Smoother(T, dt, vmax, amax, *, norm="box"|"l2", jerk_weight=0.0, solver="auto",
    loop=None)``; then ``project(y)`` for ``y (T, d)`` or a batch ``(B, T, d)``. ``loop=k``
    smooths periodically: the last point steps back to ``y[k]`` and the bounds hold across
    that seam (a trajectory given with a loop must have this one). The backend for each ``d`` is
    set up once and reused; see :class:`~ltlkit.synthesis.smoother_box.BoxQP` and
    :class:`ltlkit.synthesis.smoother_l2.L2NLP` for the problems solved. For the box norm,
    ``solver`` picks between OSQP, the batched numpy exact solver
    (:mod:`~ltlkit.synthesis.smoother_exact`) and the compiled exact kernel for plain problems
    (no pins, no cells, ``jerk_weight=0``, no loop): all solve the same QP and every result is
    checked against the bounds; see :data:`Solver`. Settings outside the documented ranges
    (:meth:`SmootherConfig.check_ranges`) raise :class:`ConfigError` naming the field.
    """

    def __init__(self, T: int, dt: float, vmax: float, amax: float, *, norm: Norm = "box",
                 jerk_weight: float = 0.0, eps: float = 1e-3, solver: Solver = "auto",
                 loop: int | None = None) -> None:
        config = SmootherConfig(T, float(dt), float(vmax), float(amax), norm,
                                float(jerk_weight), float(eps), solver, loop)
        config.check_ranges()
        self._setup(config)

    @classmethod
    def from_config(cls, config: SmootherConfig) -> Smoother:
        """A smoother for ``config`` as it is, not held to the ranges again (for a backend
        that derives one from a checked config: the l2 backend's inner box smoother has the
        bounds divided by sqrt(d), which may fall just below :data:`BOUND_RANGE`)."""
        smoother = cls.__new__(cls)
        smoother._setup(config)
        return smoother

    def _setup(self, config: SmootherConfig) -> None:
        self.config = config
        self._backends: dict[tuple[Any, ...], Any] = {}
        self._lock = threading.Lock()  # OSQP and CasADi solver objects are not thread-safe

    def __repr__(self) -> str:
        c = self.config
        loop = "" if c.loop is None else f", loop={c.loop}"
        return (f"Smoother(T={c.T}, dt={c.dt}, vmax={c.vmax}, amax={c.amax}, norm={c.norm!r}, "
                f"jerk_weight={c.jerk_weight}{loop})")

    def _backend(self, d: int, cells: tuple[CellConstraint, ...], pins: Pins) -> Any:
        pinned = (pins.start_velocity is not None, pins.end is not None,
                  pins.end_velocity is not None)
        key = (d, pinned, hash(tuple((c.step, c.A.tobytes(), c.b.tobytes(), c.slack)
                                     for c in cells)))
        if key not in self._backends:
            if len(self._backends) > 8:  # keep the plain backends, drop old cell variants
                self._backends = {k: v for k, v in self._backends.items() if k[2] == hash(())}
            if self.config.norm == "box":
                self._backends[key] = BoxQP(self.config, d, cells, pinned[1])
            else:
                self._backends[key] = L2NLP(self.config, d, cells, pinned)
        return self._backends[key]

    def project(self, y: Any, *, start_velocity: Any = None, end: Any = None,
                end_velocity: Any = None,
                cells: Sequence[CellConstraint] = ()) -> SmoothResult:
        """Smooth ``y (T, d)`` or ``(B, T, d)``; the start point ``y[..., 0, :]`` is kept.

        Optional pins (each ``(d,)``, shared by the batch): ``start_velocity``, ``end`` (the
        last point) and ``end_velocity`` (``np.zeros(d)`` to come to rest). ``cells`` confine
        given steps to convex cells (used by :func:`ltlkit.synthesis.project`). Raises
        :class:`InfeasibleError` when no trajectory meets the bounds and pins.
        """
        arr = _as_points(y, self.config.T)
        loop = getattr(y, "loop", None)
        if loop is not None and loop != self.config.loop:
            raise ConfigError(f"the trajectory loops back to step {loop} but the smoother was "
                              f"set up with loop={self.config.loop}: use Smoother(..., "
                              f"loop={loop}) so the bounds hold across the seam")
        single = arr.ndim == 2
        batch = arr[None] if single else arr  # (B, T, d)
        d = batch.shape[2]
        pins = _pins(d, start_velocity, end, end_velocity)
        _precheck(self.config, pins)
        cells_t = tuple(cells)
        for c in cells_t:
            if not 0 < c.step < self.config.T or c.A.shape[1] != d:
                raise ConfigError(f"cell constraint at step {c.step} does not fit T="
                                  f"{self.config.T}, d={d} (step 0 is the fixed start)")
        t0 = time.perf_counter()
        out = np.empty_like(batch)
        statuses, iterations = ["solved"] * len(batch), 0
        todo: Any = range(len(batch))
        plain = not cells_t and all(v is None for v in (pins.start_velocity, pins.end,
                                                        pins.end_velocity))
        box_plain = plain and self.config.norm == "box" and self.config.loop is None
        if box_plain and numpy_applies(self.config, batch.shape[0] * d):
            # exact without OSQP's or the kernel's set-up (left-overs: OSQP)
            todo, iterations = solve_numpy(self.config, batch, out)
            if not todo:
                return _result(self.config, batch, out, statuses, iterations,
                               time.perf_counter() - t0, single)
        with self._lock:
            backend = self._backend(d, cells_t, pins)
        if len(todo) == len(batch):  # set-up not timed, as before
            t0 = time.perf_counter()
        if box_plain and len(todo) == len(batch):
            # the compiled kernel, where it pays off (it knows no seam rows)
            todo, iterations = backend.solve_kernel(batch, out)
        with self._lock:  # the compiled kernel above runs unlocked
            for i in todo:
                try:
                    out[i], status, its = backend.solve(batch[i], pins)
                except InfeasibleError as exc:
                    if single:
                        raise
                    first = str(exc).splitlines()[0]
                    raise InfeasibleError(f"trajectory {i} of the batch: {first}",
                                          exc.reasons) from exc
                statuses[i] = status
                iterations += its
        elapsed = time.perf_counter() - t0
        return _result(self.config, batch, out, statuses, iterations, elapsed, single)


def _as_points(y: Any, T: int) -> np.ndarray:
    pts = getattr(y, "points", y)
    try:
        arr = np.array(pts, dtype=float)
    except (TypeError, ValueError) as exc:
        raise TrajectoryError(f"trajectory must be a numeric array: {exc}") from exc
    if arr.ndim not in (2, 3) or arr.shape[-2] != T or arr.shape[-1] < 1:
        raise TrajectoryError(f"expected points of shape (T={T}, d) or (B, T={T}, d), "
                              f"got {arr.shape}")
    if not np.isfinite(arr).all():
        raise TrajectoryError("trajectory contains NaN or infinite values")
    if arr.size and float(np.abs(arr).max()) > COORD_MAX:
        raise TrajectoryError(f"trajectory coordinates up to {float(np.abs(arr).max()):.3g} are "
                              f"beyond the supported {COORD_MAX:g} (change the unit of length)")
    return arr


def _pins(d: int, start_velocity: Any, end: Any, end_velocity: Any) -> Pins:
    def vec(name: str, v: Any) -> np.ndarray | None:
        if v is None:
            return None
        try:
            arr = np.asarray(v, dtype=float).reshape(-1)
        except (TypeError, ValueError):
            raise ConfigError(f"{name} must be {d} finite numbers, got {v!r}") from None
        if arr.shape != (d,) or not np.isfinite(arr).all():
            raise ConfigError(f"{name} must be {d} finite numbers, got {v!r}")
        return arr
    return Pins(vec("start_velocity", start_velocity), vec("end", end),
                vec("end_velocity", end_velocity))


def _precheck(c: SmootherConfig, pins: Pins) -> None:
    """Infeasibility that can be named before solving."""
    def size(v: np.ndarray) -> float:
        return float(np.abs(v).max() if c.norm == "box" else np.linalg.norm(v))
    for name, v in (("start velocity", pins.start_velocity), ("end velocity", pins.end_velocity)):
        if v is not None and size(v) > c.vmax * (1 + BOUND_RTOL):
            reason = (f"{name} {np.round(v, 6).tolist()} has {c.norm} size {size(v):.6g} > "
                      f"vmax = {c.vmax:.6g}")
            raise InfeasibleError(f"the {name} exceeds vmax", [reason])
    if pins.start_velocity is not None and pins.end_velocity is not None:
        change = size(pins.end_velocity - pins.start_velocity)
        steps = c.T - 2
        if change > steps * c.amax * c.dt * (1 + BOUND_RTOL):
            reason = (f"changing velocity by {change:.6g} needs "
                      f"{change / (c.amax * c.dt):.1f} steps at amax = {c.amax:.6g}, "
                      f"but T = {c.T} allows {steps}")
            raise InfeasibleError("the start velocity cannot be changed to the end velocity "
                                  "in time", [reason])


def _result(c: SmootherConfig, y: np.ndarray, x: np.ndarray, statuses: list[str],
            iterations: int, elapsed: float, single: bool) -> SmoothResult:
    speed, accel = motion_stats(x, c.dt, c.norm, c.loop)  # (B,)
    obj = ((x - y) ** 2).sum(axis=(1, 2))
    if c.jerk_weight:
        obj = obj + c.jerk_weight * (np.diff(x, 3, axis=1) ** 2).sum(axis=(1, 2))
    ok = bool(within_bounds(x, c).all())
    if not ok:  # a bug, not a user error: the backends restore feasibility before returning
        raise InternalError("internal error: smoothed trajectory breaks the bounds")
    status = "solved" if all(s == "solved" for s in statuses) else "solved_inaccurate"
    if single:
        return SmoothResult(x[0], status, float(speed[0]), float(accel[0]), float(obj[0]),
                            elapsed, tuple(statuses), c.norm, iterations, ok)
    return SmoothResult(x, status, speed, accel, obj, elapsed, tuple(statuses), c.norm,
                        iterations, ok)
