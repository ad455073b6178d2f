"""The box smoother's set-up-free exact path for plain problems (numpy only).

A plain box problem (no pins, no cells, ``jerk_weight=0``, no loop) splits into one 1-D QP
per axis. :func:`solve_numpy` solves all of a batch's axis problems together with
:class:`~ltlkit.synthesis._batch_exact.BatchExact`; what that does not certify goes to the dense
dual active-set method (:class:`~ltlkit.synthesis._small_exact.AxisDense`), and what that
gives up on to OSQP. Nothing here imports scipy, osqp or numba, so a small job pays only for
its solve. :func:`numpy_applies` is ``solver="auto"``'s choice between this path and the
compiled kernel (see :data:`KERNEL_WARM_MAX_PROBLEMS`).
"""
from __future__ import annotations

import logging
from typing import Any

import numpy as np

from . import smoother_box
from ._batch_exact import MAX_T, BatchExact
from .smoother_base import SmootherConfig, within_bounds

__all__ = ["KERNEL_WARM_MAX_PROBLEMS", "MAX_T", "numpy_applies", "solve_numpy"]

log = logging.getLogger(__name__)

#: solver="auto" and a compiled kernel already loaded in the process for this (T, dv, da): the
#: kernel solves plain batches of fewer axis problems than this, the numpy path larger ones
#: (where it is faster per problem). With no kernel loaded the numpy path takes every plain
#: batch: loading the kernel (importing numba, reading its cache: 0.5-1 s) never pays, as the
#: numpy path is faster per problem on large batches. Measured by
#: ``benchmarks/smooth.py --break-even`` (T = 50, the baseline's trajectories, the 2-core
#: machine): since the numpy path's penalty per row and early polishes (issue 17) the loaded
#: kernel was faster up to 200 axis problems and the numpy path from 400 (load 5.0), faster up
#: to 100 and from 200 in a run with BLAS on one thread throughout (load 5.0).
KERNEL_WARM_MAX_PROBLEMS = 300
#: what the batch solver leaves goes to the dense dual active-set method while (problems left)
#: x T is at most this (it costs milliseconds per problem, growing fast with T), else to OSQP
DENSE_MAX_WORK = 400
_SOLVERS: dict[tuple[int, float, float], Any] = {}  # batch solvers, per (T, dv, da)
_DENSE: dict[tuple[int, float, float], Any] = {}  # dense fallback solvers, per (T, dv, da)


def numpy_applies(c: SmootherConfig, problems: int) -> bool:
    """Whether a plain box batch of ``problems`` axis problems takes the numpy path:
    ``solver="numpy"``, or ``solver="auto"`` unless a loaded kernel is faster for it."""
    if c.jerk_weight != 0.0 or c.loop is not None or c.T > MAX_T:
        return False
    if c.solver == "numpy":
        return True
    return c.solver == "auto" and not ((c.T, c.dv, c.da) in smoother_box._KERNELS
                                       and problems < KERNEL_WARM_MAX_PROBLEMS)


def _solver(cache: dict[tuple[int, float, float], Any], c: SmootherConfig, make: Any) -> Any:
    """The cached solver for ``c``'s ``(T, dv, da)``, made on first use (one configuration at a
    time: each holds (2T, 2T) matrices). Safe under threads: at worst one is made twice."""
    key = (c.T, c.dv, c.da)
    solver = cache.get(key)
    if solver is None:
        solver = make(c.T, c.dv, c.da)
        cache.clear()
        cache[key] = solver
    return solver


def solve_numpy(c: SmootherConfig, batch: np.ndarray, out: np.ndarray) -> tuple[list[int], int]:
    """Plain problems of ``batch (B, T, d)`` by the numpy path, written into ``out``. Returns
    the indices it left (for OSQP) and its iterations (ADMM iterations of the batch solver
    and active-set steps of the dense one, summed)."""
    B, T, d = batch.shape
    y0 = batch[:, :1]  # (B, 1, d)
    Y = (batch[:, 1:] - y0).transpose(0, 2, 1).reshape(B * d, T - 1)  # (B*d, T-1)
    solver = _solver(_SOLVERS, c, BatchExact)
    X, ok, iterations = solver.solve_counted(Y)
    stragglers = np.flatnonzero(~ok)
    if stragglers.size * T > DENSE_MAX_WORK:  # too slow one by one: OSQP takes them
        stragglers = stragglers[:0]
    if stragglers.size:  # not certified: the dense dual active-set method
        from ._small_exact import AxisDense

        dense = _solver(_DENSE, c, AxisDense)
    for i in stragglers:
        x = dense.solve(Y[i])
        if x is not None:
            X[i], ok[i] = x, True
            iterations += dense.last_steps
    x = np.concatenate([np.zeros((B, d, 1)), X.reshape(B, d, T - 1)], axis=2)  # (B, d, T)
    out[:] = x.transpose(0, 2, 1) + y0
    solved = ok.reshape(B, d).all(axis=1)  # (B,)
    left: list[int] = []
    for i in np.flatnonzero(~(solved & within_bounds(out, c))):
        if solved[i]:
            out[i], status = smoother_box._into_bounds(out[i], c, "solved")  # round-off, at most
            if status == "solved":
                continue
        left.append(int(i))
    if left:
        log.debug("box smoother: the numpy path left %d of %d trajectories to OSQP", len(left), B)
    return left, iterations
