r"""Batched exact solver of the box smoother's plain problem, numpy only (no set-up to speak of).

Per axis, with the start translated to the origin and ``x_0 = 0`` eliminated (``n = T - 1``
unknowns), the plain problem (no pins, no cells, no jerk term, no loop) is

.. math::  \min_x \tfrac12\|x - y\|^2 \quad\text{s.t.}\quad |(Cx)_r| \le 1,

the ``m = 2T - 3`` rows of ``C`` interleaved in time (row ``2t``: the velocity
``(x_{t+1} - x_t)/(v_{\max}\Delta t)``, row ``2t+1``: the acceleration
``(x_{t+2} - 2x_{t+1} + x_t)/(a_{\max}\Delta t^2)``). All the axis problems of a batch are
solved together, every step one array operation over the batch:

1. **Guess the active set** with over-relaxed ADMM on ``z = Cx``, ``z \in [-1, 1]``. The
   penalty ``ρ_r`` of a row is ``_RHO / (|C_r| \sqrt{||CᵀC||})`` (free of the unit of length;
   a velocity row gets a larger one than an acceleration row, which halves the iterations
   that one ``ρ`` for all rows needs) times a power of 8, fixed per group of problems, that
   grows with how far ``y`` lies outside the bounds (``max |C y|``; ADMM's best penalty grows
   with it). Polishes come early and then at doubling intervals (``_STAGES``): on the
   benchmark's walks nine in ten problems are certified after 35 iterations, nearly all after
   70. The x-update is then a product with a
   matrix formed once per ``(T, v_{\max}\Delta t, a_{\max}\Delta t^2)`` and group: an
   iteration is one ``(B, m) @ (m, m)`` product and a clip, in float32 (it only names rows).
   The guess: rows whose scaled multiplier ``u`` is clearly nonzero, with its sign.
2. **Solve exactly** on that set (a primal-dual active-set polish): the dual system
   ``(C_A C_A^\top)\,μ = C_A y - s_A``, ``x = y - C_A^\top μ`` in float64; for up to
   ``_DENSE_MAX`` problems the active Grams are packed and solved in one call (a row that
   depends on the other active rows makes its Gram singular: a ridge of ``1e-15`` of the
   diagonal keeps the solve defined and the check below rejects what it spoils), for more a
   banded Cholesky of the active rows packed in order (half-bandwidth 4 still) runs
   vectorized over the batch and drops a dependent row from the set. The answer is accepted
   only if every KKT condition holds to ``tol`` (or, for ``y`` far outside the bounds, to
   round-off, ``1e-13 max|C y|``): every active row at its bound, every row within its
   bounds and every multiplier of the sign of its bound (stationarity holds by construction);
   so an accepted ``x`` is the QP's unique minimizer. Otherwise violated rows join and
   wrong-signed ones leave (``_ROUNDS`` rounds); problems still not certified take more ADMM
   iterations (from where they were) and are polished again (``_STAGES``).

A problem not certified after the last stage is reported as unsolved; the caller solves it
another way (:mod:`ltlkit.synthesis.smoother_exact`: the dense active-set method, then OSQP).
Nothing here is trusted blindly: the caller re-checks the bounds.
"""
from __future__ import annotations

import numpy as np

from ._blas import one_blas_thread

__all__ = ["MAX_T", "ONE_BLAS_THREAD_WORK", "BatchExact"]

#: longest trajectory taken (the ADMM matrix is dense, (2T, 2T))
MAX_T = 200
#: problems solved together (larger batches go in chunks)
CHUNK = 2048
#: a solve limits BLAS to one thread (:mod:`ltlkit.synthesis._blas`) where its ADMM product
#: has at least this many multiply-adds (problems x m²: from 28 problems at T = 50, 2 at
#: T = 200); OpenBLAS runs smaller products on one thread by itself (its threshold, 2^18). At
#: load 5 on the 2-core machine, 100 and 200 axis problems at T = 50 took 4.7 and 2.7 ms
#: per problem with OpenBLAS's two threads, 0.26 and 0.17 ms on one
ONE_BLAS_THREAD_WORK = 2 ** 18
_F = np.float32
_RHO = 100.0  # a row's ADMM penalty times its norm and sqrt(||CᵀC||) (rows scaled to bounds of 1)
_FAR = 20.0  # ... for problems with max |C y| about this; ρ grows with max |C y| / _FAR
_BUCKET = 8.0  # in factors of this
_ALPHA = 1.8  # over-relaxation
_STAGES = (35, 35, 70, 140, 280, 400, 320)  # ADMM iterations before each polish
_ROUNDS = 3  # active-set rounds per polish
_GUESS = 1e-3  # |u| (the multiplier over ρ) above this names an active row
_RIDGE = 1e-15  # relative ridge of the packed active Grams (far below the row checks)
_ROUNDOFF = 1e-13  # relative round-off allowed in C x, against max |C y|
_DENSE_MAX = 150  # polish by packed dense solves up to this many problems, else banded


def interleaved_rows(T: int, dv: float, da: float) -> np.ndarray:
    """``C (2T-3, T-1)``: velocity and acceleration rows interleaved in time, scaled to bounds
    of 1, the column of ``x_0`` removed."""
    eye = np.eye(T)
    C = np.empty((2 * T - 3, T))
    C[0::2] = (eye[1:] - eye[:-1]) / dv  # (T-1, T)
    C[1::2] = (eye[2:] - 2 * eye[1:-1] + eye[:-2]) / da  # (T-2, T)
    return np.ascontiguousarray(C[:, 1:])


def _outer_rows(A: np.ndarray, B: np.ndarray) -> np.ndarray:
    """``A Bᵀ``; by einsum, not BLAS, while small (up to 2^21 multiply-adds, T <= 81 for the
    Gram): OpenBLAS splits such a product over its threads, and on busy cores waking them took
    5-15 ms (a small job's whole budget) where einsum takes 0.2 ms at T = 50."""
    if A.shape[0] * A.shape[1] * B.shape[0] <= 2 ** 21:
        return np.einsum("ik,jk->ij", A, B)
    return A @ B.T


class BatchExact:
    """Exact solver of a batch of plain one-axis problems for a fixed ``(T, dv, da)``."""

    def __init__(self, T: int, dv: float, da: float) -> None:
        C = interleaved_rows(T, dv, da)  # (m, n)
        self.n, self.m = C.shape[1], C.shape[0]
        self.C, self.Ct = C, np.ascontiguousarray(C.T)
        self.G = _outer_rows(C, C)  # (m, m) Gram matrix of the rows
        self._gb = np.zeros((self.m, 5))  # its band: _gb[j, i] = G[j, j-i]
        for i in range(5):
            self._gb[i:, i] = np.diagonal(self.G, -i)
        # per row: ρ_r = _RHO / (|C_r| sqrt(λ)), λ ≈ 16/da² + 4/dv² the largest eigenvalue of
        # CᵀC (free of the unit of length); a velocity row (|C_r| = √2/dv) gets a larger penalty
        # than an acceleration row (√6/da): ADMM names the active set in half the iterations
        # of one ρ for all rows
        lam = 16.0 / (da * da) + 4.0 / (dv * dv)
        self._rho0 = np.empty(self.m)  # (m,)
        self._rho0[0::2] = _RHO / (np.sqrt(2.0) / dv * np.sqrt(lam))
        self._rho0[1::2] = _RHO / (np.sqrt(6.0) / da * np.sqrt(lam))
        self._mats: dict[int, tuple[np.ndarray, np.ndarray] | None] = {}  # per ρ bucket

    def _matrices(self, bucket: int) -> tuple[np.ndarray, np.ndarray] | None:
        """ADMM's ``(w_y (n, m), w_relax (m, m))`` (float32) for ``ρ = ρ0 · 8^bucket``, or None
        where they overflow (extreme vmax/amax ratios: those problems are left)."""
        if bucket not in self._mats:
            C, rho = self.C, self._rho0[:, None] * _BUCKET ** bucket  # (m, 1)
            with np.errstate(all="ignore"):
                M = np.linalg.inv(np.eye(self.n) + C.T @ (rho * C))  # (n, n), symmetric
                w_y = np.ascontiguousarray((C @ M).T, dtype=_F)  # y -> C x
                w_relax = np.ascontiguousarray(  # z - u -> the relaxed C x, see _admm
                    _ALPHA * rho * _outer_rows(C @ M, C) + (1 - _ALPHA) * np.eye(self.m),
                    dtype=_F)
            usable = np.isfinite(w_y).all() and np.isfinite(w_relax).all()
            self._mats[bucket] = (w_y, w_relax) if usable else None
        return self._mats[bucket]

    def solve(self, Y: np.ndarray, tol: float = 1e-10) -> tuple[np.ndarray, np.ndarray]:
        """``Y (N, n)`` (start at the origin, removed) → ``(X (N, n), ok (N,))``; a row of X
        with ``ok`` False is junk (not certified)."""
        X, ok, _ = self.solve_counted(Y, tol)
        return X, ok

    def solve_counted(self, Y: np.ndarray,
                      tol: float = 1e-10) -> tuple[np.ndarray, np.ndarray, int]:
        """As :meth:`solve`, with the ADMM iterations summed over the problems. Large batches
        go in chunks of :data:`CHUNK` problems (their arrays then stay in cache). Safe to call
        from several threads at once (the solver's state is its matrices). From
        :data:`ONE_BLAS_THREAD_WORK` BLAS runs on one thread meanwhile
        (:mod:`ltlkit.synthesis._blas`)."""
        Y = np.ascontiguousarray(Y, dtype=np.float64)
        its = [0]
        with one_blas_thread(Y.shape[0] * self.m ** 2 >= ONE_BLAS_THREAD_WORK):
            parts = [self._solve(Y[i:i + CHUNK], tol, its)
                     for i in range(0, max(Y.shape[0], 1), CHUNK)]
        if len(parts) == 1:
            return parts[0][0], parts[0][1], its[0]
        return (np.concatenate([p[0] for p in parts]), np.concatenate([p[1] for p in parts]),
                its[0])

    def _solve(self, Y: np.ndarray, tol: float,
               its: list[int]) -> tuple[np.ndarray, np.ndarray]:
        """One chunk: each problem's ρ from how far ``y`` is outside the bounds (ADMM's best
        penalty grows with it), one group per ρ bucket."""
        X = np.zeros_like(Y)
        ok = np.zeros(Y.shape[0], dtype=bool)
        c = Y @ self.Ct  # (N, m) = C y
        far = np.maximum(np.abs(c).max(axis=1), 1e-300) / _FAR  # (N,)
        buckets = np.clip(np.rint(np.log(far) / np.log(_BUCKET)), -4, 12).astype(int)
        for bucket in sorted(set(buckets.tolist())):  # (np.unique would import numpy.ma)
            group = np.flatnonzero(buckets == bucket)
            mats = self._matrices(bucket)
            if mats is not None:
                X[group], ok[group] = self._solve_group(Y[group], c[group], mats, tol, its)
        return X, ok

    def _solve_group(self, Y: np.ndarray, c: np.ndarray, mats: tuple[np.ndarray, np.ndarray],
                     tol: float, its: list[int]) -> tuple[np.ndarray, np.ndarray]:
        """The stages of ADMM and polish for problems sharing one ρ."""
        N = Y.shape[0]
        X = np.zeros_like(Y)
        ok = np.zeros(N, dtype=bool)
        todo = np.arange(N)
        w_y = Y.astype(_F) @ mats[0]  # (N, m): the y-part of C x, fixed
        z = np.clip(c, -1.0, 1.0).astype(_F)  # (N, m)
        u = np.zeros_like(z)
        for stage in _STAGES:
            if not todo.size:
                break
            z, u = self._admm(mats[1], w_y, z, u, stage)
            its[0] += stage * todo.size
            sgn = np.where(u > _GUESS, 1.0, np.where(u < -_GUESS, -1.0, 0.0))
            x, good = self._polish(Y[todo], sgn, tol)
            X[todo[good]] = x[good]
            ok[todo[good]] = True
            keep = ~good
            todo, w_y, z, u = todo[keep], w_y[keep], z[keep], u[keep]
        return X, ok

    @staticmethod
    def _admm(w_t: np.ndarray, w_y: np.ndarray, z: np.ndarray, u: np.ndarray,
              iterations: int) -> tuple[np.ndarray, np.ndarray]:
        """``iterations`` over-relaxed ADMM steps on ``(z, u) (B, m)`` (float32, in place).

        With ``t = z - u`` the relaxed ``α Cx + (1 - α) z`` plus ``u`` is
        ``t (α W + (1 - α) I) + α w_y + (2 - α) u`` (``W`` the z-part of ``Cx``)."""
        a = _F(_ALPHA)
        ay, keep = a * w_y, _F(2.0 - _ALPHA)
        t, w = np.empty_like(z), np.empty_like(z)
        big = z.size > 20_000
        for _ in range(iterations):
            np.subtract(z, u, out=t)
            np.matmul(t, w_t, out=w)
            u *= keep
            u += ay
            u += w
            if big:  # z = clip(u, -1, 1): np.clip is the faster pass on large arrays,
                np.clip(u, -1.0, 1.0, out=z)
            else:  # two plain ufuncs the cheaper call on small ones
                np.maximum(u, -1.0, out=z)
                np.minimum(z, 1.0, out=z)
            u -= z
        return z, u

    def _polish(self, Y: np.ndarray, sgn: np.ndarray,
                tol: float) -> tuple[np.ndarray, np.ndarray]:
        """Active-set rounds from ``sgn (B, m)`` (+1 upper, -1 lower, 0 inactive): ``(X (B, n),
        certified (B,))``."""
        B = Y.shape[0]
        X = np.zeros_like(Y)
        good = np.zeros(B, dtype=bool)
        c = Y @ self.Ct  # (B, m) = C y
        # multipliers scaled by the Gram's diagonal are in the units of C y: held to tol there
        size = np.abs(c).max(axis=1, keepdims=True)  # (B, 1)
        mu_tol = tol * (1.0 + size) / self._gb[:, 0]  # (B, m)
        # rows to tol, or to round-off where y is far outside (C x then carries ~1e-16 |C y|)
        z_tol = np.maximum(tol, _ROUNDOFF * size)  # (B, 1)
        live = np.arange(B)
        for _ in range(_ROUNDS):
            dual = self._dual if live.size <= _DENSE_MAX else self._dual_banded
            mu = dual(c[live], sgn)  # (b, m)
            x = Y[live] - mu @ self.C  # (b, n)
            z = x @ self.Ct  # (b, m)
            act = sgn != 0.0
            neg = mu * sgn < -mu_tol[live]
            zt = z_tol[live]
            wrong = act & (neg | (np.abs(z - sgn) > zt))
            join_up = ~act & (z > 1.0 + zt)
            join_lo = ~act & (z < -1.0 - zt)
            done = ~(wrong | join_up | join_lo).any(axis=1)
            X[live[done]] = x[done]
            good[live[done]] = True
            leave = act & neg
            sgn = np.where(leave, 0.0, sgn)
            sgn = np.where(join_up, 1.0, np.where(join_lo, -1.0, sgn))
            keep = ~done
            live, sgn = live[keep], sgn[keep]
            if not live.size:
                break
        return X, good

    def _dual_banded(self, c: np.ndarray, sgn: np.ndarray) -> np.ndarray:
        """As :meth:`_dual`, by a banded Cholesky vectorized over the batch, on the active rows
        only: packed in order (``k`` the largest active count), their Gram keeps half-bandwidth
        4 (rows more than 4 apart share no unknown). A row whose pivot vanishes (it depends on
        earlier active rows) is dropped from the set (its sign set to 0 in ``sgn``)."""
        K = 4
        b, m = sgn.shape
        act = sgn != 0.0
        count = act.sum(axis=1)  # (b,)
        k = int(count.max()) if b else 0
        if k == 0:
            return np.zeros((b, m))
        prob, row = np.nonzero(act)  # row-major: each problem's active rows in order
        slot = np.arange(prob.size) - np.repeat(np.cumsum(count) - count, count)
        rows = np.full((k, b), m)  # (k, b): the j-th active row of each problem, m: padding
        rows[slot, prob] = row
        # G's band with a zero row for the padding and a zero column for rows more than K apart
        band = np.zeros((m + 1, K + 2))
        band[:m, :K + 1] = self._gb
        gm = np.zeros((k, K + 1, b))  # gm[j, i] = G[rows_j, rows_{j-i}]
        for i in range(1, min(K, k - 1) + 1):
            apart = np.minimum(rows[i:] - rows[:k - i], K + 1)  # padding: 0 (row m is zero)
            gm[i:, i] = band.take(rows[i:] * (K + 2) + apart)
        diag = band[:, 0].take(rows)  # (k, b)
        diag[rows == m] = 1.0
        L = np.zeros((k, K + 1, b))  # L[j, i] = L[j, j-i]; L[j, 0] holds 1 / the pivot
        for j in range(k):
            for i in range(min(K, j), 0, -1):
                v = gm[j, i]
                if i < K:  # earlier columns of row j: sum over a > i of L[j, a] L[j-i, a-i]
                    v = v - (L[j, i + 1:] * L[j - i, 1:K + 1 - i]).sum(axis=0)
                L[j, i] = v * L[j - i, 0]
            dsq = diag[j] - (L[j, 1:] * L[j, 1:]).sum(axis=0)
            dep = dsq <= 1e-9 * diag[j]
            if dep.any():  # a dependent active row: out of the set
                drop = np.flatnonzero(dep)
                sgn[drop, rows[j, drop]] = 0.0
                rows[j, drop] = m
                keep = ~dep
                L[j, 1:] *= keep
                for i in range(1, min(K, k - 1 - j) + 1):
                    gm[j + i, i] *= keep
                dsq[drop] = 1.0
            L[j, 0] = 1.0 / np.sqrt(dsq)
        flat = np.arange(b) * (m + 1) + rows  # (k, b): into (b, m + 1), column m zero
        rhs = np.concatenate([c - sgn, np.zeros((b, 1))], axis=1).take(flat)  # (k, b)
        t = np.zeros((k + 2 * K, b))  # the solution in rows K..K+k-1, zero rows either side
        for j in range(k):  # forward: t_j = (rhs_j - sum_i L[j, i] t_{j-i}) / pivot
            s = rhs[j] - (L[j, 1:] * t[j:j + K][::-1]).sum(axis=0)
            t[j + K] = s * L[j, 0]
        U = np.zeros((k + K, K + 1, b))  # U[j, i] = L[j+i, i]: column j of the factor
        for i in range(1, min(K, k - 1) + 1):
            U[:k - i, i] = L[i:, i]
        for j in range(k - 1, -1, -1):  # backward
            s = t[j + K] - (U[j, 1:] * t[j + K + 1:j + 2 * K + 1]).sum(axis=0)
            t[j + K] = s * L[j, 0]
        mu = np.zeros(b * (m + 1))  # column m takes the padding
        mu[flat] = t[K:K + k]
        return mu.reshape(b, m + 1)[:, :m]

    def _dual(self, c: np.ndarray, sgn: np.ndarray) -> np.ndarray:
        """Multipliers ``μ (b, m)`` of ``(C_A C_Aᵀ) μ_A = c_A - s_A`` per problem (zero off the
        active set), the active Grams packed to the largest active count and solved at once."""
        b, m = sgn.shape
        act = sgn != 0.0
        count = act.sum(axis=1)
        k = int(count.max()) if b else 0
        if k == 0:
            return np.zeros((b, m))
        order = np.argsort(~act, axis=1, kind="stable")[:, :k]  # active rows first, (b, k)
        valid = np.arange(k)[None, :] < count[:, None]  # (b, k)
        rows = np.where(valid, order, 0)
        g = self.G[rows[:, :, None], rows[:, None, :]]  # (b, k, k)
        pair = valid[:, :, None] & valid[:, None, :]
        g = np.where(pair, g, 0.0)
        diag = np.take_along_axis(np.diagonal(g, axis1=1, axis2=2), np.arange(k)[None], 1)
        idx = np.arange(k)
        g[:, idx, idx] = np.where(valid, diag * (1.0 + _RIDGE), 1.0)
        rhs = np.where(valid, np.take_along_axis(c - sgn, rows, 1), 0.0)[:, :, None]  # (b, k, 1)
        try:
            sol = np.linalg.solve(g, rhs)
        except np.linalg.LinAlgError:  # an exactly singular set: no answer from this round
            sol = np.zeros((b, k, 1))
        sol = sol[:, :, 0]
        mu = np.zeros((b, m + 1))  # column m takes the padding
        np.put_along_axis(mu, np.where(valid, order, m), sol, 1)
        return mu[:, :m]
