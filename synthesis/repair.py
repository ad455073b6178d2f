"""Verify-and-repair: smooth a trajectory without breaking its specification.

:func:`project` smooths, labels the result through the workspace and runs the monitor. If
smoothing broke the specification (say, a corner was cut through a forbidden region), each
offending step -- a step whose formula propositions differ from the input's -- is confined to a
convex cell: the inner cell (``Region.halfspaces()``) of the region it had and lost, or a
halfspace separating it from the region it entered. Then it re-solves; a bounded number of
rounds. The answer is a trajectory whose :class:`~ltlkit.certificate.Certificate` is ``ok``
(verdict satisfied, bounds held), or :class:`~ltlkit.errors.InfeasibleError` with one reason
per round.

Which verdicts count: only ``satisfied`` (``Certificate.ok``). An input that does not satisfy
the formula can only come back if smoothing alone happens to make it satisfy: the repair keeps
the input's labels, so it cannot fix a violating input (plan one first,
:func:`ltlkit.synthesis.plan`). Under ``rv`` semantics an ``inconclusive`` verdict is not
certified either: a prefix of a safety property such as ``G !stove`` is at best inconclusive
there (some infinite continuation can still enter the stove), so certify such formulas under
``finite`` or ``lasso`` semantics; ``rv`` certifies what no continuation can undo, such as a
reached ``F goal``.
"""
from __future__ import annotations

import logging
from dataclasses import dataclass
from typing import Any

import numpy as np

from ltlkit.certificate import Certificate, workspace_monitor
from ltlkit.errors import ConfigError, InfeasibleError, TrajectoryError

from .smoother import CellConstraint, Norm, Smoother

__all__ = ["Projection", "project"]

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class Projection:
    """A smoothed trajectory with its certificate; ``rounds`` = repair rounds used (0: none).

    :func:`project` only returns certified projections, so ``ok`` is always True for them.
    """

    trajectory: Any  # ltlkit.trajectory.Trajectory
    certificate: Certificate
    rounds: int

    @property
    def ok(self) -> bool:
        """True when the certificate says satisfied and within bounds."""
        return self.certificate.ok


def project(y: Any, formula: Any, workspace: Any, *, vmax: float, amax: float,
            dt: float | None = None, semantics: str | None = None, norm: Norm = "box",
            max_rounds: int = 5, jerk_weight: float = 0.0) -> Projection:
    """Smooth ``y`` (a Trajectory or points ``(T, d)``) onto the bounds so that it satisfies
    ``formula`` in ``workspace``; returns the trajectory with an ``ok`` certificate.

    ``semantics`` defaults to ``lasso`` for a trajectory with a loop and ``finite`` otherwise.
    A loop ``k`` is smoothed periodically (the bounds hold across the seam from the last point
    back to ``points[k]``, :class:`~ltlkit.synthesis.Smoother` ``loop=k``), checked as the
    infinite behaviour, and kept by the result's trajectory and certificate.

    Raises :class:`InfeasibleError` (``reasons``: each round's verdict and what failed) when
    the result does not satisfy the formula with the bounds held: ``max_rounds`` rounds of
    keep-in-cell constraints did not restore a satisfying input's verdict, the bounds and
    cells admit no trajectory, or the input itself does not satisfy the formula and smoothing
    did not change that. ``inconclusive`` (``rv``) is not satisfied; see the module docstring.
    """
    from ltlkit.trajectory import Trajectory
    from ltlkit.workspace import Workspace

    if isinstance(max_rounds, bool) or not isinstance(max_rounds, int) or max_rounds < 0:
        raise ConfigError(f"max_rounds must be an integer >= 0, got {max_rounds!r}")
    ws = Workspace.resolve(workspace)
    traj = y if isinstance(y, Trajectory) else Trajectory(np.asarray(y, dtype=float),
                                                          dt=dt or 0.1)
    if dt is None and not traj.uniform:
        raise TrajectoryError("the smoother needs a constant time step, but the trajectory's "
                              "time stamps are not equally spaced (pass dt= to override)")
    step_dt = float(dt if dt is not None else traj.dt)
    loop = traj.loop
    semantics = semantics or ("finite" if loop is None else "lasso")
    if loop is not None and semantics != "lasso":
        raise ConfigError(f"the trajectory loops back to step {loop}, an infinite behaviour: "
                          f"check it under lasso semantics, not {semantics}")
    points = np.asarray(traj.points, dtype=float)  # (T, d)
    monitor, cols = workspace_monitor(formula, semantics, ws)
    y_vals = ws.label(points)  # (T, n_ap) in ws.aps order; the monitor reads y_vals[:, cols]
    target = monitor.check(y_vals[:, cols], loop=loop)
    smoother = Smoother(points.shape[0], step_dt, vmax, amax, norm=norm,
                        jerk_weight=jerk_weight, loop=loop)
    margin = 1e-5 * (1.0 + _extent(ws, points))
    cells: dict[int, list[tuple[np.ndarray, float]]] = {}
    statuses: list[str] = []
    reasons: list[str] = []
    for rounds in range(max_rounds + 1):
        constraints = [CellConstraint(t, np.array([r[0] for r in rows]),
                                      np.array([r[1] for r in rows]), slack=margin / 2)
                       for t, rows in sorted(cells.items())]
        try:
            result = smoother.project(points, cells=constraints)
        except InfeasibleError as exc:
            reasons.append(f"round {rounds}: {exc}")
            break
        statuses.append(result.status)
        x = result.points
        x_vals = ws.label(x)
        verdict = monitor.check(x_vals[:, cols], loop=loop)
        if verdict.verdict == "satisfied":
            smoothed = Trajectory(x, dt=step_dt, loop=loop)
            cert = Certificate.issue(smoothed, monitor.formula, ws, vmax=vmax, amax=amax,
                                     dt=step_dt, semantics=semantics, norm=norm,
                                     solver_statuses=tuple(statuses), rounds=rounds)
            if cert.ok:
                log.info("project: %s after %d repair round(s)", cert.verdict, rounds)
                return Projection(smoothed, cert, rounds)
            reasons.append(f"round {rounds}: satisfied, but the bounds do not hold (max speed "
                           f"{cert.max_speed:.6g}, max accel {cert.max_accel:.6g}; solver "
                           f"status {result.status})")
            break
        changed = x_vals[:, cols] != y_vals[:, cols]  # (T, n_formula_ap)
        offending = np.flatnonzero(changed.any(axis=1))
        reasons.append(f"round {rounds}: smoothed trajectory is {verdict.verdict} "
                       f"({verdict.reason}); {len(offending)} step(s) changed labels"
                       + (f": {offending[:8].tolist()}" if len(offending) else ""))
        if not target.ok:  # keeping the input's labels cannot make it satisfy
            break
        if not _confine_offending(ws, points, x, y_vals, x_vals, cols, verdict.step,
                                  offending, margin, cells):
            break
    raise _failure(monitor.formula, target, vmax, amax, norm, semantics, reasons)


def _confine_offending(ws: Any, points: np.ndarray, x: np.ndarray, y_vals: np.ndarray,
                       x_vals: np.ndarray, cols: list[int], step: int, offending: np.ndarray,
                       margin: float, cells: dict[int, list[tuple[np.ndarray, float]]]) -> int:
    """Confine the offending steps to the input's labels; returns how many halfspaces were
    added (0: nothing new to try).

    First the steps that decided the verdict: up to the deciding step, and every step that
    entered a region it must not; later lost visits only if that adds nothing.
    """
    gained = (x_vals[:, cols] & ~y_vals[:, cols]).any(axis=1)  # (T,)
    first = [t for t in offending if t <= step or gained[t]]
    for group in (first, offending):
        added = sum(_confine(ws, int(t), points[t], x[t], y_vals[t], x_vals[t], cols,
                             margin, cells) for t in group)
        if added:
            return added
    return 0


def _failure(formula: str, target: Any, vmax: float, amax: float, norm: str, semantics: str,
             reasons: list[str]) -> InfeasibleError:
    """The InfeasibleError of :func:`project`: what the input was, what each round found."""
    bounds = f"vmax = {vmax:g}, amax = {amax:g} ({norm})"
    if target.ok:
        return InfeasibleError(f"smoothing onto {bounds} breaks {formula!r} (satisfied "
                               "before) and keep-in-cell repair did not restore it", reasons)
    hint = ("; under rv semantics a prefix of a safety property is at best inconclusive: "
            "certify it under finite or lasso semantics"
            if semantics == "rv" and target.verdict == "inconclusive" else
            "; repair keeps the input's labels, so start from a satisfying trajectory "
            "(e.g. ltlkit.synthesis.plan)")
    return InfeasibleError(f"the input is {target.verdict} under {semantics} semantics, not "
                           f"satisfied ({target.reason}), and smoothing onto {bounds} did not "
                           f"make it satisfy {formula!r}" + hint, reasons)


def _extent(ws: Any, points: np.ndarray) -> float:
    lo, hi = ws.bounds if ws.bounds is not None else (points.min(0), points.max(0))
    return float(np.max(np.asarray(hi, dtype=float) - np.asarray(lo, dtype=float)))


def _confine(ws: Any, t: int, yt: np.ndarray, xt: np.ndarray, y_val: np.ndarray,
             x_val: np.ndarray, cols: list[int], margin: float,
             cells: dict[int, list[tuple[np.ndarray, float]]]) -> int:
    """Add halfspaces for step ``t`` so that it keeps the input's labels; returns how many."""
    rows = cells.setdefault(t, [])
    before = len(rows)
    known = {(tuple(np.round(a, 12)), round(b, 12)) for a, b in rows}

    def add(a: np.ndarray, b: float) -> None:
        key = (tuple(np.round(a, 12)), round(float(b), 12))
        if key not in known:
            known.add(key)
            rows.append((np.asarray(a, dtype=float), float(b)))

    for col in cols:
        ap = ws.aps[col]
        if y_val[col] and not x_val[col]:  # lost a region it had: stay in that region's cell
            had = [r for r in ws.regions_with(ap) if r.contains(yt)]
            if had:
                A, b = had[0].halfspaces()
                for a_row, b_i in zip(A, b, strict=True):
                    add(a_row, b_i - margin)
        elif x_val[col] and not y_val[col]:  # entered a region it must avoid: separate
            for region in ws.regions_with(ap):
                if region.contains(xt):
                    a_row, b_i = _separating(region, yt)
                    add(a_row, b_i - margin)
    return len(rows) - before


def _separating(region: Any, point: np.ndarray) -> tuple[np.ndarray, float]:
    """A halfspace ``a x <= b`` holding ``point`` and excluding ``region`` (from outside)."""
    if region.kind == "disc":
        c = np.asarray(region.center, dtype=float)
        n = point - c
        norm = float(np.linalg.norm(n))
        n = n / norm if norm > 0 else np.eye(len(c))[0]
        return -n, -(float(n @ c) + float(region.radius))
    A, b = region.halfspaces()  # boxes, convex polygons: the region itself
    i = int(np.argmax(A @ point - b))  # the face the point is furthest outside of
    return -A[i], -float(b[i])
