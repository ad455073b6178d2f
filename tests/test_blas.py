"""ltlkit.synthesis._blas: BLAS on one thread while large batched solves run, restored after
the last of several concurrent ones; the batched solver's results do not depend on it."""
from __future__ import annotations

import numpy as np
import pytest

threadpoolctl = pytest.importorskip("threadpoolctl")

from ltlkit.synthesis import _batch_exact, _blas  # noqa: E402
from ltlkit.synthesis._blas import one_blas_thread  # noqa: E402


def _blas_threads() -> dict[str, int]:
    """Threads of every BLAS loaded in the process (other tests may have loaded several)."""
    return {lib["filepath"]: lib["num_threads"] for lib in threadpoolctl.threadpool_info()
            if lib["user_api"] == "blas"}


def _limited_threads(paths: set[str]) -> set[int]:
    """Threads of the BLAS libraries at ``paths``."""
    return {n for path, n in _blas_threads().items() if path in paths}


@pytest.fixture
def two_blas_threads():
    """The BLAS libraries the limit is for (those loaded at its first use) that take two
    threads, set to two for the test (whatever the environment asked for): their paths."""
    with threadpoolctl.threadpool_limits(2, user_api="blas"):
        with one_blas_thread():  # finds the libraries to limit
            pass
        controlled = {lib.filepath for lib in _blas._state["controller"].lib_controllers}
        paths = {path for path, n in _blas_threads().items() if path in controlled and n == 2}
        if not paths:
            pytest.skip("no BLAS here takes two threads")
        yield paths


def test_one_thread_inside_and_the_setting_restored(two_blas_threads):
    with one_blas_thread():
        assert _limited_threads(two_blas_threads) == {1}
    assert _limited_threads(two_blas_threads) == {2}
    with one_blas_thread(False):
        assert _limited_threads(two_blas_threads) == {2}


def test_overlapping_users_restore_once_after_the_last(two_blas_threads):
    """Two solves overlapping in time (entered and left in the order first in, first out):
    the first to leave keeps the limit for the other, the last restores the setting."""
    first, second = one_blas_thread(), one_blas_thread()
    first.__enter__()
    second.__enter__()
    first.__exit__(None, None, None)
    assert _limited_threads(two_blas_threads) == {1}
    second.__exit__(None, None, None)
    assert _limited_threads(two_blas_threads) == {2}


def test_the_limit_is_lifted_when_a_solve_raises(two_blas_threads):
    with pytest.raises(ZeroDivisionError), one_blas_thread():
        1 / 0  # noqa: B018
    assert _limited_threads(two_blas_threads) == {2}


def test_a_large_solve_runs_on_one_thread_and_restores(two_blas_threads, monkeypatch):
    """From ONE_BLAS_THREAD_WORK the solve runs under the limit (seen from inside its ADMM),
    gives the same answer as below the threshold, and leaves BLAS as it was."""
    walks = np.cumsum(np.random.default_rng(2).normal(0, 0.15, (300, 30)), axis=1)
    Y = walks[:, 1:] - walks[:, :1]
    solver = _batch_exact.BatchExact(30, 0.1, 0.02)
    during: list[set[int]] = []
    admm = solver._admm

    def watched(*args):
        during.append(_limited_threads(two_blas_threads))
        return admm(*args)

    monkeypatch.setattr(solver, "_admm", watched)
    X, ok = solver.solve(Y)
    assert len(Y) * solver.m ** 2 >= _batch_exact.ONE_BLAS_THREAD_WORK and during and all(
        d == {1} for d in during)
    assert _limited_threads(two_blas_threads) == {2}
    during.clear()
    monkeypatch.setattr(_batch_exact, "ONE_BLAS_THREAD_WORK", len(Y) * solver.m ** 2 + 1)
    X2, ok2 = solver.solve(Y)
    assert during and all(d == {2} for d in during)
    np.testing.assert_array_equal(ok, ok2)
    np.testing.assert_allclose(X[ok], X2[ok], rtol=0, atol=1e-12)
