"""The batched numpy exact solver of plain box problems (ltlkit.synthesis._batch_exact) against
OSQP and the compiled kernel: same minimizer, bounds to 1e-9, KKT conditions checked apart from
any solver; short and long trajectories, feasible (nothing active) and heavily constrained
inputs, extreme bound ratios."""
from __future__ import annotations

import numpy as np
import pytest
from scipy.optimize import nnls

from ltlkit.synthesis import Smoother
from ltlkit.synthesis._batch_exact import BatchExact, interleaved_rows

RTOL = 1e-9


def _within(result, vmax: float, amax: float) -> bool:
    return bool(np.all(result.max_speed <= vmax * (1 + RTOL))
                and np.all(result.max_accel <= amax * (1 + RTOL)))


def _kkt_ok(C: np.ndarray, y: np.ndarray, x: np.ndarray) -> bool:
    """``x`` solves min ½||x - y||² s.t. |C x| <= 1: feasible, and ``y - x`` is a combination
    of the active rows with multipliers of the sign of their bounds (least squares)."""
    z = C @ x
    tol = max(1e-9, 1e-12 * np.abs(C @ y).max())  # round-off grows with how far y is outside
    if np.abs(z).max() > 1 + tol:
        return False
    active = np.abs(np.abs(z) - 1) <= tol
    if not active.any():
        return bool(np.abs(y - x).max() <= 1e-9 * (1 + np.abs(y).max()))
    # x = y - C_A^T mu with mu of the sign of each bound: nonnegative least squares on the
    # signed active rows (a degenerate active set has many multipliers; one must fit)
    signed = (C[active] * np.sign(z[active])[:, None]).T  # (n, active)
    _mult, residual = nnls(signed, y - x, maxiter=50 * signed.shape[1])
    # (nnls itself is only this accurate on the badly scaled rows of extreme bound ratios; a
    # wrong active set leaves a residual of the order of |y - x|)
    return bool(residual <= 1e-6 * (1 + np.linalg.norm(y - x)))


def _axis_problems(T: int, n: int, sigma: float, seed: int) -> np.ndarray:
    walks = np.cumsum(np.random.default_rng(seed).normal(0, sigma, (n, T)), axis=1)
    return walks[:, 1:] - walks[:, :1]  # (n, T-1): start at the origin, removed


@pytest.mark.parametrize("T", [3, 4, 7, 30, 50, 120, 200])
@pytest.mark.parametrize("sigma", [0.02, 0.15, 0.5])
def test_batch_solver_is_exact(T, sigma):
    """Every certified answer is a KKT point and meets the bounds; on walks like the baseline's
    (and tamer) nearly all are certified (wild ones go partly to the fallbacks)."""
    dv, da = 0.1, 0.02
    Y = _axis_problems(T, 24, sigma, T)
    solver = BatchExact(T, dv, da)
    X, ok = solver.solve(Y)
    assert ok.mean() >= (0.9 if sigma <= 0.15 else 0.3)
    C = interleaved_rows(T, dv, da)
    for y, x in zip(Y[ok], X[ok], strict=True):
        assert _kkt_ok(C, y, x)


@pytest.mark.parametrize("T", [3, 7, 50, 200])
def test_numpy_path_matches_osqp_and_the_kernel(T):
    ys = np.cumsum(np.random.default_rng(T + 1).normal(0, 0.15, (12, T, 2)), axis=1)
    ours = Smoother(T, 0.1, 1.0, 2.0, solver="numpy").project(ys)
    osqp = Smoother(T, 0.1, 1.0, 2.0, solver="osqp").project(ys)
    kernel = Smoother(T, 0.1, 1.0, 2.0, solver="kernel").project(ys)
    assert ours.status == "solved" and _within(ours, 1.0, 2.0)
    np.testing.assert_array_equal(ours.points[:, 0], ys[:, 0])
    _agree(ours, kernel)
    _agree(ours, osqp, rtol=1e-7)


def _agree(ours, ref, rtol: float = 1e-9) -> None:
    """Never above the reference's objective; equal (``rtol``) where it says "solved". OSQP's
    "solved" is held to a looser KKT check (stationarity to 1e-8, slack 1e-7) and can sit up
    to ~2e-8 relative above the optimum (seen at T = 200 and on the zig-zag below), so the
    kernel, certified to 1e-10, is the sharp reference."""
    assert (ours.objective <= ref.objective * (1 + 1e-9)).all()
    exact = np.array([s == "solved" for s in ref.statuses])
    np.testing.assert_allclose(ours.objective[exact], ref.objective[exact], rtol=rtol)


def test_nothing_active_returns_the_input():
    """A trajectory inside the bounds is its own projection."""
    t = np.linspace(0, 1, 40)
    ys = np.stack([0.1 * np.sin(t), 0.05 * t], axis=1)[None]  # slow and gentle
    out = Smoother(40, 0.1, 1.0, 2.0, solver="numpy").project(ys)
    np.testing.assert_allclose(out.points, ys, atol=1e-12)
    assert out.status == "solved"


def test_heavily_constrained_zigzag():
    """A zig-zag far outside the bounds: most rows end up at a bound."""
    T = 60
    zig = np.where(np.arange(T) % 2 == 0, 1.0, -1.0) * 5.0
    ys = np.stack([zig, -0.5 * zig + np.arange(T)], axis=1)[None]  # (1, T, 2)
    ours = Smoother(T, 0.1, 1.0, 2.0, solver="numpy").project(ys)
    kernel = Smoother(T, 0.1, 1.0, 2.0, solver="kernel").project(ys)
    osqp = Smoother(T, 0.1, 1.0, 2.0, solver="osqp").project(ys)
    assert ours.status == "solved" and _within(ours, 1.0, 2.0)
    _agree(ours, kernel)
    assert ours.objective[0] <= osqp.objective[0] * (1 + 1e-9)
    C = interleaved_rows(T, 0.1, 0.02)
    z = C @ (ours.points[0, 1:] - ys[0, 0])  # (2T-3, 2)
    assert (np.abs(np.abs(z) - 1) <= 1e-9).mean(axis=0).min() > 0.5  # mostly at a bound


@pytest.mark.parametrize(("vmax", "amax", "dt", "scale", "exact"), [
    (0.01, 50.0, 0.1, 1.0, True),     # the speed bound binds everywhere
    (1.0, 2.0, 0.1, 1e3, True),       # far outside: tight, near-infeasible-looking inputs
    (1.0, 2.0, 1e-3, 1e-4, True),     # a tiny unit of length
    # the acceleration bound binds, speed never (vmax dt / amax dt² = 5e4): the batch solver
    # certifies some, OSQP takes the rest and ends "solved_inaccurate" (as does the kernel)
    (50.0, 0.01, 0.1, 1.0, False),
])
def test_tight_and_extreme_ratios(vmax, amax, dt, scale, exact):
    T = 40
    ys = np.cumsum(np.random.default_rng(3).normal(0, scale, (6, T, 2)), axis=1)
    ours = Smoother(T, dt, vmax, amax, solver="numpy").project(ys)
    osqp = Smoother(T, dt, vmax, amax, solver="osqp").project(ys)
    assert _within(ours, vmax, amax)
    assert ours.status == "solved" or not exact
    _agree(ours, osqp, rtol=1e-7)  # OSQP may end "solved_inaccurate" here, a hair above
    if exact:
        C = interleaved_rows(T, vmax * dt, amax * dt * dt)
        for y, x in zip(ys, ours.points, strict=True):
            for k in range(2):
                assert _kkt_ok(C, y[1:, k] - y[0, k], x[1:, k] - y[0, k])


def test_large_batches_go_in_chunks(monkeypatch):
    from ltlkit.synthesis import _batch_exact

    Y = _axis_problems(20, 50, 0.15, 9)
    whole = BatchExact(20, 0.1, 0.02).solve(Y)
    monkeypatch.setattr(_batch_exact, "CHUNK", 7)
    parts = BatchExact(20, 0.1, 0.02).solve(Y)
    np.testing.assert_array_equal(whole[1], parts[1])
    np.testing.assert_allclose(whole[0][whole[1]], parts[0][parts[1]], atol=1e-12)


def test_the_numpy_path_is_safe_to_share_between_threads():
    from concurrent.futures import ThreadPoolExecutor

    ys = np.cumsum(np.random.default_rng(11).normal(0, 0.15, (4, 30, 30, 2)), axis=2)
    smoother = Smoother(30, 0.1, 1.0, 2.0, solver="numpy")
    alone = [smoother.project(y).points for y in ys]
    with ThreadPoolExecutor(4) as pool:
        together = list(pool.map(lambda y: smoother.project(y).points, ys))
    for a, b in zip(alone, together, strict=True):
        np.testing.assert_array_equal(a, b)


@pytest.mark.parametrize("T", [3, 4])
def test_short_trajectories_in_a_large_batch(T):
    """More than ``_DENSE_MAX`` problems in one penalty group take the banded polish, whose
    band (half-width 4) is wider than the 2T-3 = 3 rows of T = 3: that raised ValueError from
    solver="auto" for 151 or more similar three-point trajectories."""
    from ltlkit.synthesis import _batch_exact

    n = _batch_exact._DENSE_MAX + 50
    rng = np.random.default_rng(T)
    ys = np.zeros((n, T, 1))
    ys[:, 1:, 0] = 1.0 + rng.normal(0, 0.01, (n, T - 1))  # alike: one penalty group
    Y = ys[:, 1:, 0]
    X, ok = BatchExact(T, 0.1, 0.02).solve(Y)
    assert ok.all()
    C = interleaved_rows(T, 0.1, 0.02)
    for y, x in zip(Y[::25], X[::25], strict=True):
        assert _kkt_ok(C, y, x)
    ours = Smoother(T, 0.1, 1.0, 2.0).project(ys)
    kernel = Smoother(T, 0.1, 1.0, 2.0, solver="kernel").project(ys)
    assert ours.status == "solved" and _within(ours, 1.0, 2.0)
    _agree(ours, kernel)


def _degenerate_batch(T: int, seed: int) -> np.ndarray:
    """Axis problems (n, T-1) for dv = 0.1, da = 0.02: random walks at three scales (three
    penalty groups), a ramp at exactly the speed bound (rows at a bound with zero multiplier),
    a constant (nothing active), a zig-zag (most rows active, dependent ones among them) and
    duplicates of each."""
    rng = np.random.default_rng(seed)
    walks = [_axis_problems(T, 6, sigma, seed + i) for i, sigma in enumerate((0.02, 0.15, 2.0))]
    t = np.arange(1, T, dtype=float)
    special = np.stack([0.1 * t, np.zeros(T - 1), 3.0 * np.where(t % 2 == 0, 1.0, -1.0),
                        0.1 * t + rng.normal(0, 1e-12, T - 1)])
    Y = np.concatenate([*walks, special])
    return np.concatenate([Y, Y[::3]])


@pytest.mark.parametrize("T", [3, 4, 9, 50])
def test_early_polishes_give_the_late_solution(T, monkeypatch):
    """The polishes after 35, 70, ... ADMM iterations certify the same minimizers (to 1e-9)
    as one polish after ADMM has run 1,280 iterations, bounds held, on random, degenerate and
    duplicated problems, with the banded polish only (which leaves a few of these to the
    caller's fallbacks), as set (dense solves once few problems are left) and dense only."""
    from ltlkit.synthesis import _batch_exact

    Y = _degenerate_batch(T, T)
    C = interleaved_rows(T, 0.1, 0.02)
    for dense_max in (0, _batch_exact._DENSE_MAX, 10_000):
        monkeypatch.setattr(_batch_exact, "_DENSE_MAX", dense_max)
        early, ok = BatchExact(T, 0.1, 0.02).solve(Y)
        monkeypatch.setattr(_batch_exact, "_STAGES", (1280,))
        late, ok_late = BatchExact(T, 0.1, 0.02).solve(Y)
        monkeypatch.undo()
        assert ok.all() or (dense_max == 0 and ok.mean() >= 0.85)
        assert ok_late.mean() >= 0.85
        both = ok & ok_late
        scale = 1.0 + np.abs(Y[both]).max(axis=1, keepdims=True)
        np.testing.assert_allclose(early[both] / scale, late[both] / scale, rtol=0, atol=1e-9)
        size = np.abs(Y[ok] @ C.T).max(axis=1, keepdims=True)
        assert (np.abs(early[ok] @ C.T) <= 1.0 + np.maximum(1e-9, 1e-12 * size)).all()
        for y, x in zip(Y[ok][::4], early[ok][::4], strict=True):
            assert _kkt_ok(C, y, x)


@pytest.mark.parametrize("T", [3, 5, 12, 50])
def test_banded_dual_solves_the_packed_active_system(T):
    """The banded polish's multipliers ``μ`` (on active rows packed in order) solve
    ``G_A μ_A = C_A y - s_A`` on the rows it keeps, are zero elsewhere, and match the dense
    packed solve where it keeps every row; a row it drops depends on the kept ones (random
    sets, every row active included: 2T-3 rows on T-1 unknowns must have dependent ones)."""
    rng = np.random.default_rng(T)
    solver = BatchExact(T, 0.1, 0.02)
    b, m = 40, solver.m
    c = rng.normal(0, 5, (b, m))
    sgn = np.where(rng.random((b, m)) < 0.5, np.sign(rng.normal(size=(b, m))), 0.0)
    sgn[:5] = np.sign(rng.normal(size=(5, m)))  # every row active
    sgn[5] = 0.0  # none
    kept = sgn.copy()
    mu = solver._dual_banded(c, kept)
    dropped = (kept == 0) & (sgn != 0)
    assert dropped[:5].any(axis=1).all() and not dropped[5].any()
    assert (kept[dropped] == 0).all() and (np.abs(mu[kept == 0]) == 0).all()
    for i in range(b):
        a = np.flatnonzero(kept[i])
        g = solver.G[np.ix_(a, a)]
        np.testing.assert_allclose(g @ mu[i, a], c[i, a] - kept[i, a], rtol=0,
                                   atol=1e-9 * (1 + np.abs(c[i]).max()))
        assert np.linalg.matrix_rank(g) == a.size  # what it kept is independent
        gone = np.flatnonzero(dropped[i])
        if gone.size:  # each dropped row lies in the span of the kept ones
            rows = solver.C[a].T  # (n, kept)
            fit = np.linalg.lstsq(rows, solver.C[gone].T, rcond=None)[0]
            np.testing.assert_allclose(rows @ fit, solver.C[gone].T, atol=1e-8)
    whole = ~dropped.any(axis=1)
    dense = solver._dual(c[whole], sgn[whole].copy())
    np.testing.assert_allclose(mu[whole], dense, rtol=0, atol=1e-8 * (1 + np.abs(dense).max()))


def test_the_penalty_per_row_names_the_active_set_early():
    """On walks like the baseline's (T = 50, vmax dt = 0.1, amax dt² = 0.02) nearly every
    problem is certified at the first polish, after 35 ADMM iterations (one penalty for all
    rows needed 94 per problem on average, with a polish after 80)."""
    Y = _axis_problems(50, 400, 0.15, 5)
    _, ok, iterations = BatchExact(50, 0.1, 0.02).solve_counted(Y)
    assert ok.all()
    assert iterations / len(Y) <= 45


@pytest.mark.parametrize("T", [3, 50, 81, 82, 120])
def test_the_set_up_products_agree_on_both_sides_of_the_einsum_bound(T):
    """``_outer_rows`` (einsum up to 2^21 multiply-adds, BLAS above: T = 81 is the last
    einsum Gram) gives ``A Bᵀ`` either way, and the solver built from it the Gram ``C Cᵀ``."""
    from ltlkit.synthesis._batch_exact import _outer_rows

    C = interleaved_rows(T, 0.1, 0.02)
    M = np.random.default_rng(T).normal(size=(C.shape[1], C.shape[1]))
    np.testing.assert_allclose(_outer_rows(C, C), C @ C.T, rtol=1e-13, atol=1e-9)
    np.testing.assert_allclose(_outer_rows(C @ M, C), C @ M @ C.T, rtol=1e-12, atol=1e-6)
    np.testing.assert_allclose(BatchExact(T, 0.1, 0.02).G, C @ C.T, rtol=1e-13, atol=1e-9)
