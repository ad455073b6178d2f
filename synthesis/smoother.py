"""Project trajectories onto velocity and acceleration bounds.

:class:`Smoother` is the facade: one configuration ``(T, dt, vmax, amax, norm, jerk_weight)``, a
backend set up once per dimension ``d`` and reused for every trajectory (only the vectors change
between solves). ``norm="box"`` solves a QP with OSQP (:mod:`ltlkit.synthesis.smoother_box`);
``norm="l2"`` an NLP with CasADi + IPOPT (:mod:`ltlkit.synthesis.smoother_l2`, imported only
when asked for). This module also holds the shared pieces: :class:`SmoothResult`,
:class:`CellConstraint`, :func:`motion_stats` and the feasibility checks.

Velocity and acceleration are finite differences, exactly as in the CVXPY baseline:
``v_t = (x[t+1] - x[t]) / dt`` (T-1 of them) and ``a_t = (x[t+2] - 2 x[t+1] + x[t]) / dt**2``
(T-2 of them). Every returned trajectory is checked against the bounds (to 1e-9 relative);
a solver answer that is slightly outside them is repaired (re-solve with tighter tolerance, then
an exact feasibility-restoring scaling about the start point) and never reported as a clean
"solved" with a broken bound.
"""
from __future__ import annotations

import logging
import threading
import time
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np

from ltlkit.errors import ConfigError, InfeasibleError, InternalError, TrajectoryError

__all__ = [
    "STATUSES",
    "CellConstraint",
    "SmoothResult",
    "Smoother",
    "SmootherConfig",
    "motion_stats",
]

log = logging.getLogger(__name__)

Norm = Literal["box", "l2"]
#: "auto": the compiled exact kernel (:mod:`ltlkit.synthesis._exact_kernel`) for plain box batches
#: once it is loaded or when the batch is large, OSQP otherwise; "osqp": always OSQP;
#: "kernel": the kernel for every plain box problem (OSQP still takes pins, cells, jerk).
Solver = Literal["auto", "osqp", "kernel"]
#: "solved": optimal to solver tolerance, bounds verified. "solved_inaccurate": the solver did
#: not reach its tolerance; the bounds still hold (verified) but optimality is approximate.
STATUSES = ("solved", "solved_inaccurate")
BOUND_RTOL = 1e-9  # relative bound tolerance every result is checked against
PIN_RTOL = 1e-6  # relative tolerance for pinned start velocity / end point / end velocity
#: accepted ranges (inclusive) of the settings, so that dt**2, vmax*dt, amax*dt**2 and the
#: scaled problems of both backends stay far from float under- and overflow
DT_RANGE = (1e-6, 1e6)  # seconds
BOUND_RANGE = (1e-12, 1e12)  # vmax and amax, in units per second (per second squared)
JERK_WEIGHT_MAX = 1e12
COORD_MAX = 1e15  # the largest coordinate magnitude of a trajectory to smooth


def motion_stats(points: np.ndarray, dt: float, norm: Norm = "box") -> tuple[Any, Any]:
    """Max speed and max acceleration of ``points (..., T, d)`` by finite differences.

    ``box``: the largest per-axis magnitude (what the box bounds limit); ``l2``: the largest
    Euclidean norm. Returns arrays of shape ``(...)`` (floats for a single trajectory).
    """
    pts = np.asarray(points, dtype=float)
    v = np.diff(pts, axis=-2) / dt  # (..., T-1, d)
    a = np.diff(pts, 2, axis=-2) / (dt * dt)  # (..., T-2, d)
    if norm == "box":
        vs, acc = np.abs(v).max(axis=(-2, -1)), np.abs(a).max(axis=(-2, -1))
    else:
        vs, acc = np.linalg.norm(v, axis=-1).max(axis=-1), np.linalg.norm(a, axis=-1).max(axis=-1)
    if vs.ndim == 0:
        return float(vs), float(acc)
    return vs, acc


@dataclass(frozen=True)
class CellConstraint:
    """Keep step ``step`` inside the convex cell ``A x <= b`` (``A (m, d)``, ``b (m,)``).

    ``slack`` is how far outside the result may land and still count as inside (a caller that
    shrank the cell by a margin can allow part of it; solvers are accurate to ~1e-7).
    """

    step: int
    A: np.ndarray  # (m, d)
    b: np.ndarray  # (m,)
    slack: float = 0.0

    def __post_init__(self) -> None:
        if not (np.isfinite(self.slack) and self.slack >= 0):
            raise ConfigError(f"cell at step {self.step}: slack must be >= 0, got {self.slack!r}")
        A = np.atleast_2d(np.asarray(self.A, dtype=float))
        b = np.atleast_1d(np.asarray(self.b, dtype=float))
        if A.ndim != 2 or b.shape != (A.shape[0],):
            raise ConfigError(f"cell at step {self.step}: A must be (m, d) and b (m,), "
                              f"got {A.shape} and {b.shape}")
        if not (np.isfinite(A).all() and np.isfinite(b).all()):
            raise ConfigError(f"cell at step {self.step}: non-finite halfspace data")
        object.__setattr__(self, "A", A)
        object.__setattr__(self, "b", b)


@dataclass(frozen=True)
class SmootherConfig:
    """Validated smoother settings (see :class:`Smoother`, whose constructor also holds them
    to the documented ranges: :meth:`check_ranges`)."""

    T: int  # number of points per trajectory (>= 3)
    dt: float  # time step in seconds, within DT_RANGE
    vmax: float  # speed bound (per axis for "box", Euclidean for "l2"), within BOUND_RANGE
    amax: float  # acceleration bound (same convention), within BOUND_RANGE
    norm: Norm = "box"  # "box": OSQP QP; "l2": CasADi + IPOPT NLP
    jerk_weight: float = 0.0  # weight of ||Δ³x||² added to ||x - y||²
    eps: float = 1e-3  # first-pass OSQP tolerance (tightened automatically when inexact)
    solver: Solver = "auto"  # box only: "auto" | "osqp" | "kernel" (see Solver)

    def __post_init__(self) -> None:
        if isinstance(self.T, bool) or not isinstance(self.T, (int, np.integer)) or self.T < 3:
            raise ConfigError(f"T must be an integer >= 3, got {self.T!r}")
        for name in ("dt", "vmax", "amax"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float, np.floating)) and np.isfinite(value)
                    and value > 0):
                raise ConfigError(f"{name} must be a positive finite number, got {value!r}")
        if self.norm not in ("box", "l2"):
            raise ConfigError(f"norm must be 'box' or 'l2', got {self.norm!r}")
        if not (np.isfinite(self.jerk_weight) and self.jerk_weight >= 0):
            raise ConfigError(f"jerk_weight must be >= 0, got {self.jerk_weight!r}")
        if not (0 < self.eps < 1):
            raise ConfigError(f"eps must be in (0, 1), got {self.eps!r}")
        if self.solver not in ("auto", "osqp", "kernel"):
            raise ConfigError(f"solver must be 'auto', 'osqp' or 'kernel', got {self.solver!r}")

    def check_ranges(self) -> None:
        """:class:`ConfigError` naming the field when ``dt``, ``vmax``, ``amax`` or
        ``jerk_weight`` is outside :data:`DT_RANGE`, :data:`BOUND_RANGE` or
        ``[0, JERK_WEIGHT_MAX]``: beyond them ``dt**2``, ``amax * dt**2`` or the scaled
        problems come near float under- or overflow (``dt = 1e-200`` makes ``dt**2`` zero)."""
        for name, (lo, hi) in (("dt", DT_RANGE), ("vmax", BOUND_RANGE), ("amax", BOUND_RANGE)):
            value = getattr(self, name)
            if not lo <= value <= hi:
                raise ConfigError(f"{name} = {value:g} is outside the supported range "
                                  f"[{lo:g}, {hi:g}] (change the units of time or length)")
        if self.jerk_weight > JERK_WEIGHT_MAX:
            raise ConfigError(f"jerk_weight = {self.jerk_weight:g} is above the supported "
                              f"{JERK_WEIGHT_MAX:g}")

    @property
    def dv(self) -> float:
        """The bound on one step's displacement, vmax * dt."""
        return float(self.vmax * self.dt)

    @property
    def da(self) -> float:
        """The bound on one second difference, amax * dt**2."""
        return float(self.amax * self.dt * self.dt)


@dataclass(frozen=True)
class SmoothResult:
    """What a smoother returns.

    ``points`` has the input's shape, ``(T, d)`` or ``(B, T, d)``. ``max_speed``, ``max_accel``
    and ``objective`` (``||x - y||² + jerk_weight ||Δ³x||²``) are floats for one trajectory and
    arrays ``(B,)`` for a batch; ``status`` is the worst of ``statuses`` (one per trajectory,
    each in :data:`STATUSES`). ``solve_time`` is wall seconds for the whole call.
    """

    points: np.ndarray  # (T, d) or (B, T, d)
    status: str
    max_speed: Any  # float or (B,)
    max_accel: Any  # float or (B,)
    objective: Any  # float or (B,)
    solve_time: float
    statuses: tuple[str, ...] = ()
    norm: Norm = "box"
    iterations: int = 0  # solver iterations, summed over the batch
    bounds_ok: bool = True  # every trajectory within the bounds (always True when returned)

    def __post_init__(self) -> None:
        if self.status not in STATUSES:
            raise ConfigError(f"status must be one of {STATUSES}, got {self.status!r}")
        if not np.isfinite(self.points).all():
            raise TrajectoryError("smoothed points are not finite")
        if not self.statuses:
            object.__setattr__(self, "statuses", (self.status,))

    @property
    def ok(self) -> bool:
        """True when every trajectory was solved to tolerance and within the bounds."""
        return self.bounds_ok and self.status == "solved"


@dataclass(frozen=True)
class Pins:
    """Optional per-trajectory equality constraints (each ``(d,)`` or None)."""

    start_velocity: np.ndarray | None = None
    end: np.ndarray | None = None
    end_velocity: np.ndarray | None = None


class Smoother:
    """Project trajectories onto velocity/acceleration bounds, keeping the start point.

    ``Smoother(T, dt, vmax, amax, *, norm="box"|"l2", jerk_weight=0.0, solver="auto")``; then
    ``project(y)`` for ``y (T, d)`` or a batch ``(B, T, d)``. The backend for each ``d`` is
    set up once and reused; see :class:`~ltlkit.synthesis.smoother_box.BoxQP` and
    :class:`ltlkit.synthesis.smoother_l2.L2NLP` for the problems solved. For the box norm,
    ``solver`` picks between OSQP and the compiled exact kernel for plain problems (no pins,
    no cells, ``jerk_weight=0``): both solve the same QP and every result is checked against
    the bounds; see :data:`Solver`. Settings outside the documented ranges
    (:meth:`SmootherConfig.check_ranges`) raise :class:`ConfigError` naming the field.
    """

    def __init__(self, T: int, dt: float, vmax: float, amax: float, *, norm: Norm = "box",
                 jerk_weight: float = 0.0, eps: float = 1e-3, solver: Solver = "auto") -> None:
        config = SmootherConfig(T, float(dt), float(vmax), float(amax), norm,
                                float(jerk_weight), float(eps), solver)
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
        return (f"Smoother(T={c.T}, dt={c.dt}, vmax={c.vmax}, amax={c.amax}, norm={c.norm!r}, "
                f"jerk_weight={c.jerk_weight})")

    def _backend(self, d: int, cells: tuple[CellConstraint, ...], pins: Pins) -> Any:
        pinned = (pins.start_velocity is not None, pins.end is not None,
                  pins.end_velocity is not None)
        key = (d, pinned, hash(tuple((c.step, c.A.tobytes(), c.b.tobytes(), c.slack)
                                     for c in cells)))
        if key not in self._backends:
            if len(self._backends) > 8:  # keep the plain backends, drop old cell variants
                self._backends = {k: v for k, v in self._backends.items() if k[2] == hash(())}
            if self.config.norm == "box":
                from ltlkit.synthesis.smoother_box import BoxQP
                self._backends[key] = BoxQP(self.config, d, cells, pinned[1])
            else:
                from ltlkit.synthesis.smoother_l2 import L2NLP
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
        with self._lock:
            backend = self._backend(d, cells_t, pins)
        t0 = time.perf_counter()
        out = np.empty_like(batch)
        statuses, iterations = ["solved"] * len(batch), 0
        todo: Any = range(len(batch))
        plain = not cells_t and all(v is None for v in (pins.start_velocity, pins.end,
                                                        pins.end_velocity))
        if plain and self.config.norm == "box":  # the compiled kernel, where it pays off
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
    speed, accel = motion_stats(x, c.dt, c.norm)  # (B,)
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


def restore_feasibility(x: np.ndarray, c: SmootherConfig) -> tuple[np.ndarray, float]:
    """Scale ``x (T, d)`` about its start point until it meets the bounds exactly.

    Speeds and accelerations are linear in ``x - x[0]``, so dividing the displacement by the
    largest bound ratio ``r`` makes every bound hold (for both norms); the start point is kept.
    The factor keeps a margin for the rounding of the points themselves: with coordinates much
    larger than ``amax dt²`` the finite differences of rounded points are off by a few ulps of
    the coordinates, so the margin grows until the bounds hold on the stored numbers (at worst
    the trajectory stays at its start). Returns the new points and the factor (1.0 when nothing
    had to change).
    """
    speed, accel = motion_stats(x, c.dt, c.norm)
    r = max(speed / c.vmax, accel / c.amax)
    if r <= 1.0:
        return x, 1.0
    ulp = np.finfo(float).eps * float(np.abs(x).max())
    margin = 4e-16 * x.shape[0] + 8.0 * ulp / min(c.dv, c.da)
    for _ in range(8):
        s = max(1.0 - margin, 0.0) / r
        out = x[0] + (x - x[0]) * s
        if s == 0.0 or within_bounds(out, c):
            return out, s
        margin *= 4.0
    return np.repeat(x[:1], x.shape[0], axis=0), 0.0


def within_bounds(x: np.ndarray, c: SmootherConfig) -> Any:
    """Whether ``x (T, d)`` meets vmax and amax to :data:`BOUND_RTOL` relative: a bool, or a
    bool array ``(B,)`` for a batch ``(B, T, d)``."""
    speed, accel = motion_stats(x, c.dt, c.norm)
    return (speed <= c.vmax * (1 + BOUND_RTOL)) & (accel <= c.amax * (1 + BOUND_RTOL))


def cells_missed(x: np.ndarray, cells: Sequence[CellConstraint]) -> list[str]:
    """Cells that ``x (T, d)`` leaves by more than their slack (and 1e-7 relative)."""
    tol = 1e-7 * (1.0 + float(np.abs(x).max()))
    problems = []
    for cell in cells:
        out = float((cell.A @ x[cell.step] - cell.b).max())
        if out > max(tol, cell.slack):
            problems.append(f"step {cell.step} left its cell by {out:.3g}")
    return problems


def pins_ok(x: np.ndarray, c: SmootherConfig, pins: Pins) -> list[str]:
    """Pinned values that ``x (T, d)`` misses by more than :data:`PIN_RTOL` (empty = all met)."""
    problems = []
    checks = (("start velocity", pins.start_velocity, (x[1] - x[0]) / c.dt, c.vmax),
              ("end velocity", pins.end_velocity, (x[-1] - x[-2]) / c.dt, c.vmax),
              ("end point", pins.end, x[-1], 1.0 + float(np.abs(x).max())))
    for name, want, got, scale in checks:
        if want is not None and np.abs(got - want).max() > PIN_RTOL * scale:
            problems.append(f"{name} {np.round(got, 6).tolist()} != {np.round(want, 6).tolist()}")
    return problems
