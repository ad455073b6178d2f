"""Timing of a resampled route: how many trajectory samples each label segment gets.

A route crosses label segments ``l_0 .. l_{r-1}``; a trajectory of ``T`` samples spells
``l_0^m_0 ... l_{r-1}^m_{r-1}`` with every ``m_i >= 1`` and ``sum m_i = T``. Most formulas do not
care about the ``m_i`` (they are stutter-invariant); those that count steps with ``X`` do.
:func:`timing` tries the length-proportional choice and otherwise solves a small dynamic
program over the monitor's states for the accepted choice closest to it.
"""
from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from .product import SATISFIED

if TYPE_CHECKING:  # pragma: no cover
    from ltlkit.monitor import Monitor

__all__ = ["proportional", "timing"]


def proportional(lengths: np.ndarray, T: int) -> np.ndarray:
    """Steps per segment (r,) proportional to ``lengths`` (largest remainder), each >= 1,
    summing to ``T`` (needs ``T >= r``)."""
    share = lengths / lengths.sum() * T  # (r,)
    m = np.maximum(np.floor(share).astype(np.int64), 1)
    rest = share - m  # what each segment still deserves
    while m.sum() < T:
        k = int(np.argmax(rest))
        m[k] += 1
        rest[k] -= 1
    while m.sum() > T:
        k = int(np.argmin(np.where(m > 1, rest, np.inf)))
        m[k] -= 1
        rest[k] += 1
    return m


def timing(monitor: Monitor, run_vals: np.ndarray, lengths: np.ndarray,
            T: int) -> np.ndarray | None:
    """Steps per label segment (r,), summing to T, whose stuttered trace the automaton accepts.

    Tries the length-proportional timing first, then a dynamic program minimizing the total
    deviation from it.
    """
    r, Q = len(run_vals), int(monitor.n_states)
    ideal = proportional(lengths, T)
    states = np.tile(np.arange(Q), r)
    P = np.asarray(monitor.step(states, np.repeat(run_vals, Q, axis=0))).reshape(r, Q)
    fin = np.asarray(monitor.verdict_at_end(np.arange(Q), np.repeat(run_vals[-1:], Q, axis=0)))
    accept = fin == SATISFIED  # (Q,)
    q = int(monitor.initial)
    for i, m in enumerate(ideal):
        for _ in range(int(m)):
            q = int(P[i, q])
    if accept[q]:
        return ideal
    return _timing_dp(P, accept, int(monitor.initial), ideal, T)


def _timing_dp(P: np.ndarray, accept: np.ndarray, q0: int, ideal: np.ndarray,
               T: int) -> np.ndarray | None:
    """min sum |m_i - ideal_i| s.t. sum m_i = T, m_i >= 1 and the run ends accepting."""
    r, Q = P.shape
    cost = np.full((T + 1, Q), np.inf)  # cost[u, q]: u steps used, monitor in q
    cost[0, q0] = 0.0
    back = []
    for i in range(r):
        new = np.full((T + 1, Q), np.inf)
        bm = np.zeros((T + 1, Q), dtype=np.int64)
        bq = np.zeros((T + 1, Q), dtype=np.int64)
        live = np.flatnonzero(np.isfinite(cost).any(axis=0))
        cur = np.arange(Q)
        for m in range(1, T + 1):
            cur = P[i][cur]  # state after m repeats of segment i, from each q
            for q in live:
                cand = cost[:T + 1 - m, q] + abs(m - ideal[i])  # from u to u + m
                tq = cur[q]
                better = cand < new[m:, tq]
                new[m:, tq][better] = cand[better]
                bm[m:, tq][better] = m
                bq[m:, tq][better] = q
        cost = new
        back.append((bm, bq))
    final = np.where(accept, cost[T], np.inf)
    if not np.isfinite(final).any():
        return None
    q_end: int = int(np.argmin(final))
    u_end: int = T
    mult = np.zeros(r, dtype=np.int64)
    for i in range(r - 1, -1, -1):
        bm, bq = back[i]
        mult[i] = bm[u_end, q_end]
        u_end, q_end = u_end - int(bm[u_end, q_end]), int(bq[u_end, q_end])
    return mult
