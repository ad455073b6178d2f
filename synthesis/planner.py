"""Product-automaton planning: a trajectory that satisfies an LTL formula in a workspace.

``plan(formula, workspace, start)`` discretizes the workspace into grid cells, builds the
product of the grid (king moves plus waiting) with the monitor's deterministic automaton and
finds a shortest run that ends in an accepting product state (see :mod:`.product`). The run's
cell centres are shortcut by line of sight wherever the straight line keeps the same sequence of
label segments, then resampled to ``horizon`` steps: every label segment keeps at least one
sample, and the number of samples per segment (its *timing*) is chosen by a small dynamic
program over the automaton so that stuttering cannot break formulas that count steps (``X``).
The trajectory is checked by the Monitor before it is returned; on failure the grid is refined.

Semantics: ``finite`` (LTLf) reads the trajectory as the whole behaviour, the last sample is the
last letter; ``lasso`` reads ``prefix . last^omega``: the robot stays where it stopped, so the
"cycle" of an accepting lasso is the final cell repeated and ``G F bowl`` means the plan ends in
``bowl``.
"""
from __future__ import annotations

import logging
import time
from dataclasses import dataclass, field
from typing import Literal

import numpy as np

from ltlkit.errors import ConfigError, FormulaError, InfeasibleError
from ltlkit.formula import Formula
from ltlkit.monitor import Monitor, Verdict
from ltlkit.trajectory import Trace, Trajectory
from ltlkit.workspace import Workspace

from .discretize import runs, sample_polyline, shortcut
from .explain import explain, quote
from .product import SATISFIED, Product

__all__ = ["Plan", "plan", "start_conflict", "validate_start"]

log = logging.getLogger(__name__)

PlanSemantics = Literal["finite", "lasso"]
_SEMANTICS = ("finite", "lasso")


@dataclass(frozen=True, eq=False)
class Plan:
    """A planned trajectory and the accepting automaton run behind it."""

    waypoints: np.ndarray  # (n, d): the start, shortcut cell centres, the final cell centre
    automaton_states: tuple[int, ...]  # monitor state after each trajectory step, (T,)
    trajectory: Trajectory  # the dense trajectory of `horizon` steps, checked by the Monitor
    formula: Formula
    semantics: str
    verdict: Verdict | None = None  # the Monitor's verdict on `trajectory`
    segments: tuple[tuple[str, ...], ...] = ()  # true propositions of each label segment
    resolution: float = 0.02  # grid resolution that produced the plan
    plan_time: float = field(default=0.0, compare=False)  # seconds spent in plan()

    def __post_init__(self) -> None:
        wps = np.array(self.waypoints, dtype=float)
        if wps.ndim != 2 or wps.shape[0] < 1 or wps.shape[1] != self.trajectory.dim:
            raise ConfigError(f"Plan.waypoints must be (n, {self.trajectory.dim}), "
                              f"got shape {wps.shape}")
        if len(self.automaton_states) != self.trajectory.T:
            raise ConfigError("Plan.automaton_states must have one state per trajectory step")
        if self.semantics not in _SEMANTICS:
            raise ConfigError(f"Plan.semantics must be one of {_SEMANTICS}, got {self.semantics!r}")
        wps.setflags(write=False)
        object.__setattr__(self, "waypoints", wps)
        object.__setattr__(self, "automaton_states", tuple(int(q) for q in self.automaton_states))

    def to_dict(self) -> dict:
        """A JSON-ready summary (no dense points)."""
        return {"formula": str(self.formula), "semantics": self.semantics,
                "verdict": None if self.verdict is None else self.verdict.verdict,
                "steps": self.trajectory.T, "dt": self.trajectory.dt,
                "waypoints": self.waypoints.tolist(),
                "segments": [list(s) for s in self.segments],
                "automaton_states": list(self.automaton_states),
                "resolution": self.resolution, "plan_time_s": round(self.plan_time, 6)}


class _NoTiming(Exception):
    """A route whose resampling the monitor rejects (internal; the planner retries)."""

    def __init__(self, message: str, *, fatal: bool = False) -> None:
        self.fatal = fatal
        super().__init__(message)


def validate_start(workspace: Workspace, start: object) -> np.ndarray:
    """The start as a float array (d,); ConfigError for a wrong dimension or outside the bounds."""
    try:
        x0 = np.asarray(start, dtype=float).reshape(-1)
    except (TypeError, ValueError):
        raise ConfigError(f"start must be {workspace.dim} numbers, got {start!r}") from None
    if x0.size != workspace.dim:
        raise ConfigError(f"start must have {workspace.dim} coordinates for workspace "
                          f"`{workspace.name}`, got {x0.size}")
    if not np.all(np.isfinite(x0)):
        raise ConfigError(f"start must be finite, got {x0.tolist()}")
    lo = np.asarray(workspace.bounds[0], dtype=float)
    hi = np.asarray(workspace.bounds[1], dtype=float)
    if np.any(x0 < lo - 1e-12) or np.any(x0 > hi + 1e-12):
        raise ConfigError(f"start {_fmt(x0)} lies outside the bounds of workspace "
                          f"`{workspace.name}` ({_fmt(lo)} .. {_fmt(hi)})")
    return x0


def start_conflict(monitor: Monitor, workspace: Workspace, start: np.ndarray) -> str | None:
    """Why the start point alone already violates the specification, or None."""
    val = workspace.label(start[None])  # (1, n_ap)
    q0 = monitor.step(np.array([monitor.initial]), val)
    if not bool(monitor.dead(q0)[0]):
        return None
    here = [a for a, v in zip(workspace.aps, val[0]) if v]
    where = f"lies in {quote(here, 'and')}" if here else "lies in no region"
    return f"the start {_fmt(start)} {where}, so the specification is violated from the first step"


def _fmt(x: np.ndarray) -> str:
    return "(" + ", ".join(f"{v:g}" for v in np.asarray(x).reshape(-1)) + ")"


def _check_options(semantics: str, resolution: float, horizon: int, dt: float) -> None:
    if semantics not in _SEMANTICS:
        raise ConfigError(f"semantics must be one of {', '.join(_SEMANTICS)}, got {semantics!r}")
    if not (isinstance(resolution, (int, float)) and np.isfinite(resolution) and resolution > 0):
        raise ConfigError(f"resolution must be a positive number, got {resolution!r}")
    if isinstance(horizon, bool) or not isinstance(horizon, (int, np.integer)) or horizon < 1:
        raise ConfigError(f"horizon must be a positive integer, got {horizon!r}")
    if not (isinstance(dt, (int, float)) and np.isfinite(dt) and dt > 0):
        raise ConfigError(f"dt must be a positive number, got {dt!r}")


def plan(formula: Formula | str, workspace: Workspace | str, start: object, *,
         semantics: PlanSemantics = "finite", resolution: float = 0.02, horizon: int = 50,
         dt: float = 0.1, max_refinements: int = 2) -> Plan:
    """Plan a trajectory of ``horizon`` steps from ``start`` that satisfies ``formula``.

    ``workspace`` is a Workspace, ``"kitchen"`` or a file. The grid has cells of side at most
    ``resolution``; when an accepting route cannot be resampled into a trajectory the Monitor
    accepts, the grid is refined (halved) up to ``max_refinements`` times.

    Raises ConfigError for bad options or a start of the wrong dimension or outside the bounds,
    FormulaError for propositions the workspace does not define, and InfeasibleError (with
    workspace-terms ``reasons``) when no trajectory satisfies the formula.
    """
    t_start = time.perf_counter()
    f = Formula.coerce(formula)
    ws = Workspace.resolve(workspace)
    _check_options(semantics, resolution, horizon, dt)
    unknown = [a for a in f.aps if a not in ws.aps]
    if unknown:
        raise FormulaError(f"formula mentions {quote(unknown, 'and')}, not a region or property "
                           f"of workspace `{ws.name}`")
    monitor = Monitor(f, semantics=semantics, aps=ws.aps)  # compiled once per formula (cached)
    x0 = validate_start(ws, start)
    head = f"no trajectory from {_fmt(x0)} in workspace `{ws.name}` satisfies `{f}` " \
           f"under {semantics} semantics"
    if bool(monitor.dead(np.array([monitor.initial]))[0]):
        raise InfeasibleError(head, ["the formula is unsatisfiable: no sequence of "
                                     + "regions satisfies it"])
    conflict = start_conflict(monitor, ws, x0)
    if conflict:
        raise InfeasibleError(head, [conflict])
    failures: list[str] = []
    res = float(resolution)
    for attempt in range(max_refinements + 1):
        product = Product.build(monitor, ws, res, x0)
        path = product.search()
        if path is None:
            reasons, missing = explain(product, ws.aps, f.aps, res)
            if missing and attempt < max_refinements:
                res /= 2
                continue
            if semantics == "lasso":
                reasons.append("under lasso semantics the robot stays where it stops: what must "
                               "hold infinitely often (G F ...) must hold together at its final "
                               "point")
            raise InfeasibleError(head, reasons + failures)
        try:
            result = _realize(product, monitor, ws, x0, path, horizon=horizon, dt=dt)
        except _NoTiming as exc:
            failures.append(f"at resolution {res:g}: {exc}")
            if exc.fatal:
                raise InfeasibleError(head, failures) from None
            log.info("plan: %s; refining the grid", exc)
            res /= 2
            continue
        wps, states, traj, verdict, segments = result
        return Plan(wps, states, traj, f, semantics, verdict=verdict, segments=segments,
                    resolution=res, plan_time=time.perf_counter() - t_start)
    raise InfeasibleError(head + " (accepting routes exist, but none could be resampled into "
                          f"{horizon} steps that the monitor accepts)", failures)


def _realize(product: Product, monitor: Monitor, ws: Workspace, x0: np.ndarray,
             path: np.ndarray, *, horizon: int, dt: float) -> tuple:
    """Waypoints, states, trajectory, verdict and segments for a product run, or _NoTiming."""
    grid = product.grid
    cells = path % grid.n_cells  # (L,)
    pts = grid.centre_of(cells)  # (L, d)
    pts[0] = x0
    letters = product.classes[product.cell_class[cells]]  # (L, n_ap)
    moved = np.concatenate([[True], cells[1:] != cells[:-1]])  # drop waits: timing is redone
    step = float(grid.cell_size.min()) / 4
    wps = shortcut(pts[moved], letters[moved], ws, step=step)
    fine = sample_polyline(wps, step / 2)  # (M, d)
    starts, run_vals = runs(ws.label(fine))
    lengths = np.diff(np.append(starts, len(fine)))  # (r,)
    if len(starts) > horizon:
        raise _NoTiming(f"the route crosses {len(starts)} label segments but the horizon has "
                        f"only {horizon} steps; raise the horizon to at least {len(starts)}",
                        fatal=True)
    mult = _timing(monitor, run_vals, lengths, horizon)
    if mult is None:
        raise _NoTiming(f"no timing of the route's {len(starts)} label segments in {horizon} "
                        "steps is accepted")
    idx = np.concatenate([s + np.minimum(((np.arange(m) + 0.5) * n / m).astype(np.int64), n - 1)
                          for s, n, m in zip(starts, lengths, mult)])  # (T,)
    idx[0], idx[-1] = 0, len(fine) - 1
    traj = Trajectory(fine[idx], dt=dt)
    trace = Trace.from_trajectory(traj, ws)
    verdict = monitor.check(trace)
    if not verdict.ok:
        raise _NoTiming(f"the monitor rejected the resampled route: {verdict.reason}")
    states = _run_states(monitor, trace.valuations)
    segments = tuple(tuple(a for a, v in zip(ws.aps, row) if v) for row in run_vals)
    return wps, states, traj, verdict, segments


def _run_states(monitor: Monitor, vals: np.ndarray) -> tuple[int, ...]:
    q = np.array([monitor.initial])
    out = []
    for row in vals:
        q = monitor.step(q, row[None])
        out.append(int(q[0]))
    return tuple(out)


def _proportional(lengths: np.ndarray, T: int) -> np.ndarray:
    """At least one step per segment, the rest shared by length (largest remainder), (r,)."""
    r = len(lengths)
    share = lengths / lengths.sum() * (T - r)
    m = np.floor(share).astype(np.int64)
    left = (T - r) - int(m.sum())
    m[np.argsort(-(share - m), kind="stable")[:left]] += 1
    return m + 1


def _timing(monitor: Monitor, run_vals: np.ndarray, lengths: np.ndarray,
            T: int) -> np.ndarray | None:
    """Steps per label segment (r,), summing to T, whose stuttered trace the automaton accepts.

    Tries the length-proportional timing first, then a dynamic program minimizing the total
    deviation from it.
    """
    r, Q = len(run_vals), int(monitor.n_states)
    ideal = _proportional(lengths, T)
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
