r"""Exact finishing for the box smoother: a primal-dual active-set method per axis.

OSQP's ADMM is stopped at a loose tolerance; its iterate names (almost) the right active
constraints. For one axis the QP is

.. math::  \min_x \tfrac12 x^\top P x + q^\top x \quad \text{s.t.} \quad l \le C x \le u,

and for an active set :math:`S` (rows held at a bound :math:`b_S`) the KKT system reduces to
:math:`(C_S P^{-1} C_S^\top)\,\lambda_S = -C_S P^{-1} q - b_S`,
:math:`x = -P^{-1}(q + C_S^\top \lambda_S)`. ``G = C P^{-1} C^T`` and ``H = P^{-1} C^T`` are
formed once; each iteration is a Cholesky solve of size :math:`|S|`. The set is optimal when
every inactive row is within its bounds and every multiplier has the sign of its bound
(:math:`\lambda \ge 0` at an upper bound, :math:`\le 0` at a lower one); otherwise violated rows
join and wrong-signed ones leave, a few rounds at most. An inequality row that depends on
earlier active rows (ADMM can name, say, two velocity rows and the acceleration row between
them) is dropped before factoring; it is then checked like any inactive row, so a returned
``x`` still meets every KKT condition. Returns None when it does not settle (the caller then
falls back to a tighter OSQP solve). The first active set is the rows whose ADMM multipliers
are clearly nonzero.
"""
from __future__ import annotations

import numpy as np
from scipy.linalg import lapack

__all__ = ["AxisActiveSet"]


class AxisActiveSet:
    """Active-set finisher for ``min ½xᵀPx + qᵀx  s.t.  l <= C x <= u`` (one axis)."""

    def __init__(self, C: np.ndarray, P: np.ndarray, *, max_rounds: int = 3) -> None:
        self.C = np.ascontiguousarray(C, dtype=float)  # (m, T)
        self.P_inv = np.linalg.inv(np.asarray(P, dtype=float))  # (T, T)
        self.Ht = np.ascontiguousarray((self.P_inv @ self.C.T).T)  # (m, T) = (P^-1 C^T)^T
        self.G = self.C @ self.Ht.T  # (m, m)
        self.max_rounds = max_rounds

    def solve(self, q: np.ndarray, lo: np.ndarray, hi: np.ndarray, dual: np.ndarray,
              threshold: float, tol: float = 1e-12) -> np.ndarray | None:
        """Exact minimizer ``x (T,)``, starting from the rows whose ADMM multiplier ``dual``
        (OSQP's ``y``) exceeds ``threshold`` in magnitude (small ones are ADMM noise)."""
        eq = lo == hi
        upper = ~eq & (dual > threshold)  # (m,) bool
        lower = ~eq & (dual < -threshold)
        x_free = -(self.P_inv @ q)  # (T,)
        base = self.C @ x_free  # (m,) = -C P^-1 q
        hi_tol, lo_tol = hi + tol, lo - tol
        for _ in range(self.max_rounds):
            idx, chol = self._factor(eq, upper, lower)
            if chol is None:  # no independent active set found: leave it to OSQP
                return None
            mult = np.zeros(len(lo))
            if idx.size:
                rhs = base[idx] - np.where(upper, hi, lo)[idx]
                lam, _ = lapack.dpotrs(chol, rhs, lower=1)
                x = x_free - lam @ self.Ht.take(idx, 0)
                mult[idx] = lam
            else:
                x = x_free
            active = eq | upper | lower
            cz = self.C @ x  # (m,)
            leave_up = upper & (mult < -tol)  # wrong-signed multipliers leave
            leave_lo = lower & (mult > tol)
            join_up = ~active & (cz > hi_tol)  # violated rows join
            join_lo = ~active & (cz < lo_tol)
            if not (leave_up | leave_lo | join_up | join_lo).any():
                return x
            upper = (upper & ~leave_up) | join_up
            lower = (lower & ~leave_lo) | join_lo
        return None

    def _factor(self, eq: np.ndarray, upper: np.ndarray,
                lower: np.ndarray) -> tuple[np.ndarray, np.ndarray | None]:
        """Cholesky factor of ``G`` on the active rows. A row that depends on earlier ones
        (a pivot below 1e-9 of its diagonal) leaves ``upper``/``lower`` (changed in place).
        Returns ``(rows, factor)``; the factor is None when an equality row depends."""
        for _ in range(len(eq)):
            idx = np.flatnonzero(eq | upper | lower)
            if not idx.size:
                return idx, np.zeros((0, 0))
            g = self.G.take(idx, 0).take(idx, 1)
            chol, info = lapack.dpotrf(g, lower=1)
            if info == 0:
                small = np.flatnonzero(np.diagonal(chol) ** 2 <= 1e-9 * np.diagonal(g))
                if not small.size:
                    return idx, chol
                info = int(small[0]) + 1
            bad = idx[info - 1]
            if eq[bad]:
                break
            upper[bad] = lower[bad] = False
        return np.zeros(0, dtype=int), None
