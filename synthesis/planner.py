"""Product-automaton planning: a trajectory that satisfies an LTL formula in a workspace.

``plan(formula, workspace, start)`` discretizes the workspace into grid cells, builds the
product of the grid (king moves plus waiting) with the monitor's deterministic automaton and
finds a shortest run that ends in an accepting product state (see :mod:`.product`). The run's
cell centres are shortcut by line of sight: first wherever the monitor, reading the straight
line's label segments, ends in the same state as along the route (so incidental regions may
change but the run stays accepting), else only where the label segments are exactly the
route's. The polyline is resampled to ``horizon`` steps: every label segment keeps at least one
sample, and the number of samples per segment (its *timing*) is chosen by a small dynamic
program over the automaton so that stuttering cannot break formulas that count steps (``X``).
The trajectory is checked by the Monitor before it is returned; on failure the grid is refined.

Semantics: ``finite`` (LTLf) reads the trajectory as the whole behaviour, the last sample is the
last letter; ``lasso`` reads ``prefix . last^omega``: the robot stays where it stopped, so the
"cycle" of an accepting lasso is the final cell repeated and ``G F bowl`` means the plan ends in
``bowl``. Under ``finite`` the planner first looks for a plan that satisfies both readings (the
robot does stay where it stops), so weak-next obligations such as ``X F pot`` are met rather
than discharged by the end of the trace.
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
from ltlkit.workspace import Workspace, validate_start

from .discretize import MAX_CELLS, Validator, runs, same_runs_as, sample_polyline, shortcut
from .explain import explain, quote
from .product import Product
from .timing import timing

__all__ = ["Plan", "plan", "start_conflict", "validate_start"]

log = logging.getLogger(__name__)

PlanSemantics = Literal["finite", "lasso"]
_SEMANTICS = ("finite", "lasso")
_UNSAT = "the formula is unsatisfiable: no sequence of regions satisfies it"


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
    stays_satisfied: bool = False  # also satisfied if the robot stays at its end forever (lasso)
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

    def __repr__(self) -> str:
        verdict = None if self.verdict is None else self.verdict.verdict
        return (f"Plan({str(self.formula)!r}, semantics={self.semantics!r}, "
                f"T={self.trajectory.T}, waypoints={len(self.waypoints)}, verdict={verdict!r})")

    def to_dict(self) -> dict:
        """A JSON-ready summary (no dense points)."""
        return {"formula": str(self.formula), "semantics": self.semantics,
                "verdict": None if self.verdict is None else self.verdict.verdict,
                "steps": self.trajectory.T, "dt": self.trajectory.dt,
                "waypoints": self.waypoints.tolist(),
                "segments": [list(s) for s in self.segments],
                "automaton_states": list(self.automaton_states),
                "resolution": self.resolution, "stays_satisfied": self.stays_satisfied,
                "plan_time_s": round(self.plan_time, 6)}


class _NoTiming(Exception):
    """A route whose resampling the monitor rejects (internal; the planner retries)."""

    def __init__(self, message: str, *, fatal: bool = False) -> None:
        self.fatal = fatal
        super().__init__(message)


def start_conflict(monitor: Monitor, workspace: Workspace, start: np.ndarray) -> str | None:
    """Why the start point alone already violates the specification, or None.

    None too for an unsatisfiable formula: that is not the start's fault.
    """
    if bool(monitor.dead(np.array([monitor.initial]))[0]):
        return None
    val = workspace.label(start[None])  # (1, n_ap)
    q0 = monitor.step(np.array([monitor.initial]), val)
    if not bool(monitor.dead(q0)[0]):
        return None
    here = np.flatnonzero(val[0])  # the true propositions; blame those whose removal helps
    trial = np.repeat(val, len(here), axis=0)  # (h, n_ap)
    trial[np.arange(len(here)), here] = False
    ok = ~monitor.dead(monitor.step(np.full(len(here), monitor.initial), trial))
    names = [workspace.aps[j] for j in (here[ok] if ok.any() else here)]
    where = f"lies in {quote(names, 'and')}" if names else "lies in no region"
    return f"the start {_fmt(start)} {where}, so the specification is violated from the first step"


def _steps(n: int) -> str:
    return f"{n} step" if n == 1 else f"{n} steps"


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
         dt: float = 0.1, max_refinements: int = 2, prefer_staying: bool = True) -> Plan:
    """Plan a trajectory of ``horizon`` steps from ``start`` that satisfies ``formula``.

    ``workspace`` is a Workspace, ``"kitchen"`` or a file. The grid has cells of side at most
    ``resolution``; when an accepting route cannot be resampled into a trajectory the Monitor
    accepts, the grid is refined (halved) up to ``max_refinements`` times.

    ``prefer_staying`` (finite semantics): first look for a plan that also satisfies the formula
    when the robot stays at its final point forever (the lasso reading), so that an obligation
    such as ``X F pot`` is met rather than discharged by the trace ending (``X`` is the weak
    next in LTLf); fall back to the plain finite reading. ``Plan.stays_satisfied`` says which.

    Raises ConfigError for bad options or a bad start (not d finite numbers inside the bounds:
    :func:`~ltlkit.workspace.validate_start`, the check generate and the CLI share too),
    FormulaError for propositions the workspace does not define, and InfeasibleError (with
    workspace-terms ``reasons``) when no trajectory satisfies the formula.
    """
    t_start = time.perf_counter()
    f = Formula.coerce(formula)
    ws = Workspace.resolve(workspace)
    monitor, x0, head = _prepare(f, ws, start, semantics, resolution, horizon, dt)
    found = None
    if semantics == "finite" and prefer_staying:
        lasso = Monitor(f, semantics="lasso", aps=ws.aps)
        if start_conflict(lasso, ws, x0) is None:
            try:
                found = _search(f, ws, x0, lasso, monitor, resolution, 0, head,
                                horizon=horizon, dt=dt)
            except InfeasibleError as exc:
                log.info("plan: no plan that holds while the robot stays (%s)", exc.reasons)
    staying = found is not None
    if found is None:
        found = _search(f, ws, x0, monitor, monitor, resolution, max_refinements, head,
                        horizon=horizon, dt=dt)
    res, (wps, states, traj, verdict, segments) = found
    return Plan(wps, states, traj, f, semantics, verdict=verdict, segments=segments,
                resolution=res, stays_satisfied=staying or semantics == "lasso",
                plan_time=time.perf_counter() - t_start)


def _search(f: Formula, ws: Workspace, x0: np.ndarray, monitor: Monitor, checker: Monitor,
            resolution: float, max_refinements: int, head: str, *, horizon: int,
            dt: float) -> tuple[float, tuple]:
    """Search with ``monitor``, realize and check with both monitors, refining the grid."""
    if bool(monitor.dead(np.array([monitor.initial]))[0]):
        raise InfeasibleError(head, [_UNSAT])
    failures: list[str] = []
    res = float(resolution)
    for attempt in range(max_refinements + 1):
        last = attempt == max_refinements or not _can_refine(ws, res)
        product = Product.build(monitor, ws, res, x0)
        path = product.search()
        if path is None:
            reasons, refine = explain(product, ws.aps, f.aps, res, checker.semantics)
            if refine and not last:
                res /= 2
                continue
            raise InfeasibleError(head, reasons + failures)
        try:
            return res, _realize(product, monitor, checker, ws, x0, path, horizon=horizon,
                                 dt=dt)
        except _NoTiming as exc:
            failures.append(f"at resolution {res:g}: {exc}")
            if exc.fatal or last:
                break
            log.info("plan: %s; refining the grid", exc)
            res /= 2
    raise InfeasibleError(head + " (accepting routes exist, but none could be resampled into "
                          f"{_steps(horizon)} that the monitor accepts)", failures)


def _prepare(f: Formula, ws: Workspace, start: object, semantics: str, resolution: float,
             horizon: int, dt: float) -> tuple[Monitor, np.ndarray, str]:
    """Validate the request: the Monitor, the start (d,) and the head of infeasibility errors."""
    _check_options(semantics, resolution, horizon, dt)
    unknown = [a for a in f.aps if a not in ws.aps]
    if unknown:
        raise FormulaError(f"formula mentions {quote(unknown, 'and')}, not a region or property "
                           f"of workspace `{ws.name}`")
    monitor = Monitor(f, semantics=semantics, aps=ws.aps)  # type: ignore[arg-type]  # cached
    x0 = validate_start(ws, start)
    head = (f"no trajectory from {_fmt(x0)} in workspace `{ws.name}` satisfies `{f}` "
            f"under {semantics} semantics")
    if bool(monitor.dead(np.array([monitor.initial]))[0]):
        raise InfeasibleError(head, [_UNSAT])
    conflict = start_conflict(monitor, ws, x0)
    if conflict:
        raise InfeasibleError(head, [conflict])
    return monitor, x0, head


def _can_refine(ws: Workspace, res: float) -> bool:
    lo, hi = (np.asarray(b, dtype=float) for b in ws.bounds)  # type: ignore[union-attr]
    return float(np.prod(np.ceil((hi - lo) / (res / 2)))) <= MAX_CELLS


def _realize(product: Product, monitor: Monitor, checker: Monitor, ws: Workspace,
             x0: np.ndarray, path: np.ndarray, *, horizon: int, dt: float) -> tuple:
    """Waypoints, states, trajectory, verdict and segments for a product run, or _NoTiming.

    ``monitor`` searched the product and times the resampling; ``checker`` (the requested
    semantics; may be the same) must accept the trajectory too.
    """
    grid = product.grid
    cells, states = path % grid.n_cells, path // grid.n_cells  # (L,), (L,)
    pts = grid.centre_of(cells)  # (L, d)
    pts[0] = x0
    first = np.flatnonzero(np.concatenate([[True], cells[1:] != cells[:-1]]))  # drop waits
    last = np.append(first[1:] - 1, len(cells) - 1)
    letters = product.classes[product.cell_class[cells[first]]]  # (n, n_ap)
    step = float(grid.cell_size.min()) / 8  # shortcut tests and resampling see the same points
    error = None
    for valid in (_same_states(monitor, letters, states[first], states[last]),
                  same_runs_as(letters)):
        wps = shortcut(pts[first], ws, valid, step=step)
        try:
            return _resample(wps, monitor, checker, ws, horizon=horizon, dt=dt, step=step)
        except _NoTiming as exc:
            error = exc
    assert error is not None
    raise error


def _same_states(monitor: Monitor, letters: np.ndarray, arrive: np.ndarray,
                 depart: np.ndarray) -> Validator:
    """Shortcut test: along ``i -> j`` the monitor, leaving waypoint ``i`` in ``depart[i]`` and
    reading each new segment once, stays live and arrives at ``j`` in ``arrive[j]``."""
    def valid(i: int, j: int, seg_runs: np.ndarray) -> bool:
        if not np.array_equal(seg_runs[0], letters[i]):
            return False
        q = np.array([depart[i]])
        for row in seg_runs[1:]:
            q = monitor.step(q, row[None])
            if monitor.dead(q)[0]:
                return False
        return int(q[0]) == int(arrive[j])

    return valid


def _resample(wps: np.ndarray, monitor: Monitor, checker: Monitor, ws: Workspace, *,
              horizon: int, dt: float, step: float) -> tuple:
    """Resample the polyline ``wps`` to ``horizon`` samples that both monitors accept."""
    fine = sample_polyline(wps, step)  # (M, d)
    starts, run_vals = runs(ws.label(fine))
    lengths = np.diff(np.append(starts, len(fine)))  # (r,)
    if len(starts) > horizon:
        raise _NoTiming(f"the route crosses {len(starts)} label segments but the horizon has "
                        f"only {_steps(horizon)}; raise the horizon to at least {len(starts)}",
                        fatal=True)
    mult = timing(monitor, run_vals, lengths, horizon)
    if mult is None:
        raise _NoTiming(f"no timing of the route's {len(starts)} label segments in "
                        f"{_steps(horizon)} is accepted")
    idx = np.concatenate([s + np.minimum(((np.arange(m) + 0.5) * n / m).astype(np.int64), n - 1)
                          for s, n, m in zip(starts, lengths, mult)])  # (T,)
    idx[0], idx[-1] = 0, len(fine) - 1
    traj = Trajectory(fine[idx], dt=dt)
    trace = Trace.from_trajectory(traj, ws)
    for m in (monitor, checker):
        verdict = m.check(trace)
        if not verdict.ok:
            raise _NoTiming(f"the monitor rejected the resampled route: {verdict.reason}")
    states = _run_states(checker, trace.valuations)
    segments = tuple(tuple(a for a, v in zip(ws.aps, row) if v) for row in run_vals)
    return wps, states, traj, verdict, segments


def _run_states(monitor: Monitor, vals: np.ndarray) -> tuple[int, ...]:
    q = np.array([monitor.initial])
    out = []
    for row in vals:
        q = monitor.step(q, row[None])
        out.append(int(q[0]))
    return tuple(out)
