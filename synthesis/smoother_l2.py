"""The ``l2`` smoother backend: Euclidean speed and acceleration limits with CasADi + IPOPT.

CasADi is imported when an :class:`L2NLP` is built, never by ``import ltlkit``.
"""
from __future__ import annotations

import logging
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ltlkit.errors import InfeasibleError, InternalError, MissingDependencyError

from .smoother_base import (
    CellConstraint,
    Pins,
    SmootherConfig,
    cells_missed,
    pins_ok,
    restore_feasibility,
    seam_rows,
    within_bounds,
)
from .smoother_box import BoxQP

__all__ = ["L2NLP"]

log = logging.getLogger(__name__)

_OK = {"Solve_Succeeded", "Solved_To_Acceptable_Level"}


def _unit(c: SmootherConfig) -> float:
    """Length unit of the scaled problem: the geometric mean of one step's bounds, so the
    gradients of both normalized constraints are O(sqrt(dv/da)) at worst."""
    return float(np.sqrt(c.dv * c.da))
_INFEASIBLE = {"Infeasible_Problem_Detected", "Restoration_Failed"}


@dataclass
class L2NLP:
    r"""CasADi ``Opti`` + IPOPT backend for Euclidean (true speed) bounds.

    .. math::

        \min_{x \in \mathbb{R}^{T \times d}} \; \|x - y\|_2^2 + w \|\Delta^3 x\|_2^2
        \quad \text{s.t.} \quad x_0 = y_0,\;
        \|x_{t+1} - x_t\|_2^2 \le (v_{\max}\,\Delta t)^2,\;
        \|x_{t+2} - 2x_{t+1} + x_t\|_2^2 \le (a_{\max}\,\Delta t^2)^2,

    plus the optional pins, the ``A_c x_{t_c} \le b_c`` cells of the box backend and, with a
    loop, the same bounds across the seam (:func:`~.smoother_base.seam_rows`). The problem
    is built once, in scaled coordinates ``x' = (x - y_0)/(v_{\max}\Delta t)`` (speed bound 1,
    start at the origin, objective weighted to O(1): IPOPT's tolerances then mean the same
    thing at any scale), with ``y`` as a parameter. Plain problems warm-start from the box
    solution with both bounds divided by ``sqrt(d)`` (inside the Euclidean bounds, so
    feasible); should IPOPT still fail on one (always feasible: staying put is), that box
    solution is returned as ``solved_inaccurate``. Other problems start from the input scaled
    into the bounds. IPOPT's answer is checked against the bounds and, where it
    is a hair outside (IPOPT's tolerances are relative), scaled back about the start point.
    """

    config: SmootherConfig
    d: int
    cells: tuple[CellConstraint, ...] = ()
    pinned: tuple[bool, bool, bool] = (False, False, False)  # start velocity, end, end velocity
    opti: Any = field(init=False, repr=False)
    _box: Any = field(default=None, init=False, repr=False)  # inner box smoother (warm starts)

    def __post_init__(self) -> None:
        try:
            import casadi as ca
        except ImportError as exc:  # pragma: no cover - casadi is a core dependency
            raise MissingDependencyError("casadi") from exc
        c, T, d = self.config, self.config.T, self.d
        # scaled: x' = (x - y_0) / (vmax dt), so the speed bound is 1 and the start the origin
        opti = ca.Opti()
        x = opti.variable(T, d)
        y = opti.parameter(T, d)  # (y - y_0) / (vmax dt)
        w = opti.parameter()  # objective weight: keeps the objective O(1) whatever y's size
        v = x[1:, :] - x[:-1, :]  # (T-1, d)
        a = x[2:, :] - 2 * x[1:-1, :] + x[:-2, :]  # (T-2, d)
        objective = ca.sumsqr(x - y)
        if c.jerk_weight:
            objective += c.jerk_weight * ca.sumsqr(a[1:, :] - a[:-1, :])
        opti.minimize(w * objective)
        opti.subject_to(x[0, :] == 0)
        self._unit = _unit(c)
        opti.subject_to(ca.sum2(v ** 2) * (self._unit / c.dv) ** 2 <= 1)  # normalized bounds
        opti.subject_to(ca.sum2(a ** 2) * (self._unit / c.da) ** 2 <= 1)
        for rows, bound in zip(seam_rows(T, c.loop), (c.dv, c.da), strict=True):  # the seam
            if len(rows):
                seam = ca.mtimes(ca.DM(rows), x)  # (s, d)
                opti.subject_to(ca.sum2(seam ** 2) * (self._unit / bound) ** 2 <= 1)
        self._cell_b = []
        for cell in self.cells:  # A x_t <= b becomes A x'_t <= (b - A y_0) / (vmax dt)
            b = opti.parameter(len(cell.b))
            opti.subject_to(ca.mtimes(ca.DM(cell.A), x[cell.step, :].T) <= b)
            self._cell_b.append(b)
        self._pin = {}
        for name, used, expr in (("v0", self.pinned[0], v[0, :]),
                                 ("end", self.pinned[1], x[-1, :]),
                                 ("vend", self.pinned[2], v[-1, :])):
            if used:
                self._pin[name] = opti.parameter(1, d)
                opti.subject_to(expr == self._pin[name])
        opti.solver("ipopt", {"print_time": False},
                    {"print_level": 0, "sb": "yes", "tol": 1e-10, "constr_viol_tol": 1e-10,
                     "acceptable_tol": 1e-8, "max_iter": 500})
        self._w = w
        self.opti, self._x, self._y = opti, x, y

    def _inner_box(self, y: np.ndarray) -> np.ndarray:
        """The box smoother's answer with both bounds divided by sqrt(d): every per-axis
        bound then implies the Euclidean one, so it is feasible here."""
        if self._box is None:  # the bounds may fall just below the checked ranges
            c, k = self.config, float(np.sqrt(self.d))
            inner = SmootherConfig(c.T, c.dt, c.vmax / k, c.amax / k, "box", c.jerk_weight,
                                   loop=c.loop)
            self._box = BoxQP(inner, self.d)
        return np.asarray(self._box.solve(y, Pins())[0])

    def solve(self, y: np.ndarray, pins: Pins) -> tuple[np.ndarray, str, int]:
        """Smooth one ``y (T, d)``; returns ``(x (T, d), status, iterations)``."""
        c, opti = self.config, self.opti
        y0, unit = y[0], self._unit
        ys = (y - y0) / unit
        opti.set_value(self._y, ys)
        opti.set_value(self._w, 1.0 / max(1.0, float(np.abs(ys).max())) ** 2)
        per_step = c.dt / unit  # a velocity pin in scaled steps
        scaled = {"v0": None if pins.start_velocity is None else pins.start_velocity * per_step,
                  "vend": None if pins.end_velocity is None else pins.end_velocity * per_step,
                  "end": None if pins.end is None else (pins.end - y0) / unit}
        for name, value in scaled.items():
            if (value is None) == (name in self._pin):
                raise InternalError(f"internal error: pin {name} does not match this backend")
            if value is not None:
                opti.set_value(self._pin[name], value.reshape(1, -1))
        for cell, b in zip(self.cells, self._cell_b, strict=True):
            opti.set_value(b, (cell.b - cell.A @ y0) / unit)
        plain = not self.cells and not any(self.pinned)
        if plain:  # the box solution inside the ball: feasible and close to the optimum
            guess = self._inner_box(y)
        else:
            guess, _ = restore_feasibility(y, c)  # a feasible start for the bounds
        opti.set_initial(self._x, (guess - y0) / unit)
        try:
            sol: Any = opti.solve_limited()  # returns at the iteration limit too
        except RuntimeError:  # CasADi raises on IPOPT failures; the status says which
            sol = opti.debug
        stats = opti.stats()
        ret = str(stats.get("return_status", "unknown"))
        iters = int(stats.get("iter_count", 0))
        if ret in _INFEASIBLE and plain:  # feasible by construction: IPOPT lost its way
            log.warning("l2 smoother: IPOPT %s on a feasible problem; returning the box "
                        "solution inside the Euclidean bounds (feasible, not optimal)", ret)
            return guess, "solved_inaccurate", iters
        if ret in _INFEASIBLE:
            reason = f"IPOPT: {ret} ({c.T} steps, vmax = {c.vmax:.6g}, amax = {c.amax:.6g})"
            raise InfeasibleError("no trajectory meets the Euclidean bounds and constraints",
                                  [reason])
        x = y0 + unit * np.array(sol.value(self._x), dtype=float).reshape(c.T, self.d)
        if not np.isfinite(x).all():
            raise InfeasibleError("IPOPT returned no usable trajectory", [f"IPOPT: {ret}"])
        x[0] = y[0]
        if not within_bounds(x, c):
            x, s = restore_feasibility(x, c)
            log.debug("l2 smoother: restored feasibility by scaling %.3g", s)
        problems = pins_ok(x, c, pins) + cells_missed(x, self.cells)
        if problems:
            raise InfeasibleError("the smoother could not meet the constraints",
                                  [f"IPOPT: {ret}", *problems])
        return x, ("solved" if ret in _OK else "solved_inaccurate"), iters
