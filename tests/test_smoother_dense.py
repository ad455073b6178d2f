"""The set-up-free numpy path of plain box batches (ltlkit.synthesis.smoother_exact): the dense
dual active-set solver (ltlkit.synthesis._small_exact) against OSQP's exact answers, the chain
batch solver -> dense solver -> OSQP, and solver="auto"'s choice of the path."""
from __future__ import annotations

import numpy as np
import pytest

from ltlkit.synthesis import Smoother, _batch_exact, smoother_box, smoother_exact
from ltlkit.synthesis._small_exact import AxisDense

T, DT, VMAX, AMAX = 30, 0.1, 1.0, 2.0
KEY = (T, VMAX * DT, AMAX * DT * DT)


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
    # as in a fresh process: no compiled kernel loaded by an earlier test
    monkeypatch.setattr(smoother_box, "_KERNELS", {})
    ys = _walks(5, 1)
    assert smoother_exact.numpy_applies(Smoother(T, DT, VMAX, AMAX).config, 10)
    auto = Smoother(T, DT, VMAX, AMAX).project(ys)
    osqp = Smoother(T, DT, VMAX, AMAX, solver="osqp").project(ys)
    assert auto.status == "solved" and auto.ok
    np.testing.assert_allclose(auto.points, osqp.points, atol=1e-8)
    np.testing.assert_allclose(auto.objective, osqp.objective, rtol=1e-9, atol=1e-12)
    np.testing.assert_array_equal(auto.points[:, 0], ys[:, 0])  # the start is kept
    one = Smoother(T, DT, VMAX, AMAX).project(ys[0])
    np.testing.assert_allclose(one.points, osqp.points[0], atol=1e-8)


def test_batch_left_overs_go_to_the_dense_solver(monkeypatch):
    """With no ADMM stage the batch solver certifies nothing: the dense solver solves all."""
    monkeypatch.setattr(smoother_box, "_KERNELS", {})
    monkeypatch.setattr(_batch_exact, "_STAGES", ())
    monkeypatch.setattr(smoother_exact, "_SOLVERS", {})
    ys = _walks(3, 4)
    out = Smoother(T, DT, VMAX, AMAX).project(ys)
    ref = Smoother(T, DT, VMAX, AMAX, solver="osqp").project(ys)
    assert out.status == "solved" and out.ok
    assert out.iterations > 0  # the dense solver's active-set steps
    np.testing.assert_allclose(out.points, ref.points, atol=1e-8)


def test_dense_left_overs_go_to_osqp(monkeypatch):
    """A problem both numpy solvers give up on (here: no ADMM stage, a dense step budget of 1)
    is solved by OSQP."""
    monkeypatch.setattr(smoother_box, "_KERNELS", {})
    monkeypatch.setattr(_batch_exact, "_STAGES", ())
    monkeypatch.setattr(smoother_exact, "_SOLVERS", {})
    monkeypatch.setattr(smoother_exact, "_DENSE",
                        {KEY: AxisDense(T, VMAX * DT, AMAX * DT * DT, max_steps=1)})
    ys = _walks(3, 2)
    out = Smoother(T, DT, VMAX, AMAX).project(ys)
    ref = Smoother(T, DT, VMAX, AMAX, solver="osqp").project(ys)
    assert out.ok
    np.testing.assert_allclose(out.points, ref.points, atol=1e-7)


def test_auto_choice(monkeypatch):
    """auto: the numpy path for plain problems up to MAX_T; with a kernel loaded for the
    configuration, the kernel below the measured break-even and the numpy path above it."""
    monkeypatch.setattr(smoother_box, "_KERNELS", {})
    applies = smoother_exact.numpy_applies
    c = Smoother(T, DT, VMAX, AMAX).config
    assert applies(c, 2) and applies(c, 10**6)
    monkeypatch.setattr(smoother_box, "_KERNELS", {KEY: object()})
    assert not applies(c, smoother_exact.KERNEL_WARM_MAX_PROBLEMS - 1)
    assert applies(c, smoother_exact.KERNEL_WARM_MAX_PROBLEMS)
    assert applies(Smoother(T, DT, VMAX, AMAX, solver="numpy").config, 2)  # forced
    assert applies(Smoother(T, DT, VMAX, 3.0).config, 2)  # another configuration's kernel
    for other in (Smoother(T, DT, VMAX, AMAX, solver="osqp"),
                  Smoother(T, DT, VMAX, AMAX, solver="kernel"),
                  Smoother(T, DT, VMAX, AMAX, jerk_weight=0.1),
                  Smoother(T, DT, VMAX, AMAX, loop=10),
                  Smoother(smoother_exact.MAX_T + 1, DT, VMAX, AMAX, solver="numpy")):
        assert not applies(other.config, 10**4)


def test_small_auto_job_needs_neither_scipy_nor_osqp_nor_numba():
    """A fresh process smoothing 10 trajectories imports none of the large-batch machinery."""
    import subprocess
    import sys

    code = ("import sys, numpy as np\n"
            "from ltlkit.synthesis import Smoother\n"
            "ys = np.cumsum(np.random.default_rng(0).normal(0, 0.15, (10, 50, 2)), axis=1)\n"
            "r = Smoother(50, 0.1, 1.0, 2.0).project(ys)\n"
            "assert r.status == 'solved'\n"
            "print(sorted(m for m in ('scipy', 'osqp', 'numba') if m in sys.modules))\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True, timeout=120)
    assert out.stdout.strip().splitlines()[-1] == "[]"
