r"""Set-up-free exact solver for small batches of the box smoother's plain problem (numpy only).

Per axis, with the start translated to the origin and ``x_0 = 0`` eliminated (``n = T - 1``
unknowns), the plain problem (no pins, no cells, no jerk term, no loop) is

.. math::  \min_x \tfrac12\|x - y\|^2 \quad\text{s.t.}\quad |(Cx)_r| \le 1,

the ``m = 2T - 3`` rows of ``C`` being the velocities ``(x_{t+1} - x_t)/(v_{\max}\Delta t)``
and the accelerations ``(x_{t+2} - 2x_{t+1} + x_t)/(a_{\max}\Delta t^2)``: the projection of
``y`` on a polyhedron. It is solved by the dual active-set method of Goldfarb and Idnani
(with the Hessian ``I``): from ``x = y`` it adds the most violated one-sided constraint
``\pm (Cx)_r \le 1``, moving ``x`` and the multipliers ``u \ge 0`` of the active set along
``x = y - N u`` (``N`` the active normals) and dropping a constraint whose multiplier reaches
zero on the way, until no constraint is violated by more than ``tol``. Stationarity and
``u \ge 0`` hold throughout, so the result is the QP's unique minimizer; the method ends in
finitely many steps (a dependent normal is handled by a step of the multipliers alone).
More than ``max_steps`` steps (round-off trouble) returns None: the caller solves that
problem with OSQP.

Nothing to set up beyond numpy (no scipy, osqp or numba import): ``ltlkit smooth`` on a few
trajectories pays only for the solve. Dense ``O(m^3)`` factorizations: meant for the few
problems the batched solver does not certify (:mod:`ltlkit.synthesis.smoother_exact` hands
them over while their work is at most ``DENSE_MAX_WORK``).
"""
from __future__ import annotations

import numpy as np

__all__ = ["AxisDense"]


class AxisDense:
    """Exact solver of the plain one-axis problem for a fixed ``(T, dv, da)``, numpy only."""

    def __init__(self, T: int, dv: float, da: float, *, max_steps: int = 0) -> None:
        n = T - 1
        eye = np.eye(T)
        d1 = (eye[1:] - eye[:-1]) / dv                        # (T-1, T)
        d2 = (eye[2:] - 2 * eye[1:-1] + eye[:-2]) / da          # (T-2, T)
        self.C = np.vstack([d1, d2])[:, 1:].copy()              # (m, n): x_0 = 0 removed
        self.G = self.C @ self.C.T                              # (m, m) Gram matrix of rows
        self.n, self.m = n, self.C.shape[0]
        self.max_steps = max_steps or 20 * self.m
        self.last_steps = 0  # active-set steps of the last solve

    def solve(self, y: np.ndarray, tol: float = 1e-12) -> np.ndarray | None:
        """The minimizer ``x (n,)`` for ``y (n,)`` (start at the origin, removed), or None."""
        C = self.C
        x = np.array(y, dtype=float)
        rows: list[int] = []        # active rows of C
        signs: list[float] = []     # their side: +1 for C_r x <= 1, -1 for -C_r x <= 1
        u = np.zeros(0)             # their multipliers (>= 0)
        steps = 0
        while True:
            cx = C @ x
            excess = np.abs(cx) - 1.0
            if rows:
                excess[rows] = -np.inf
            p = int(np.argmax(excess))
            if excess[p] <= tol:
                self.last_steps = steps
                return x
            side = 1.0 if cx[p] > 0 else -1.0
            normal = side * C[p]                                 # (n,)
            u_p = 0.0
            while True:                                          # add constraint p
                steps += 1
                if steps > self.max_steps:
                    return None
                if rows:
                    sg = np.array(signs)
                    ntn = self.G[np.ix_(rows, rows)] * sg[:, None] * sg[None, :]  # N^T N
                    ntp = sg * side * self.G[rows, p]                             # N^T n_p
                    try:
                        r = np.linalg.solve(ntn, ntp)
                    except np.linalg.LinAlgError:
                        return None
                    z = normal - (sg * r) @ C[rows]
                else:
                    r, z = np.zeros(0), normal
                viol = float(normal @ x) - 1.0
                zz = float(z @ normal)
                full = viol / zz if zz > 1e-14 * float(normal @ normal) else np.inf
                pos = r > 1e-14
                part, k = np.inf, -1
                if pos.any():
                    ratios = np.where(pos, u / np.where(pos, r, 1.0), np.inf)
                    k = int(np.argmin(ratios))
                    part = float(ratios[k])
                if not np.isfinite(full) and not np.isfinite(part):
                    return None                                  # infeasible: cannot happen
                t = min(full, part)
                if np.isfinite(full) and full <= part:
                    x = x - t * z
                    u = np.append(u - t * r, u_p + t)
                    rows.append(p)
                    signs.append(side)
                    break
                if np.isfinite(full):
                    x = x - t * z
                u = u - t * r
                u_p += t
                u = np.delete(u, k)                              # constraint k leaves
                del rows[k], signs[k]
