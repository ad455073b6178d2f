"""What the smoother facade and its backends share: settings, results, bounds checks.

:class:`~ltlkit.synthesis.smoother.Smoother` (the facade) and its backends
(:mod:`~ltlkit.synthesis.smoother_box`, :mod:`~ltlkit.synthesis.smoother_l2`) all import from
here, so neither imports the other's module to reach a shared name.

Velocity and acceleration are finite differences, exactly as in the CVXPY baseline:
``v_t = (x[t+1] - x[t]) / dt`` (T-1 of them) and ``a_t = (x[t+2] - 2 x[t+1] + x[t]) / dt**2``
(T-2 of them). With a loop ``k`` (periodic smoothing of ``Trajectory(..., loop=k)``) the
trajectory goes on from its last point back to ``x[k]``, so the differences wrap around inside
the cycle: one more velocity ``(x[k] - x[T-1]) / dt`` and two more accelerations
``(x[k] - 2 x[T-1] + x[T-2]) / dt**2`` and ``(x[k+1] - 2 x[k] + x[T-1]) / dt**2`` (with
``x[T]`` read as ``x[k]``: for ``k = T-1`` the robot stays, so it must come to rest); rows
that vanish identically are dropped (:func:`seam_rows`). These are every difference of the
infinite behaviour, since later laps repeat the first.
"""
from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np

from ltlkit.errors import ConfigError, TrajectoryError

__all__ = [
    "BOUND_RANGE",
    "BOUND_RTOL",
    "COORD_MAX",
    "DT_RANGE",
    "JERK_WEIGHT_MAX",
    "PIN_RTOL",
    "STATUSES",
    "CellConstraint",
    "Norm",
    "Pins",
    "SmoothResult",
    "SmootherConfig",
    "Solver",
    "cells_missed",
    "motion_stats",
    "pins_ok",
    "restore_feasibility",
    "seam_rows",
    "within_bounds",
]

Norm = Literal["box", "l2"]
#: "auto": plain box batches (no pins, cells, jerk term or loop) by the set-up-free batched numpy
#: solver (:mod:`ltlkit.synthesis.smoother_exact`), or by the compiled exact kernel
#: (:mod:`ltlkit.synthesis._exact_kernel`) once that is loaded in the process and the batch is
#: small (``smoother_exact.KERNEL_WARM_MAX_PROBLEMS``); OSQP for everything else;
#: "numpy": the numpy path for every plain box problem; "osqp": always OSQP;
#: "kernel": the kernel for every plain box problem (OSQP still takes pins, cells, jerk).
Solver = Literal["auto", "numpy", "osqp", "kernel"]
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


def seam_rows(T: int, loop: int | None) -> tuple[np.ndarray, np.ndarray]:
    """The differences across the seam of a loop ``k`` as rows over the T points:
    ``(velocity rows (s_v, T), acceleration rows (s_a, T))``, both empty without a loop.

    One velocity ``x[k] - x[T-1]`` and the accelerations ``x[k] - 2 x[T-1] + x[T-2]`` and
    ``x[k+1] - 2 x[k] + x[T-1]`` (``x[T]`` read as ``x[k]``); identically zero rows dropped.
    """
    if loop is None:
        return np.zeros((0, T)), np.zeros((0, T))
    k, last = int(loop), T - 1
    nxt = k + 1 if k + 1 < T else k
    vel = np.zeros((1, T))
    vel[0, k] += 1.0
    vel[0, last] -= 1.0
    acc = np.zeros((2, T))
    for row, (a, b, c) in enumerate(((last - 1, last, k), (last, k, nxt))):
        acc[row, a] += 1.0
        acc[row, b] -= 2.0
        acc[row, c] += 1.0
    return vel[np.abs(vel).sum(axis=1) > 0], acc[np.abs(acc).sum(axis=1) > 0]


def _with_seam(pts: np.ndarray, loop: int | None) -> np.ndarray:
    """``pts (..., T, d)`` followed by ``x[k]`` and the point after it in the cycle
    (``(..., T+2, d)``): the plain differences of this are the loop's, seam included."""
    if loop is None:
        return pts
    T = pts.shape[-2]
    idx = [*range(T), loop, loop + 1 if loop + 1 < T else loop]
    return pts[..., idx, :]


def motion_stats(points: np.ndarray, dt: float, norm: Norm = "box",
                 loop: int | None = None) -> tuple[Any, Any]:
    """Max speed and max acceleration of ``points (..., T, d)`` by finite differences
    (with ``loop``, across the seam too: see the module docstring).

    ``box``: the largest per-axis magnitude (what the box bounds limit); ``l2``: the largest
    Euclidean norm. Returns arrays of shape ``(...)`` (floats for a single trajectory).
    """
    pts = _with_seam(np.asarray(points, dtype=float), loop)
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
    solver: Solver = "auto"  # box only: "auto" | "numpy" | "osqp" | "kernel" (see Solver)
    loop: int | None = None  # periodic: the step the last point goes back to (None: no seam)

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
        if self.solver not in ("auto", "numpy", "osqp", "kernel"):
            raise ConfigError("solver must be 'auto', 'numpy', 'osqp' or 'kernel', got "
                              f"{self.solver!r}")
        if self.loop is not None and (
                isinstance(self.loop, bool) or not isinstance(self.loop, (int, np.integer))
                or not 0 <= self.loop < self.T):
            raise ConfigError(f"loop must be a step in 0..{self.T - 1} or None, got {self.loop!r}")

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


def restore_feasibility(x: np.ndarray, c: SmootherConfig) -> tuple[np.ndarray, float]:
    """Scale ``x (T, d)`` about its start point until it meets the bounds exactly.

    Speeds and accelerations (the seam's too) are linear in ``x - x[0]``, so dividing the
    displacement by the largest bound ratio ``r`` makes every bound hold (for both norms); the
    start point is kept.
    The factor keeps a margin for the rounding of the points themselves: with coordinates much
    larger than ``amax dt²`` the finite differences of rounded points are off by a few ulps of
    the coordinates, so the margin grows until the bounds hold on the stored numbers (at worst
    the trajectory stays at its start). Returns the new points and the factor (1.0 when nothing
    had to change).
    """
    speed, accel = motion_stats(x, c.dt, c.norm, c.loop)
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
    bool array ``(B,)`` for a batch ``(B, T, d)``; across the seam of ``c.loop`` too."""
    speed, accel = motion_stats(x, c.dt, c.norm, c.loop)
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
