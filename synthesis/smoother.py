"""Project trajectories onto velocity and acceleration bounds (the ``box`` backend: OSQP).

:class:`Smoother` is the facade: one configuration ``(T, dt, vmax, amax, norm, jerk_weight)``, a
backend set up once per dimension ``d`` and reused for every trajectory (only the vectors change
between solves). ``norm="box"`` solves a QP with OSQP (this module); ``norm="l2"`` an NLP with
CasADi + IPOPT (:mod:`ltlkit.synthesis.smoother_l2`, imported only when asked for).

Velocity and acceleration are finite differences, exactly as in the CVXPY baseline:
``v_t = (x[t+1] - x[t]) / dt`` (T-1 of them) and ``a_t = (x[t+2] - 2 x[t+1] + x[t]) / dt**2``
(T-2 of them). Every returned trajectory is checked against the bounds (to 1e-9 relative);
a solver answer that is slightly outside them is repaired (re-solve with tighter tolerance, then
an exact feasibility-restoring scaling about the start point) and never reported as a clean
"solved" with a broken bound.
"""
from __future__ import annotations

import logging
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np

from ltlkit.errors import ConfigError, InfeasibleError, TrajectoryError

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
#: "solved": optimal to solver tolerance, bounds verified. "solved_inaccurate": the solver did
#: not reach its tolerance; the bounds still hold (verified) but optimality is approximate.
STATUSES = ("solved", "solved_inaccurate")
BOUND_RTOL = 1e-9  # relative bound tolerance every result is checked against
PIN_RTOL = 1e-6  # relative tolerance for pinned start velocity / end point / end velocity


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
    """Keep step ``step`` inside the convex cell ``A x <= b`` (``A (m, d)``, ``b (m,)``)."""

    step: int
    A: np.ndarray  # (m, d)
    b: np.ndarray  # (m,)

    def __post_init__(self) -> None:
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
    """Validated smoother settings (see :class:`Smoother`)."""

    T: int  # number of points per trajectory (>= 3)
    dt: float  # time step in seconds
    vmax: float  # speed bound (per axis for "box", Euclidean for "l2")
    amax: float  # acceleration bound (same convention)
    norm: Norm = "box"  # "box": OSQP QP; "l2": CasADi + IPOPT NLP
    jerk_weight: float = 0.0  # weight of ||Δ³x||² added to ||x - y||²
    eps: float = 1e-3  # first-pass OSQP tolerance (tightened automatically when inexact)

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

    ``Smoother(T, dt, vmax, amax, *, norm="box"|"l2", jerk_weight=0.0)``; then
    ``project(y)`` for ``y (T, d)`` or a batch ``(B, T, d)``. The backend for each ``d`` is
    set up once and reused; see :class:`BoxQP` and
    :class:`ltlkit.synthesis.smoother_l2.L2NLP` for the problems solved.
    """

    def __init__(self, T: int, dt: float, vmax: float, amax: float, *, norm: Norm = "box",
                 jerk_weight: float = 0.0, eps: float = 1e-3) -> None:
        self.config = SmootherConfig(T, float(dt), float(vmax), float(amax), norm,
                                     float(jerk_weight), float(eps))
        self._backends: dict[tuple[int, int], Any] = {}

    def __repr__(self) -> str:
        c = self.config
        return (f"Smoother(T={c.T}, dt={c.dt}, vmax={c.vmax}, amax={c.amax}, norm={c.norm!r}, "
                f"jerk_weight={c.jerk_weight})")

    def _backend(self, d: int, cells: tuple[CellConstraint, ...], pins: Pins) -> Any:
        pinned = (pins.start_velocity is not None, pins.end is not None,
                  pins.end_velocity is not None)
        key = (d, pinned, hash(tuple((c.step, c.A.tobytes(), c.b.tobytes()) for c in cells)))
        if key not in self._backends:
            if len(self._backends) > 8:  # keep the plain backends, drop old cell variants
                self._backends = {k: v for k, v in self._backends.items() if k[2] == hash(())}
            if self.config.norm == "box":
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
        backend = self._backend(d, cells_t, pins)
        t0 = time.perf_counter()
        out = np.empty_like(batch)
        statuses, iterations = [], 0
        for i, yb in enumerate(batch):
            try:
                out[i], status, its = backend.solve(yb, pins)
            except InfeasibleError as exc:
                if single:
                    raise
                first = str(exc).splitlines()[0]
                raise InfeasibleError(f"trajectory {i} of the batch: {first}",
                                      exc.reasons) from exc
            statuses.append(status)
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
    return arr


def _pins(d: int, start_velocity: Any, end: Any, end_velocity: Any) -> Pins:
    def vec(name: str, v: Any) -> np.ndarray | None:
        if v is None:
            return None
        arr = np.asarray(v, dtype=float).reshape(-1)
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
    ok = bool((speed <= c.vmax * (1 + BOUND_RTOL)).all()
              and (accel <= c.amax * (1 + BOUND_RTOL)).all())
    if not ok:  # a bug, not a user error: the backends restore feasibility before returning
        raise RuntimeError("internal error: smoothed trajectory breaks the bounds")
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
    Returns the new points and the factor used (1.0 when nothing had to change).
    """
    speed, accel = motion_stats(x, c.dt, c.norm)
    r = max(speed / c.vmax, accel / c.amax)
    if r <= 1.0:
        return x, 1.0
    s = (1.0 - 4e-16 * x.shape[0]) / r
    return x[0] + (x - x[0]) * s, s


def within_bounds(x: np.ndarray, c: SmootherConfig) -> bool:
    """True when ``x (T, d)`` meets vmax and amax to :data:`BOUND_RTOL` relative."""
    speed, accel = motion_stats(x, c.dt, c.norm)
    return speed <= c.vmax * (1 + BOUND_RTOL) and accel <= c.amax * (1 + BOUND_RTOL)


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


@dataclass
class BoxQP:
    r"""OSQP backend for per-axis (box) bounds, set up once for ``(T, d, dt, vmax, amax)``.

    With ``x' = x - y_0`` (translated so the start is the origin) the QP is

    .. math::

        \min_{x \in \mathbb{R}^{T \times d}} \; \|x - y\|_2^2 + w \|\Delta^3 x\|_2^2
        \quad \text{s.t.} \quad x_0 = y_0,\;
        |x_{t+1,k} - x_{t,k}| \le v_{\max}\,\Delta t,\;
        |x_{t+2,k} - 2x_{t+1,k} + x_{t,k}| \le a_{\max}\,\Delta t^2,

    optionally ``x_1 - x_0 = v_0 \Delta t``, ``x_{T-1} - x_{T-2} = v_{end} \Delta t``,
    ``x_{T-1} = x_{end}`` (pins) and ``A_c x_{t_c} \le b_c`` (cells). In OSQP form:
    ``P = I + w D_3^\top D_3`` per axis, ``q = -(y - y_0)``; rows per axis (axis-major) are
    start (1), velocity (T-1), acceleration (T-2), end point (1), then the cell rows. Between
    trajectories only ``q``, ``l``, ``u`` change (OSQP warm-starts from the last solution).
    A first pass at ``eps`` with polishing; if the bounds do not hold to 1e-9 relative, a
    second pass at 1e-8 continuing from there; then :func:`restore_feasibility`.
    """

    config: SmootherConfig
    d: int
    cells: tuple[CellConstraint, ...] = ()
    with_end: bool = False  # an end-point row (only when pinned: a free row slows OSQP)
    fallback_eps: float = 1e-7
    solver: Any = field(init=False, repr=False)

    def __post_init__(self) -> None:
        import osqp
        import scipy.sparse as sp

        c, T = self.config, self.config.T
        d = self._w = self.d  # block width: all axes in one QP (faster than one per axis)
        eye = sp.identity(T, format="csr")
        d1 = eye[1:] - eye[:-1]  # (T-1, T)
        d2 = d1[1:] - d1[:-1]  # (T-2, T)
        d3 = d2[1:] - d2[:-1]  # (T-3, T)
        e0 = sp.csr_matrix(([1.0], ([0], [0])), shape=(1, T))
        e_end = sp.csr_matrix(([1.0], ([0], [T - 1])), shape=(1, T))
        axis_rows = sp.vstack([e0, d1, d2] + [e_end] * self.with_end)  # (R, T)
        self._rows = axis_rows.shape[0]  # R = 2T-2 (+1 with an end row)
        blocks = [sp.kron(sp.identity(d), axis_rows, format="csr")]
        rows, cols, vals = [], [], []
        n_rows = 0
        for c_i in self.cells:
            for a_row in c_i.A:
                rows += [n_rows] * d
                cols += [k * T + c_i.step for k in range(d)]
                vals += list(a_row)
                n_rows += 1
        self._n_cell_rows = n_rows
        if self._n_cell_rows:
            blocks.append(sp.csr_matrix((vals, (rows, cols)), shape=(self._n_cell_rows, T * d)))
        A = sp.vstack(blocks, format="csc")
        P = sp.identity(T, format="csc") + c.jerk_weight * (d3.T @ d3)
        P = sp.triu(sp.kron(sp.identity(d), P), format="csc")
        inf = np.inf
        one_l = np.concatenate([[0.0], np.full(T - 1, -c.dv), np.full(T - 2, -c.da),
                                [-inf] * self.with_end])
        self._l0 = np.concatenate([np.tile(one_l, d), np.full(self._n_cell_rows, -inf)])
        self._u0 = np.abs(self._l0)  # start rows: l = u = 0 (x'_0 = 0)
        self.solver = osqp.OSQP()
        self.solver.setup(P, np.zeros(T * d), A, self._l0.copy(), self._u0.copy(),
                          verbose=False, eps_abs=c.eps, eps_rel=c.eps, polishing=True,
                          max_iter=20000, eps_prim_inf=1e-6, eps_dual_inf=1e-6, scaling=0)
        self._A = A.tocsr()  # for residual checks
        self._At = A.T.tocsr()
        self._P = (P + sp.triu(P, 1).T).tocsr()  # the full symmetric P
        self._last_lo, self._last_hi = self._l0.copy(), self._u0.copy()
        self._status_solved = osqp.SolverStatus.OSQP_SOLVED
        self._finisher = None  # exact per-axis active-set finishing (axes independent)
        if not self.cells:
            from ltlkit.synthesis._active_set import AxisActiveSet

            p_axis = np.eye(T) + c.jerk_weight * (d3.T @ d3).toarray()
            self._finisher = AxisActiveSet(axis_rows.toarray(), p_axis)

    def _bounds(self, y0: np.ndarray, pins: Pins) -> tuple[np.ndarray, np.ndarray]:
        T, dt = self.config.T, self.config.dt
        lo, hi = self._l0.copy(), self._u0.copy()
        base = np.arange(self._w) * self._rows  # start row of each axis block
        if pins.start_velocity is not None:
            lo[base + 1] = hi[base + 1] = pins.start_velocity * dt
        if pins.end_velocity is not None:
            lo[base + T - 1] = hi[base + T - 1] = pins.end_velocity * dt
        if pins.end is not None:
            lo[base + self._rows - 1] = hi[base + self._rows - 1] = pins.end - y0
        r = self._rows * self._w
        for c_i in self.cells:
            hi[r:r + len(c_i.b)] = c_i.b - c_i.A @ y0
            r += len(c_i.b)
        return lo, hi

    def solve(self, y: np.ndarray, pins: Pins) -> tuple[np.ndarray, str, int]:
        """Smooth one ``y (T, d)``; returns ``(x (T, d), status, iterations)``."""
        c, T = self.config, self.config.T
        y0 = y[0]
        lo, hi = self._bounds(y0, pins)
        q = -(y - y0).T.reshape(-1)  # (d*T,) axis-major
        if np.array_equal(lo, self._last_lo) and np.array_equal(hi, self._last_hi):
            self.solver.update(q=q)  # translated to the start, plain bounds never change
        else:
            self.solver.update(q=q, l=lo, u=hi)
            self._last_lo, self._last_hi = lo, hi
        iters = 0
        # loose ADMM + exact active-set finish; if that fails, continue tighter (warm)
        for stage, eps in enumerate((c.eps, c.eps / 10, self.fallback_eps)):
            if stage:
                self.solver.update_settings(eps_abs=eps, eps_rel=eps)
            res = self.solver.solve(raise_error=False)
            iters += int(res.info.iter)
            exact = self._exact(res, q, lo, hi, eps)
            if exact is not None:
                break
        if stage:
            self.solver.update_settings(eps_abs=c.eps, eps_rel=c.eps)
        if exact is not None:
            return self._points(exact, y0), "solved", iters
        x = self._points(res.x, y0)
        where = f"{T} steps, vmax = {c.vmax:.6g}, amax = {c.amax:.6g}{_pin_text(pins)}"
        if res.info.status_val != self._status_solved and "infeasible" in res.info.status:
            raise InfeasibleError("no trajectory meets the bounds and constraints",
                                  [f"OSQP: {res.info.status} ({where})"])
        violation = self._violation(res.x, lo, hi)
        if violation > 10 * self.fallback_eps * (1.0 + float(np.abs(res.x).max())):
            reason = (f"OSQP found no feasible point in {iters} iterations (constraint "
                      f"violation {violation:.3g}; {where})")  # (near-)infeasible
            raise InfeasibleError("no trajectory meets the bounds and constraints", [reason])
        status = "solved" if res.info.status_val == self._status_solved else "solved_inaccurate"
        if not within_bounds(x, c):
            x, s = restore_feasibility(x, c)
            log.debug("box smoother: restored feasibility by scaling %.3g", s)
        problems = pins_ok(x, c, pins) + self._cells_missed(x)
        if problems:
            raise InfeasibleError("the smoother could not meet the constraints",
                                  [f"OSQP: {res.info.status}"] + problems)
        return x, status, iters

    def _exact(self, res: Any, q: np.ndarray, lo: np.ndarray, hi: np.ndarray,
               eps: float) -> np.ndarray | None:
        """OSQP's (polished) solution if it meets every row to 1e-9 relative, else the
        active-set finish of it if that does, else None."""
        if res.info.status_val != self._status_solved:
            return None
        tol = BOUND_RTOL * min(self.config.da, 1.0)
        if self._violation(res.x, lo, hi) <= tol and self._kkt_ok(res.x, res.y, q, lo, hi):
            return np.array(res.x)
        if self._finisher is None:
            return None
        finished = self._finish(res.y, q, lo, hi, eps)
        if finished is not None and self._violation(finished, lo, hi) <= tol:
            return finished
        return None

    def _finish(self, yv: np.ndarray, q: np.ndarray, lo: np.ndarray, hi: np.ndarray,
                eps: float) -> np.ndarray | None:
        """Exact solution by the per-axis active-set method, or None (see _active_set)."""
        T, R = self.config.T, self._rows
        out = np.empty_like(q)
        for k in range(self._w):
            rows = slice(k * R, (k + 1) * R)
            xk = self._finisher.solve(q[k * T:(k + 1) * T], lo[rows], hi[rows], yv[rows],
                                      eps)  # type: ignore[union-attr]
            if xk is None:
                return None
            out[k * T:(k + 1) * T] = xk
        return out

    def _kkt_ok(self, xv: np.ndarray, yv: np.ndarray, q: np.ndarray, lo: np.ndarray,
                hi: np.ndarray) -> bool:
        """Stationarity ``P x + q + Aᵀy = 0`` and complementary slackness (to round-off):
        a feasible point that passes is optimal, not merely feasible."""
        scale = 1.0 + float(np.abs(q).max())
        if np.abs(self._P @ xv + q + self._At @ yv).max() > 1e-8 * scale:
            return False
        z = self._A @ xv
        slack = 1e-7 * min(self.config.da, 1.0)
        big = np.abs(yv) > 1e-9 * scale
        return bool(np.all(~big | ((yv > 0) & (z >= hi - slack)) | ((yv < 0) & (z <= lo + slack))))

    def _violation(self, xv: np.ndarray | None, lo: np.ndarray, hi: np.ndarray) -> float:
        """Largest constraint violation of OSQP's ``xv`` (inf when there is none)."""
        if xv is None or not np.isfinite(xv).all():
            return float("inf")
        z = self._A @ xv
        return float(max((z - hi).max(), (lo - z).max(), 0.0))

    def _points(self, xv: np.ndarray | None, y0: np.ndarray) -> np.ndarray:
        if xv is None or not np.isfinite(xv).all():  # infeasible runs return no solution
            return np.tile(y0, (self.config.T, 1))
        x = xv.reshape(self._w, self.config.T).T + y0  # (T, w)
        x[0] = y0  # the start is pinned; drop OSQP's round-off there
        return x

    def _cells_missed(self, x: np.ndarray) -> list[str]:
        tol = 1e-7 * (1.0 + float(np.abs(x).max()))
        return [f"step {c_i.step} left its cell by {float((c_i.A @ x[c_i.step] - c_i.b).max()):.3g}"
                for c_i in self.cells if (c_i.A @ x[c_i.step] - c_i.b).max() > tol]


def _pin_text(pins: Pins) -> str:
    parts = [f"{name} = {np.round(v, 6).tolist()}" for name, v in
             (("start velocity", pins.start_velocity), ("end", pins.end),
              ("end velocity", pins.end_velocity)) if v is not None]
    return "".join(", " + p for p in parts)
