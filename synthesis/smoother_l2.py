"""The ``l2`` smoother backend: Euclidean speed and acceleration limits with CasADi + IPOPT.

CasADi is imported when an :class:`L2NLP` is built, never by ``import ltlkit``.
"""
from __future__ import annotations

import logging
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ltlkit.errors import InfeasibleError, MissingDependencyError
from ltlkit.synthesis.smoother import (
    CellConstraint,
    Pins,
    SmootherConfig,
    cells_missed,
    pins_ok,
    restore_feasibility,
    within_bounds,
)

__all__ = ["L2NLP"]

log = logging.getLogger(__name__)

_OK = {"Solve_Succeeded", "Solved_To_Acceptable_Level"}
_INFEASIBLE = {"Infeasible_Problem_Detected", "Restoration_Failed"}


@dataclass
class L2NLP:
    r"""CasADi ``Opti`` + IPOPT backend for Euclidean (true speed) bounds.

    .. math::

        \min_{x \in \mathbb{R}^{T \times d}} \; \|x - y\|_2^2 + w \|\Delta^3 x\|_2^2
        \quad \text{s.t.} \quad x_0 = y_0,\;
        \|x_{t+1} - x_t\|_2^2 \le (v_{\max}\,\Delta t)^2,\;
        \|x_{t+2} - 2x_{t+1} + x_t\|_2^2 \le (a_{\max}\,\Delta t^2)^2,

    plus the optional pins and ``A_c x_{t_c} \le b_c`` cells of the box backend. The problem
    is built once with ``y`` as a parameter; each trajectory sets the parameter and warm-starts
    from its own feasible scaling. IPOPT's answer is checked against the bounds and, where it
    is a hair outside (IPOPT's tolerances are relative), scaled back about the start point.
    """

    config: SmootherConfig
    d: int
    cells: tuple[CellConstraint, ...] = ()
    pinned: tuple[bool, bool, bool] = (False, False, False)  # start velocity, end, end velocity
    opti: Any = field(init=False, repr=False)

    def __post_init__(self) -> None:
        try:
            import casadi as ca
        except ImportError as exc:  # pragma: no cover - casadi is a core dependency
            raise MissingDependencyError("casadi", "l2") from exc
        c, T, d = self.config, self.config.T, self.d
        opti = ca.Opti()
        x = opti.variable(T, d)
        y = opti.parameter(T, d)
        v = x[1:, :] - x[:-1, :]  # (T-1, d)
        a = x[2:, :] - 2 * x[1:-1, :] + x[:-2, :]  # (T-2, d)
        objective = ca.sumsqr(x - y)
        if c.jerk_weight:
            objective += c.jerk_weight * ca.sumsqr(a[1:, :] - a[:-1, :])
        opti.minimize(objective)
        opti.subject_to(x[0, :] == y[0, :])
        # normalized, so IPOPT's absolute tolerances are relative to the bounds
        opti.subject_to(ca.sum2(v ** 2) / c.dv ** 2 <= 1)
        opti.subject_to(ca.sum2(a ** 2) / c.da ** 2 <= 1)
        for cell in self.cells:
            opti.subject_to(ca.mtimes(ca.DM(cell.A), x[cell.step, :].T) <= ca.DM(cell.b))
        self._pin = {}
        for name, used, expr in (("v0", self.pinned[0], v[0, :] / c.dt),
                                 ("end", self.pinned[1], x[-1, :]),
                                 ("vend", self.pinned[2], v[-1, :] / c.dt)):
            if used:
                self._pin[name] = opti.parameter(1, d)
                opti.subject_to(expr == self._pin[name])
        opti.solver("ipopt", {"print_time": False},
                    {"print_level": 0, "sb": "yes", "tol": 1e-10, "constr_viol_tol": 1e-10,
                     "acceptable_tol": 1e-8, "max_iter": 500})
        self.opti, self._x, self._y = opti, x, y

    def solve(self, y: np.ndarray, pins: Pins) -> tuple[np.ndarray, str, int]:
        """Smooth one ``y (T, d)``; returns ``(x (T, d), status, iterations)``."""
        c, opti = self.config, self.opti
        opti.set_value(self._y, y)
        for name, value in (("v0", pins.start_velocity), ("vend", pins.end_velocity),
                            ("end", pins.end)):
            if (value is None) == (name in self._pin):
                raise ValueError(f"internal error: pin {name} does not match this backend")
            if value is not None:
                opti.set_value(self._pin[name], value.reshape(1, -1))
        guess, _ = restore_feasibility(y, c)  # a feasible start for the bounds
        opti.set_initial(self._x, guess)
        try:
            sol: Any = opti.solve_limited()  # returns at the iteration limit too
        except RuntimeError:  # CasADi raises on IPOPT failures; the status says which
            sol = opti.debug
        stats = opti.stats()
        ret = str(stats.get("return_status", "unknown"))
        iters = int(stats.get("iter_count", 0))
        if ret in _INFEASIBLE:
            reason = f"IPOPT: {ret} ({c.T} steps, vmax = {c.vmax:.6g}, amax = {c.amax:.6g})"
            raise InfeasibleError("no trajectory meets the Euclidean bounds and constraints",
                                  [reason])
        x = np.array(sol.value(self._x), dtype=float).reshape(c.T, self.d)
        if not np.isfinite(x).all():
            raise InfeasibleError("IPOPT returned no usable trajectory", [f"IPOPT: {ret}"])
        x[0] = y[0]
        if not within_bounds(x, c):
            x, s = restore_feasibility(x, c)
            log.debug("l2 smoother: restored feasibility by scaling %.3g", s)
        problems = pins_ok(x, c, pins) + cells_missed(x, self.cells)
        if problems:
            raise InfeasibleError("the smoother could not meet the constraints",
                                  [f"IPOPT: {ret}"] + problems)
        return x, ("solved" if ret in _OK else "solved_inaccurate"), iters
