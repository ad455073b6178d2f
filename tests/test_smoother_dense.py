"""The set-up-free dense solver of small plain box batches (ltlkit.synthesis._small_exact)
against OSQP's exact answers, and solver="auto"'s choice of it."""
from __future__ import annotations

import numpy as np
import pytest

from ltlkit.synthesis import Smoother, smoother_box
from ltlkit.synthesis._small_exact import AxisDense

T, DT, VMAX, AMAX = 30, 0.1, 1.0, 2.0


def _walks(n: int, seed: int, sigma: float = 0.15, T: int = T) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return np.cumsum(rng.normal(0.0, sigma, (n, T, 2)), axis=1)                # (B, T, 2)


@pytest.mark.parametrize("sigma", [0.02, 0.15, 0.5])
def test_dense_solver_is_exact(sigma):
    """Feasible, and the unique minimizer: OSQP's exact answer (ADMM + active-set finish)."""
    solver = AxisDense(T, VMAX * DT, AMAX * DT * DT)
    walks = _walks(6, int(sigma * 100), sigma)[:, :, :1]                     # (6, T, 1)
    ref = Smoother(T, DT, VMAX, AMAX, solver="osqp").project(walks)
    for y, want in zip(walks[:, :, 0], ref.points[:, :, 0], strict=True):
        x = solver.solve(y[1:] - y[0])
        assert x is not None
        assert np.abs(solver.C @ x).max() <= 1 + 1e-9
        np.testing.assert_allclose(x + y[0], want[1:], atol=1e-8)
        assert ((x + y[0] - y[1:]) ** 2).sum() <= ((want[1:] - y[1:]) ** 2).sum() + 1e-10


def test_auto_small_batch_matches_osqp(monkeypatch):
    # as in a fresh process: no compiled kernel loaded by an earlier test (auto then keeps
    # to the kernel for every batch size)
    monkeypatch.setattr(smoother_box, "_KERNELS", {})
    ys = _walks(5, 1)
    assert smoother_box.dense_applies(Smoother(T, DT, VMAX, AMAX).config, 10)
    auto = Smoother(T, DT, VMAX, AMAX).project(ys)
    osqp = Smoother(T, DT, VMAX, AMAX, solver="osqp").project(ys)
    assert auto.status == "solved" and auto.ok
    np.testing.assert_allclose(auto.points, osqp.points, atol=1e-8)
    np.testing.assert_allclose(auto.objective, osqp.objective, rtol=1e-9, atol=1e-12)
    np.testing.assert_array_equal(auto.points[:, 0], ys[:, 0])  # the start is kept
    one = Smoother(T, DT, VMAX, AMAX).project(ys[0])
    np.testing.assert_allclose(one.points, osqp.points[0], atol=1e-8)


def test_dense_left_overs_go_to_osqp(monkeypatch):
    """A problem the dense solver gives up on (here: a step budget of 1) is solved by OSQP."""
    monkeypatch.setattr(smoother_box, "_KERNELS", {})
    ys = _walks(3, 2)
    monkeypatch.setattr(smoother_box, "_DENSE",
                        {(T, VMAX * DT, AMAX * DT * DT): AxisDense(T, VMAX * DT, AMAX * DT * DT,
                                                                   max_steps=1)})
    out = Smoother(T, DT, VMAX, AMAX).project(ys)
    ref = Smoother(T, DT, VMAX, AMAX, solver="osqp").project(ys)
    assert out.ok
    np.testing.assert_allclose(out.points, ref.points, atol=1e-7)


def test_auto_choice():
    c = Smoother(T, DT, VMAX, AMAX).config
    assert not smoother_box.dense_applies(c, smoother_box.DENSE_MAX_PROBLEMS + 1)
    for other in (Smoother(T, DT, VMAX, AMAX, solver="osqp"),
                  Smoother(T, DT, VMAX, AMAX, jerk_weight=0.1),
                  Smoother(T, DT, VMAX, AMAX, loop=10),
                  Smoother(400, DT, VMAX, AMAX)):
        assert not smoother_box.dense_applies(other.config, 2)
