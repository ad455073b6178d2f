"""The ``box`` smoother backend: per-axis velocity/acceleration bounds as one OSQP QP.

Built by :class:`~ltlkit.synthesis.smoother.Smoother`; osqp and scipy are imported here only.
"""
from __future__ import annotations

import logging
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ltlkit.errors import InfeasibleError, MissingDependencyError

from .smoother_base import (
    BOUND_RTOL,
    CellConstraint,
    Pins,
    SmootherConfig,
    cells_missed,
    pins_ok,
    restore_feasibility,
    seam_rows,
    within_bounds,
)

__all__ = ["BoxQP"]

log = logging.getLogger(__name__)

_FINISHER_MAX_T = 400  # longer trajectories rely on OSQP alone (tighter re-solves)
#: solver="auto", plain problems the numpy path does not take (T above
#: ``smoother_exact.MAX_T``): the compiled kernel is loaded only for batches of at least this
#: many axis problems (about 1 s from numba's on-disk cache), or KERNEL_MIN_PROBLEMS_COMPILE
#: when it would first have to be compiled (10-15 s on a machine's first use); once loaded in a
#: process it serves every such batch (and small batches of shorter trajectories, see
#: ``smoother_exact.KERNEL_WARM_MAX_PROBLEMS``).
KERNEL_MIN_PROBLEMS = 2000
KERNEL_MIN_PROBLEMS_COMPILE = 40_000
_KERNELS: dict[tuple[int, float, float], Any] = {}  # loaded kernels, per (T, dv, da)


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
    ``x_{T-1} = x_{end}`` (pins), ``A_c x_{t_c} \le b_c`` (cells) and, with a loop, the same
    bounds on the differences across the seam (:func:`~.smoother_base.seam_rows`). In OSQP
    form: ``P = I + w D_3^\top D_3`` per axis, ``q = -(y - y_0)``; rows per axis (axis-major)
    are start (1), velocity (T-1), acceleration (T-2), seam velocity and accelerations (with a
    loop), end point (1, only when pinned), then the cell rows. Between trajectories only ``q``
    changes (``l``, ``u`` too when pins or cells do); OSQP warm-starts from its last iterate.

    Exactness: ADMM runs to a loose ``eps`` with polishing. An answer counts as exact only if
    it meets every row to 1e-9 relative and passes a KKT check (stationarity, complementary
    slackness); otherwise the active set named by ADMM's multipliers is solved exactly per
    axis (:mod:`ltlkit.synthesis._active_set`); failing that, ADMM continues at ``eps/10``
    and then ``fallback_eps``, and a last hair outside the bounds is removed by
    :func:`~ltlkit.synthesis.smoother.restore_feasibility`. Infeasible problems raise
    :class:`InfeasibleError`.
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
        d = self.d  # all axes in one QP (faster than one 1-D QP per axis)
        eye = sp.identity(T, format="csr")
        d1 = eye[1:] - eye[:-1]  # (T-1, T)
        d2 = d1[1:] - d1[:-1]  # (T-2, T)
        d3 = d2[1:] - d2[:-1]  # (T-3, T)
        e0 = sp.csr_matrix(([1.0], ([0], [0])), shape=(1, T))
        e_end = sp.csr_matrix(([1.0], ([0], [T - 1])), shape=(1, T))
        seam_v, seam_a = seam_rows(T, c.loop)  # (s_v, T), (s_a, T); empty without a loop
        seam = [sp.csr_matrix(np.vstack([seam_v, seam_a]))] if c.loop is not None else []
        axis_rows = sp.vstack([e0, d1, d2, *seam] + [e_end] * self.with_end)  # (R, T)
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
                                np.full(len(seam_v), -c.dv), np.full(len(seam_a), -c.da),
                                [-inf] * self.with_end])
        self._l0 = np.concatenate([np.tile(one_l, d), np.full(self._n_cell_rows, -inf)])
        self._u0 = np.abs(self._l0)  # start rows: l = u = 0 (x'_0 = 0)
        self.solver = osqp.OSQP()
        self.solver.setup(P, np.zeros(T * d), A, self._l0.copy(), self._u0.copy(),
                          verbose=False, eps_abs=c.eps, eps_rel=c.eps, polishing=True,
                          max_iter=20000, eps_prim_inf=1e-6, eps_dual_inf=1e-6, scaling=0)
        # for residual checks: dense when small (much faster matvecs), else sparse
        dense = A.shape[0] * A.shape[1] <= 200_000
        full_p = P + sp.triu(P, 1).T  # the full symmetric P
        self._A = A.toarray() if dense else A.tocsr()
        self._At = self._A.T.copy() if dense else A.T.tocsr()
        self._P = full_p.toarray() if dense else full_p.tocsr()
        self._p_is_eye = c.jerk_weight == 0.0
        self._dirty = False  # l, u in OSQP differ from the plain bounds
        self._status_solved = osqp.SolverStatus.OSQP_SOLVED
        self._finisher: Any = None  # exact per-axis active-set finishing (axes independent)
        if not self.cells and T <= _FINISHER_MAX_T:  # dense (2T, 2T) tables: small T only
            from ltlkit.synthesis._active_set import AxisActiveSet

            p_axis = np.eye(T) + c.jerk_weight * (d3.T @ d3).toarray()
            self._finisher = AxisActiveSet(axis_rows.toarray(), p_axis)

    def solve_kernel(self, batch: np.ndarray, out: np.ndarray) -> tuple[list[int], int]:
        """Plain problems of ``batch (B, T, d)`` through the compiled exact kernel (when the
        config and ``solver`` allow), written into ``out``. Returns the indices left for OSQP
        (all of them when the kernel is not used) and the kernel's Newton steps."""
        c, (B, T, d) = self.config, batch.shape
        everything = list(range(B))
        kernel = self._kernel(B * d)
        if kernel is None:
            return everything, 0
        y0 = batch[:, :1]  # (B, 1, d)
        Y = (batch[:, 1:] - y0).transpose(0, 2, 1).reshape(B * d, T - 1)  # (B*d, T-1)
        X, steps = kernel.solve(Y)
        x = np.concatenate([np.zeros((B, d, 1)), X.reshape(B, d, T - 1)], axis=2)
        out[:] = x.transpose(0, 2, 1) + y0
        good = (steps.reshape(B, d) > 0).all(axis=1) & within_bounds(out, c)  # (B,)
        left = np.flatnonzero(~good).tolist()
        if left:
            log.debug("box smoother: kernel left %d of %d trajectories to OSQP", len(left), B)
        return left, int(steps[steps > 0].sum())

    def _kernel(self, problems: int) -> Any:
        """The loaded kernel for this config, or None when OSQP should solve."""
        c = self.config
        if c.solver in ("osqp", "numpy") or c.jerk_weight != 0.0:
            return None
        key = (c.T, c.dv, c.da)
        if key in _KERNELS:
            return _KERNELS[key]
        if c.solver == "auto" and not _KERNELS and problems < KERNEL_MIN_PROBLEMS:
            return None  # not worth loading the kernel for a small batch
        from ltlkit.synthesis import _exact_kernel

        if not _exact_kernel.available():
            if c.solver == "kernel":
                raise MissingDependencyError("numba", alternative="use solver='osqp'")
            log.info("box smoother: numba is not installed; OSQP solves every problem")
            return None
        if c.solver == "auto" and not _KERNELS and not _exact_kernel.cached():
            if problems < KERNEL_MIN_PROBLEMS_COMPILE:
                return None  # compiling would cost more than OSQP on this batch
            log.info("box smoother: compiling the exact kernel once (10-15 s, then cached)")
        _KERNELS[key] = _exact_kernel.AxisKernel(c.T, c.dv, c.da)
        return _KERNELS[key]

    def _bounds(self, y0: np.ndarray, pins: Pins) -> tuple[np.ndarray, np.ndarray]:
        T, dt = self.config.T, self.config.dt
        lo, hi = self._l0.copy(), self._u0.copy()
        base = np.arange(self.d) * self._rows  # start row of each axis block
        if pins.start_velocity is not None:
            lo[base + 1] = hi[base + 1] = pins.start_velocity * dt
        if pins.end_velocity is not None:
            lo[base + T - 1] = hi[base + T - 1] = pins.end_velocity * dt
        if pins.end is not None:
            lo[base + self._rows - 1] = hi[base + self._rows - 1] = pins.end - y0
        r = self._rows * self.d
        for c_i in self.cells:
            hi[r:r + len(c_i.b)] = c_i.b - c_i.A @ y0
            r += len(c_i.b)
        return lo, hi

    def solve(self, y: np.ndarray, pins: Pins) -> tuple[np.ndarray, str, int]:
        """Smooth one ``y (T, d)``; returns ``(x (T, d), status, iterations)``."""
        c, T = self.config, self.config.T
        y0 = y[0]
        q = -(y - y0).T.reshape(-1)  # (d*T,) axis-major
        plain = not self.cells and all(v is None for v in (pins.start_velocity, pins.end,
                                                            pins.end_velocity))
        if plain:  # translated to the start, the plain bounds never change
            lo, hi = self._l0, self._u0
            if self._dirty:
                self.solver.update(q=q, l=lo, u=hi)
            else:
                self.solver.update(q=q)
        else:
            lo, hi = self._bounds(y0, pins)
            self.solver.update(q=q, l=lo, u=hi)
        self._dirty = not plain
        iters = 0
        # loose ADMM + exact active-set finish; if that fails, continue tighter (warm)
        for stage, eps in enumerate((c.eps, c.eps / 10, self.fallback_eps)):
            if stage:
                self.solver.update_settings(eps_abs=eps, eps_rel=eps)
            res = self.solver.solve(raise_error=False)
            iters += int(res.info.iter)
            exact = self._exact(res, q, lo, hi, eps)
            if exact is not None or "infeasible" in res.info.status:
                break
        if stage:
            self.solver.update_settings(eps_abs=c.eps, eps_rel=c.eps)
        if exact is not None:
            x, status = _into_bounds(self._points(exact, y0), c, "solved")  # rounding, at most
            return x, status, iters
        x = self._points(res.x, y0)
        where = f"{T} steps, vmax = {c.vmax:.6g}, amax = {c.amax:.6g}{_pin_text(pins)}"
        infeasible = res.info.status_val != self._status_solved and "infeasible" in res.info.status
        if infeasible and not plain:  # (a plain problem is feasible: staying put is)
            raise InfeasibleError("no trajectory meets the bounds and constraints",
                                  [f"OSQP: {res.info.status} ({where})"])
        violation = self._violation(res.x, lo, hi)
        far = violation > 10 * self.fallback_eps * (1.0 + float(np.abs(res.x).max()))
        if far and not plain:  # pins or cells that OSQP could not meet: (near-)infeasible
            reason = (f"OSQP found no feasible point in {iters} iterations (constraint "
                      f"violation {violation:.3g}; {where})")
            raise InfeasibleError("no trajectory meets the bounds and constraints", [reason])
        status = "solved" if res.info.status_val == self._status_solved else "solved_inaccurate"
        if far:
            status = "solved_inaccurate"  # OSQP never got close: feasible only once scaled
        x, status = _into_bounds(x, c, status)  # a plain problem is always feasible
        problems = pins_ok(x, c, pins) + cells_missed(x, self.cells)
        if problems:
            raise InfeasibleError("the smoother could not meet the constraints",
                                  [f"OSQP: {res.info.status}", *problems])
        return x, status, iters

    def _exact(self, res: Any, q: np.ndarray, lo: np.ndarray, hi: np.ndarray,
               eps: float) -> np.ndarray | None:
        """OSQP's (polished) solution if it meets every row to 1e-9 relative, else the
        active-set finish of it if that does, else None."""
        if res.info.status_val != self._status_solved:
            return None
        tol = BOUND_RTOL * min(self.config.da, 1.0)
        z = self._A @ res.x
        if (max((z - hi).max(), (lo - z).max()) <= tol
                and self._kkt_ok(res.x, res.y, z, q, lo, hi)):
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
        T, R, finisher = self.config.T, self._rows, self._finisher
        if finisher is None:
            return None
        out = np.empty_like(q)
        for k in range(self.d):
            rows = slice(k * R, (k + 1) * R)
            xk = finisher.solve(q[k * T:(k + 1) * T], lo[rows], hi[rows], yv[rows], eps)
            if xk is None:
                return None
            out[k * T:(k + 1) * T] = xk
        return out

    def _kkt_ok(self, xv: np.ndarray, yv: np.ndarray, z: np.ndarray, q: np.ndarray,
                lo: np.ndarray, hi: np.ndarray) -> bool:
        """Stationarity ``P x + q + Aᵀy = 0`` and complementary slackness (to round-off):
        a feasible point that passes is optimal, not merely feasible."""
        scale = 1.0 + float(np.abs(q).max())
        px = xv if self._p_is_eye else self._P @ xv
        if np.abs(px + q + self._At @ yv).max() > 1e-8 * scale:
            return False
        slack = 1e-7 * min(self.config.da, 1.0)
        big = 1e-9 * scale
        # a clearly nonzero multiplier must sit at its own bound
        return not (((yv > big) & (z < hi - slack)) | ((yv < -big) & (z > lo + slack))).any()

    def _violation(self, xv: np.ndarray | None, lo: np.ndarray, hi: np.ndarray) -> float:
        """Largest constraint violation of OSQP's ``xv`` (inf when there is none)."""
        if xv is None or not np.isfinite(xv).all():
            return float("inf")
        z = self._A @ xv
        return float(max((z - hi).max(), (lo - z).max(), 0.0))

    def _points(self, xv: np.ndarray | None, y0: np.ndarray) -> np.ndarray:
        if xv is None or not np.isfinite(xv).all():  # infeasible runs return no solution
            return np.tile(y0, (self.config.T, 1))
        x = xv.reshape(self.d, self.config.T).T + y0  # (T, w)
        x[0] = y0  # the start is pinned; drop OSQP's round-off there
        return x


def _into_bounds(x: np.ndarray, c: SmootherConfig, status: str) -> tuple[np.ndarray, str]:
    """``x (T, d)`` scaled about its start into the bounds when it is outside; a scaling that
    moves it visibly (more than 1e-6 relative) makes the status "solved_inaccurate"."""
    if within_bounds(x, c):
        return x, status
    x, s = restore_feasibility(x, c)
    log.debug("box smoother: restored feasibility by scaling %.3g", s)
    return x, (status if 1.0 - s <= 1e-6 else "solved_inaccurate")


def _pin_text(pins: Pins) -> str:
    parts = [f"{name} = {np.round(v, 6).tolist()}" for name, v in
             (("start velocity", pins.start_velocity), ("end", pins.end),
              ("end velocity", pins.end_velocity)) if v is not None]
    return "".join(", " + p for p in parts)
