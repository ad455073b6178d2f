r"""Exact batch kernel for the plain box problem, compiled with numba.

Per axis the box smoother's plain problem (no pins, no cells, no jerk term) is, with the start
translated to the origin and ``x_0 = 0`` eliminated (``n = T - 1`` unknowns),

.. math::  \min_x \tfrac12\|x - y\|^2 \quad\text{s.t.}\quad |(Cx)_r| \le 1,

where the ``m = 2T - 3`` rows of ``C`` are interleaved in time (row ``2t``: the velocity
``(x_{t+1} - x_t)/(v_{\max}\Delta t)``, row ``2t+1``: the acceleration
``(x_{t+2} - 2x_{t+1} + x_t)/(a_{\max}\Delta t^2)``), so every matrix below is banded.

The kernel has two phases:

1. **Find the active set** with a semismooth Newton method on the augmented Lagrangian
   ``φ(x) = ½‖x − y‖² + (ρ/2) Σ_r dist²((Cx)_r + λ_r/ρ, [−1, 1])``: the generalized Hessian
   ``I + ρ C_Jᵀ C_J`` is pentadiagonal and positive definite (no dependent-row trouble), the
   step length is the exact minimizer along the Newton direction (φ is piecewise quadratic;
   the breakpoints are sorted and walked). ρ is raised along a short continuation schedule with
   λ = 0, then λ takes augmented-Lagrangian updates at the last ρ.
2. **Solve exactly** on that active set: the dual system ``(C_A C_Aᵀ) μ = C_A y − s_A`` is
   banded (half-bandwidth 4) and factored by Cholesky; a row that depends on earlier active rows
   is dropped (then checked like any inactive row); ``x = y − C_Aᵀ μ``. The answer is accepted
   only if every KKT condition holds to ``tol``: each row within its bound and each multiplier of
   the sign of its bound (stationarity holds by construction). Otherwise λ is updated and phase 1
   resumes, a bounded number of times; a problem that never passes is reported as unsolved
   (``status 0``) and the caller solves it with OSQP instead.

Nothing here is trusted blindly: the caller re-checks the bounds of every returned trajectory.
"""
from __future__ import annotations

from typing import Any

import numpy as np

__all__ = ["AxisKernel", "available"]

_RHOS = (0.03, 0.3, 3.0, 30.0, 300.0)  # continuation of the penalty; the last is the ALM ρ
_NEWTON_MAX = 60  # Newton steps per ρ
_OUTER_MAX = 8  # augmented-Lagrangian rounds at the last ρ (each ends in an exact solve)
REG = 1e-12  # relative diagonal lift for degenerate active sets (least-norm multipliers)

_nb: Any
try:  # without numba the callers use OSQP (available() is False)
    import numba as _nb
except ImportError:  # pragma: no cover
    _nb = None


def _jit(fn):  # type: ignore[no-untyped-def]
    if _nb is None:  # pragma: no cover
        return fn
    return _nb.njit(cache=True, nogil=True)(fn)


def _row_table(m: int, dv: float, da: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Rows of C over x_full (x_0 included): first column, coefficients (m, 3), count."""
    t0 = np.arange(m) // 2
    coef = np.zeros((m, 3))
    coef[0::2, :2] = (-1.0 / dv, 1.0 / dv)
    coef[1::2] = (1.0 / da, -2.0 / da, 1.0 / da)
    count = np.where(np.arange(m) % 2 == 0, 2, 3)
    return t0.astype(np.int64), coef, count.astype(np.int64)



@_jit
def _apply_c(x, rt, rc, rk, z):  # type: ignore[no-untyped-def]
    """z = C x for x (n,) = x_1..x_{T-1}."""
    for r in range(z.shape[0]):
        s = 0.0
        for i in range(rk[r]):
            j = rt[r] + i  # column in x_full; x_0 = 0
            if j >= 1:
                s += rc[r, i] * x[j - 1]
        z[r] = s


@_jit
def _apply_ct(e, rt, rc, rk, g):  # type: ignore[no-untyped-def]
    """g += C^T e."""
    for r in range(e.shape[0]):
        if e[r] == 0.0:
            continue
        for i in range(rk[r]):
            j = rt[r] + i
            if j >= 1:
                g[j - 1] += rc[r, i] * e[r]


@_jit
def _excess(w):  # type: ignore[no-untyped-def]
    if w > 1.0:
        return w - 1.0
    if w < -1.0:
        return w + 1.0
    return 0.0


@_jit
def _penta_solve(H, rhs, L, out):  # type: ignore[no-untyped-def]
    """Solve the pentadiagonal SPD system H (n, 3) (H[j, i] = H_{j, j-i}) by Cholesky into
    out; L (n, 3) is workspace. Returns False on a non-positive pivot."""
    n = rhs.shape[0]
    for j in range(n):
        d = H[j, 0]
        l2 = 0.0
        l1 = 0.0
        if j >= 2:
            l2 = H[j, 2] / L[j - 2, 0]
            d -= l2 * l2
        if j >= 1:
            l1 = (H[j, 1] - l2 * L[j - 1, 1]) / L[j - 1, 0]
            d -= l1 * l1
        if d <= 0.0:
            return False
        L[j, 0] = np.sqrt(d)
        L[j, 1] = l1
        L[j, 2] = l2
    for j in range(n):
        s = rhs[j]
        if j >= 1:
            s -= L[j, 1] * out[j - 1]
        if j >= 2:
            s -= L[j, 2] * out[j - 2]
        out[j] = s / L[j, 0]
    for j in range(n - 1, -1, -1):
        s = out[j]
        if j + 1 < n:
            s -= L[j + 1, 1] * out[j + 1]
        if j + 2 < n:
            s -= L[j + 2, 2] * out[j + 2]
        out[j] = s / L[j, 0]
    return True


@_jit
def _step_length(w, s, rd, dd, rho, bp, dA, dB):  # type: ignore[no-untyped-def]
    """Exact minimizer over tau in [0, 1] of phi(x + tau d): phi' is piecewise linear and
    nondecreasing in tau; walk its sorted breakpoints (bp, dA, dB: (2m,) workspace)."""
    m = w.shape[0]
    A = rd
    B = dd
    k = 0
    for r in range(m):
        wr = w[r]
        sr = s[r]
        if wr > 1.0 or (wr == 1.0 and sr > 0.0):  # hinges active just after tau = 0
            A += rho * sr * (wr - 1.0)
            B += rho * sr * sr
        elif wr < -1.0 or (wr == -1.0 and sr < 0.0):
            A += rho * sr * (wr + 1.0)
            B += rho * sr * sr
        if sr == 0.0:
            continue
        inv = 1.0 / sr
        for bound in (1.0, -1.0):
            tau = (bound - wr) * inv
            if 0.0 < tau < 1.0:
                sign = 1.0 if (sr > 0.0) == (bound > 0.0) else -1.0  # moving outside or in
                bp[k] = tau
                dA[k] = sign * rho * sr * (wr - bound)
                dB[k] = sign * rho * sr * sr
                k += 1
    for i in range(1, k):  # insertion sort of the breakpoints (k is small), carrying dA, dB
        t, a_, b_ = bp[i], dA[i], dB[i]
        j = i - 1
        while j >= 0 and bp[j] > t:
            bp[j + 1] = bp[j]
            dA[j + 1] = dA[j]
            dB[j + 1] = dB[j]
            j -= 1
        bp[j + 1] = t
        dA[j + 1] = a_
        dB[j + 1] = b_
    for i in range(k):
        if A + B * bp[i] >= 0.0:
            return min(max(-A / B, 0.0), bp[i])
        A += dA[i]
        B += dB[i]
    if A + B >= 0.0:
        return min(max(-A / B, 0.0), 1.0)
    return 1.0


@_jit
def _newton(x, y, lam, rho, rt, rc, rk, max_iter, ws):  # type: ignore[no-untyped-def]
    """Minimize phi for fixed (lam, rho) from x (in place). Returns the steps taken, or -1."""
    n = x.shape[0]
    m = lam.shape[0]
    z, w, e, sd, bp, dA, dB, g, d, H, L, inside = ws[0], ws[1], ws[2], ws[3], ws[4], ws[5], \
        ws[6], ws[7], ws[8], ws[9], ws[10], ws[11]
    inv_rho = 1.0 / rho
    for it in range(max_iter):
        _apply_c(x, rt, rc, rk, z)
        for r in range(m):
            w[r] = z[r] + lam[r] * inv_rho
            e[r] = rho * _excess(w[r])
            inside[r] = e[r] == 0.0
        for j in range(n):
            g[j] = y[j] - x[j]
            H[j, 0] = 1.0
            H[j, 1] = 0.0
            H[j, 2] = 0.0
        for r in range(m):
            if inside[r]:
                continue
            for a in range(rk[r]):  # -gradient and the generalized Hessian I + rho C_J^T C_J
                ja = rt[r] + a - 1
                if ja < 0:
                    continue
                g[ja] -= rc[r, a] * e[r]
                for b in range(a + 1):
                    jb = rt[r] + b - 1
                    if jb >= 0:
                        H[ja, a - b] += rho * rc[r, a] * rc[r, b]
        if not _penta_solve(H, g, L, d):
            return -1
        rd = 0.0
        dd = 0.0
        for j in range(n):
            rd += (x[j] - y[j]) * d[j]
            dd += d[j] * d[j]
        if dd == 0.0:
            return it
        _apply_c(d, rt, rc, rk, sd)
        tau = _step_length(w, sd, rd, dd, rho, bp, dA, dB)
        for j in range(n):
            x[j] += tau * d[j]
        if tau == 1.0:  # converged when no piece changed
            same = True
            for r in range(m):
                if ((_excess(w[r] + sd[r]) == 0.0) != inside[r]):
                    same = False
                    break
            if same:
                return it + 1
    return max_iter


@_jit
def _exact(y, sgn, rt, rc, rk, Gb, tol, x, ws, reg):  # type: ignore[no-untyped-def]
    """Solve on the active set ``sgn`` and check KKT; True when x (written) is optimal to
    ``tol``. With ``reg == 0`` a row that depends on earlier active rows is dropped (set to 0
    in ``sgn``, in place); with ``reg > 0`` the diagonal is raised by that fraction instead,
    which picks (nearly) the least-norm multipliers of a degenerate active set."""
    m = sgn.shape[0]
    n = x.shape[0]
    K = Gb.shape[1] - 1  # half-bandwidth of C C^T in the interleaved order
    c, Lb, mu, z = ws[12], ws[13], ws[14], ws[15]
    _apply_c(y, rt, rc, rk, c)
    for j in range(m):
        act_j = sgn[j] != 0.0
        for i in range(min(K, j), 0, -1):
            p = j - i
            v = Gb[j, i] if (act_j and sgn[p] != 0.0) else 0.0
            for q in range(max(j - K, p - K, 0), p):
                v -= Lb[j, j - q] * Lb[p, p - q]
            Lb[j, i] = v / Lb[p, 0]
        diag = Gb[j, 0] * (1.0 + reg) if act_j else 1.0
        dsq = diag
        for i in range(1, min(K, j) + 1):
            dsq -= Lb[j, i] * Lb[j, i]
        if act_j and dsq <= (1e-9 if reg == 0.0 else 0.0) * diag:  # dependent row: drop it
            sgn[j] = 0.0
            for i in range(1, K + 1):
                Lb[j, i] = 0.0
            dsq = 1.0
        Lb[j, 0] = np.sqrt(dsq)
    for j in range(m):  # forward
        s = (c[j] - sgn[j]) if sgn[j] != 0.0 else 0.0
        for i in range(1, min(K, j) + 1):
            s -= Lb[j, i] * mu[j - i]
        mu[j] = s / Lb[j, 0]
    for j in range(m - 1, -1, -1):  # backward
        s = mu[j]
        for i in range(1, min(K, m - 1 - j) + 1):
            s -= Lb[j + i, i] * mu[j + i]
        mu[j] = s / Lb[j, 0]
    for j in range(m):
        if sgn[j] == 0.0:
            mu[j] = 0.0
        mu[j] = -mu[j]
    for j in range(n):
        x[j] = y[j]
    _apply_ct(mu, rt, rc, rk, x)  # x = y - C_A^T mu
    _apply_c(x, rt, rc, rk, z)
    for j in range(m):
        if sgn[j] > 0.0 and mu[j] > tol:  # mu holds -multiplier here
            return False
        if sgn[j] < 0.0 and mu[j] < -tol:
            return False
        if z[j] > 1.0 + tol or z[j] < -1.0 - tol:
            return False
    return True


@_jit
def _solve_all(Y, rt, rc, rk, Gb, rhos, newton_max, outer_max, tol, X, steps, ws):  # type: ignore[no-untyped-def]
    N, n = Y.shape
    m = rt.shape[0]
    lam = np.empty(m)
    sgn = np.empty(m)
    sgn0 = np.empty(m)
    for i in range(N):
        y = Y[i]
        x = X[i]
        for j in range(n):
            x[j] = y[j]
        lam[:] = 0.0
        total = 0
        ok = True
        for k in range(len(rhos) - 1):
            s = _newton(x, y, lam, rhos[k], rt, rc, rk, newton_max, ws)
            if s < 0:
                ok = False
                break
            total += s
        steps[i] = -1
        if not ok:
            continue
        rho = rhos[len(rhos) - 1]
        for _ in range(outer_max):
            s = _newton(x, y, lam, rho, rt, rc, rk, newton_max, ws)
            if s < 0:
                break
            total += s
            _apply_c(x, rt, rc, rk, ws[0])
            for r in range(m):
                lam[r] = rho * _excess(ws[0][r] + lam[r] / rho)
                sgn[r] = 1.0 if lam[r] > 0.0 else (-1.0 if lam[r] < 0.0 else 0.0)
            sgn0[:] = sgn
            if (_exact(y, sgn, rt, rc, rk, Gb, tol, ws[16], ws, 0.0)
                    or (np.any(sgn != sgn0)  # a degenerate set: least-norm multipliers
                        and _exact(y, sgn0, rt, rc, rk, Gb, tol, ws[16], ws, REG))):
                x[:] = ws[16]
                steps[i] = max(total, 1)
                break


def available() -> bool:
    """True when numba is installed (the kernel is compiled); else callers use OSQP."""
    return _nb is not None


def cached() -> bool:
    """True when numba's on-disk cache holds a compiled kernel for this source (loading takes
    about a second), False when the first call would compile it (10-15 s). Reads numba's cache
    index (internal API): any surprise there counts as not cached."""
    if _nb is None:
        return False
    try:
        return bool(_solve_all._cache._cache_file._load_index())  # type: ignore[attr-defined]
    except (AttributeError, OSError, EOFError, ValueError):
        return False


def _workspace(n: int, m: int, K: int) -> tuple[np.ndarray, ...]:
    """Scratch arrays (a plain tuple, so numba can cache the compiled kernel): z w e sd bp dA
    dB g d H L inside (Newton), c Lb mu z2 (exact solve), xe (its result)."""
    f = np.empty
    return (f(m), f(m), f(m), f(m), f(2 * m), f(2 * m), f(2 * m), f(n), f(n), f((n, 3)),
            f((n, 3)), np.empty(m, np.bool_), f(m), np.zeros((m, K + 1)), f(m), f(m), f(n))


class AxisKernel:
    """Compiled exact solver for the plain one-axis problem of a fixed ``(T, dv, da)``."""

    K = 4  # half-bandwidth of C C^T with interleaved rows

    def __init__(self, T: int, dv: float, da: float) -> None:
        self.n, self.m = T - 1, 2 * T - 3
        self.rt, self.rc, self.rk = _row_table(self.m, dv, da)
        C = np.zeros((self.m, T))
        for r in range(self.m):
            C[r, self.rt[r]:self.rt[r] + self.rk[r]] = self.rc[r, :self.rk[r]]
        G = C[:, 1:] @ C[:, 1:].T
        self.Gb = np.zeros((self.m, self.K + 1))  # Gb[j, i] = G[j, j-i]
        for i in range(self.K + 1):
            self.Gb[i:, i] = np.diagonal(G, -i)
        self.rhos = np.array(_RHOS)

    def solve(self, Y: np.ndarray, tol: float = 1e-10) -> tuple[np.ndarray, np.ndarray]:
        """``Y (N, T-1)`` (start at the origin, removed) → ``(X (N, T-1), steps (N,))``;
        ``steps[i] < 0`` marks a problem the kernel did not certify (its row of X is junk)."""
        Y = np.ascontiguousarray(Y, dtype=np.float64)
        X = np.empty_like(Y)
        steps = np.empty(Y.shape[0], dtype=np.int64)
        ws = _workspace(self.n, self.m, self.K)  # per call: the kernel releases the GIL
        _solve_all(Y, self.rt, self.rc, self.rk, self.Gb, self.rhos, _NEWTON_MAX, _OUTER_MAX,
                   float(tol), X, steps, ws)
        return X, steps
