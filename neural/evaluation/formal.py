"""What the paper does not measure: do generated trajectories satisfy their formula and bounds?

:func:`formal_report` labels every trajectory with the workspace, checks it with a Spot
:class:`~ltlkit.Monitor` (batched per formula), checks the velocity and acceleration bounds, then
projects the batch with the spec-free :class:`~ltlkit.synthesis.Smoother` and checks both again.

``workspace`` is one :class:`~ltlkit.workspace.Workspace` for every trajectory, or one per
condition (kitchen v2 episodes each have their own layout: a trajectory is checked in the
layout of its episode, ``sample.workspace``).
"""
from __future__ import annotations

import logging
from collections.abc import Sequence
from typing import Any, Literal

import numpy as np

from ltlkit._types import Semantics
from ltlkit.errors import DataError
from ltlkit.workspace import Workspace

__all__ = ["bounds_ok", "formal_report", "satisfied"]

log = logging.getLogger(__name__)


def bounds_ok(points: np.ndarray, *, dt: float, vmax: float, amax: float,
              norm: Literal["box", "l2"] = "box", rtol: float = 1e-6) -> np.ndarray:
    """(B,) whether finite differences of ``points`` (B, T, d) respect vmax and amax.

    Uses the smoother's own measure (:func:`ltlkit.synthesis.smoother.motion_stats`): ``box``
    bounds every axis, ``l2`` the Euclidean norm.
    """
    from ltlkit.synthesis.smoother import motion_stats

    speed, accel = motion_stats(np.asarray(points, dtype=float), dt, norm)  # (B,), (B,)
    return (np.asarray(speed) <= vmax * (1 + rtol)) & (np.asarray(accel) <= amax * (1 + rtol))


def _per_row(workspace: Any, n: int) -> list[Any]:
    """One workspace per row: ``workspace`` repeated, or the sequence itself (length ``n``)."""
    if isinstance(workspace, Workspace):
        return [workspace] * n
    spaces = list(workspace)
    if len(spaces) != n:
        raise DataError(f"{len(spaces)} workspaces for {n} trajectories")
    return spaces


def satisfied(points: np.ndarray, formulas: Sequence[Any], workspace: Any, *,
              semantics: Semantics = "finite") -> np.ndarray:
    """(B,) whether trajectory ``points[i]`` (T, d) satisfies ``formulas[i]`` in its workspace
    (``workspace``: one for all rows, or a sequence of B, one per row)."""
    from ltlkit.monitor import Monitor

    points = np.asarray(points, dtype=float)
    spaces = _per_row(workspace, len(formulas))
    out = np.zeros(len(formulas), dtype=bool)
    groups: dict[tuple[int, str], list[int]] = {}
    for i, (f, ws) in enumerate(zip(formulas, spaces, strict=True)):
        groups.setdefault((id(ws), str(f)), []).append(i)
    for idx in groups.values():
        ws = spaces[idx[0]]
        vals = ws.label(points[idx])  # (b, T, n_ap)
        monitor = Monitor(formulas[idx[0]], semantics=semantics, aps=ws.aps)
        out[idx] = np.asarray(monitor.check_batch(vals).satisfied, dtype=bool)
    return out


def formal_report(points: np.ndarray, formulas: Sequence[Any], workspace: Any, *, dt: float,
                  vmax: float, amax: float, norm: Literal["box", "l2"] = "box",
                  smooth: bool = True) -> dict[str, float]:
    """Shares of trajectories satisfying formula / bounds / both, before and after smoothing.

    ``points`` (B, T, d) or (K, B, T, d) in workspace coordinates, ``formulas`` one per
    condition (length B), ``workspace`` one for all or one per condition. Keys: ``sat_before``,
    ``bounds_before``, ``ok_before``, and with ``smooth`` the same ``*_after`` plus
    ``smooth_inaccurate`` (share the QP solved only approximately).
    """
    pts = np.asarray(points, dtype=float)
    if pts.ndim == 4:
        k = pts.shape[0]
        formulas = list(formulas) * k
        if not isinstance(workspace, Workspace):
            workspace = list(workspace) * k
        pts = pts.reshape(-1, *pts.shape[2:])  # (K * B, T, d)
    report: dict[str, float] = {}
    sat = satisfied(pts, formulas, workspace)
    ok_b = bounds_ok(pts, dt=dt, vmax=vmax, amax=amax, norm=norm)
    report.update(sat_before=float(sat.mean()), bounds_before=float(ok_b.mean()),
                  ok_before=float((sat & ok_b).mean()))
    if not smooth:
        return report
    from ltlkit.synthesis import Smoother

    smoother = Smoother(pts.shape[1], dt, vmax, amax, norm=norm)
    result = smoother.project(pts)
    smoothed = np.asarray(result.points, dtype=float)  # (N, T, d)
    failed = np.array([s != "solved" for s in result.statuses], dtype=bool)  # inaccurate
    sat_a = satisfied(smoothed, formulas, workspace)
    ok_a = bounds_ok(smoothed, dt=dt, vmax=vmax, amax=amax, norm=norm)
    report.update(sat_after=float(sat_a.mean()), bounds_after=float(ok_a.mean()),
                  ok_after=float((sat_a & ok_a).mean()), smooth_inaccurate=float(failed.mean()))
    return report
