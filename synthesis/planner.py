"""Product-automaton planning: a trajectory that satisfies an LTL formula in a workspace.

``plan(formula, workspace, start)`` discretizes the workspace into grid cells, builds the
product of the grid (king moves plus waiting) with an automaton of the formula, searches it and
turns the run into a trajectory of ``horizon`` steps (shortcuts, resampling and timing:
:mod:`.realize`). The trajectory is checked by the Monitor before it is returned; on failure
the grid is refined.

Semantics: ``finite`` (LTLf) reads the trajectory as the whole behaviour, the last sample is the
last letter: a shortest run to an accepting state of the monitor's deterministic automaton
(:mod:`.product`). Under ``finite`` the planner first looks for a plan that also holds while the
robot stays where it stops, so weak-next obligations such as ``X F pot`` are met rather than
discharged by the end of the trace.

``lasso`` plans an infinite behaviour ``u · v^ω``: a prefix–suffix run on the product with the
formula's Büchi automaton (:mod:`.lasso_product`, as LOMAP and P_MAS_TG), minimizing the prefix
cost plus ``suffix_weight`` times the cost of one lap of the cycle. The plan's trajectory has
``loop=k``: ``points[k:]`` repeat forever, so ``G F sink & G F stove`` is a patrol between the
two. When the cheapest cycle stays in one cell the plan ends there (``loop = T - 1``, the robot
stays where it stopped), as the stay-at-the-end reading always did.
"""
from __future__ import annotations

import logging
import time
from dataclasses import dataclass, field
from typing import Literal

import numpy as np

from ltlkit._types import ACCEPTANCES, Acceptance
from ltlkit.errors import ConfigError, FormulaError, InfeasibleError
from ltlkit.formula import Formula
from ltlkit.monitor import Monitor, Verdict
from ltlkit.trajectory import Trajectory
from ltlkit.workspace import Workspace, validate_start

from .discretize import MAX_CELLS
from .explain import explain, explain_lasso, quote
from .lasso_product import LassoProduct, LassoRun
from .product import Product
from .realize import NoTiming, Realized, realize, realize_lasso

__all__ = ["Plan", "plan", "start_conflict", "validate_start"]

log = logging.getLogger(__name__)

PlanSemantics = Literal["finite", "lasso"]
_SEMANTICS = ("finite", "lasso")
_UNSAT = "the formula is unsatisfiable: no sequence of regions satisfies it"


@dataclass(frozen=True, eq=False)
class Plan:
    """A planned trajectory and the accepting automaton run behind it.

    Lasso plans (``semantics="lasso"``): ``trajectory.loop`` is set; ``waypoints`` run from
    the start to the cycle's anchor and once round the cycle back to it, ``segments`` likewise
    (the cycle's from ``loop_segment``), and ``cost`` is the objective the search minimized.
    """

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
    #: lasso plans: the product run's prefix cost d(s, u) and the cost of one lap of its
    #: cycle (workspace units; waiting costs WAIT_COST cell sides), the weight of the lap
    prefix_cost: float | None = None
    suffix_cost: float | None = None
    suffix_weight: float | None = None
    loop_segment: int | None = None  # lasso plans: index of the first segment of the cycle

    def __post_init__(self) -> None:
        wps = np.array(self.waypoints, dtype=float)
        if wps.ndim != 2 or wps.shape[0] < 1 or wps.shape[1] != self.trajectory.dim:
            raise ConfigError(f"Plan.waypoints must be (n, {self.trajectory.dim}), "
                              f"got shape {wps.shape}")
        if len(self.automaton_states) != self.trajectory.T:
            raise ConfigError("Plan.automaton_states must have one state per trajectory step")
        if self.semantics not in _SEMANTICS:
            raise ConfigError(f"Plan.semantics must be one of {_SEMANTICS}, got {self.semantics!r}")
        if self.semantics == "lasso" and self.trajectory.loop is None:
            raise ConfigError("Plan.trajectory of a lasso plan must have a loop")
        wps.setflags(write=False)
        object.__setattr__(self, "waypoints", wps)
        object.__setattr__(self, "automaton_states", tuple(int(q) for q in self.automaton_states))

    def __repr__(self) -> str:
        verdict = None if self.verdict is None else self.verdict.verdict
        loop = "" if self.trajectory.loop is None else f", loop={self.trajectory.loop}"
        return (f"Plan({str(self.formula)!r}, semantics={self.semantics!r}, "
                f"T={self.trajectory.T}{loop}, waypoints={len(self.waypoints)}, "
                f"verdict={verdict!r})")

    @property
    def cost(self) -> float | None:
        """Lasso plans: ``prefix_cost + suffix_weight * suffix_cost``, the objective the
        product search minimized; None for finite plans."""
        if self.prefix_cost is None or self.suffix_cost is None or self.suffix_weight is None:
            return None
        return self.prefix_cost + self.suffix_weight * self.suffix_cost

    def to_dict(self) -> dict:
        """A JSON-ready summary (no dense points)."""
        return {"formula": str(self.formula), "semantics": self.semantics,
                "verdict": None if self.verdict is None else self.verdict.verdict,
                "steps": self.trajectory.T, "dt": self.trajectory.dt,
                "waypoints": self.waypoints.tolist(),
                "segments": [list(s) for s in self.segments],
                "automaton_states": list(self.automaton_states),
                "resolution": self.resolution, "stays_satisfied": self.stays_satisfied,
                "loop": self.trajectory.loop, "loop_segment": self.loop_segment,
                "prefix_cost": self.prefix_cost, "suffix_cost": self.suffix_cost,
                "suffix_weight": self.suffix_weight, "cost": self.cost,
                "plan_time_s": round(self.plan_time, 6)}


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


def _fmt(x: np.ndarray) -> str:
    return "(" + ", ".join(f"{v:g}" for v in np.asarray(x).reshape(-1)) + ")"


def _check_options(semantics: str, resolution: float, horizon: int, dt: float,
                   suffix_weight: float, acceptance: str) -> None:
    if semantics not in _SEMANTICS:
        raise ConfigError(f"semantics must be one of {', '.join(_SEMANTICS)}, got {semantics!r}")
    if not (isinstance(resolution, (int, float)) and np.isfinite(resolution) and resolution > 0):
        raise ConfigError(f"resolution must be a positive number, got {resolution!r}")
    if isinstance(horizon, bool) or not isinstance(horizon, (int, np.integer)) or horizon < 1:
        raise ConfigError(f"horizon must be a positive integer, got {horizon!r}")
    if not (isinstance(dt, (int, float)) and np.isfinite(dt) and dt > 0):
        raise ConfigError(f"dt must be a positive number, got {dt!r}")
    if (isinstance(suffix_weight, bool) or not isinstance(suffix_weight, (int, float))
            or not np.isfinite(suffix_weight) or suffix_weight <= 0):
        raise ConfigError(f"suffix_weight must be a positive number, got {suffix_weight!r}")
    if acceptance not in ACCEPTANCES:
        raise ConfigError(f"acceptance must be 'transition' or 'state', got {acceptance!r}")


def plan(formula: Formula | str, workspace: Workspace | str, start: object, *,
         semantics: PlanSemantics = "finite", resolution: float = 0.02, horizon: int = 50,
         dt: float = 0.1, max_refinements: int = 2, prefer_staying: bool = True,
         suffix_weight: float = 10.0, acceptance: Acceptance = "transition") -> Plan:
    """Plan a trajectory of ``horizon`` steps from ``start`` that satisfies ``formula``.

    ``workspace`` is a Workspace, ``"kitchen"`` or a file. The grid has cells of side at most
    ``resolution``; when an accepting route cannot be resampled into a trajectory the Monitor
    accepts, the grid is refined (halved) up to ``max_refinements`` times.

    ``prefer_staying`` (finite semantics): first look for a plan that also satisfies the formula
    when the robot stays at its final point forever (the lasso reading), so that an obligation
    such as ``X F pot`` is met rather than discharged by the trace ending (``X`` is the weak
    next in LTLf); fall back to the plain finite reading. ``Plan.stays_satisfied`` says which.

    ``semantics="lasso"``: the trajectory has ``loop=k`` (``points[k:]`` repeat forever), from
    the prefix–suffix run minimizing ``prefix cost + suffix_weight * cycle cost`` on the product
    with the formula's Büchi automaton (``acceptance``: Spot's transition-based or state-based
    Büchi acceptance); see :mod:`.lasso_product`. The default weight 10 follows P_MAS_TG: the
    cycle is driven forever, the prefix once.

    Raises ConfigError for bad options or a bad start (not d finite numbers inside the bounds:
    :func:`~ltlkit.workspace.validate_start`, the check generate and the CLI share too),
    FormulaError for propositions the workspace does not define, and InfeasibleError (with
    workspace-terms ``reasons``) when no trajectory satisfies the formula.
    """
    t_start = time.perf_counter()
    f = Formula.coerce(formula)
    ws = Workspace.resolve(workspace)
    _check_options(semantics, resolution, horizon, dt, suffix_weight, acceptance)
    monitor, x0, head = _prepare(f, ws, start, semantics)
    if semantics == "lasso":
        res, done, run = _search_lasso(f, ws, x0, monitor, resolution, max_refinements, head,
                                       horizon=horizon, dt=dt, suffix_weight=suffix_weight,
                                       acceptance=acceptance)
        traj = done.trajectory
        return Plan(done.waypoints, done.states, traj, f, semantics, verdict=done.verdict,
                    segments=done.segments, resolution=res,
                    stays_satisfied=traj.loop == traj.T - 1,
                    plan_time=time.perf_counter() - t_start, prefix_cost=run.prefix_cost,
                    suffix_cost=run.suffix_cost, suffix_weight=run.suffix_weight,
                    loop_segment=done.loop_segment)
    found = None
    if prefer_staying:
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
    res, done = found
    return Plan(done.waypoints, done.states, done.trajectory, f, semantics,
                verdict=done.verdict, segments=done.segments, resolution=res,
                stays_satisfied=staying, plan_time=time.perf_counter() - t_start)


def _search(f: Formula, ws: Workspace, x0: np.ndarray, monitor: Monitor, checker: Monitor,
            resolution: float, max_refinements: int, head: str, *, horizon: int,
            dt: float) -> tuple[float, Realized]:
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
            reasons, refine = explain(product, ws.aps, f.aps, res)
            if refine and not last:
                res /= 2
                continue
            raise InfeasibleError(head, reasons + failures)
        try:
            return res, realize(product, monitor, checker, ws, x0, path, horizon=horizon,
                                dt=dt)
        except NoTiming as exc:
            failures.append(f"at resolution {res:g}: {exc}")
            if exc.fatal or last:
                break
            log.info("plan: %s; refining the grid", exc)
            res /= 2
    raise _unrealizable(head, horizon, failures)


def _search_lasso(f: Formula, ws: Workspace, x0: np.ndarray, monitor: Monitor,
                  resolution: float, max_refinements: int, head: str, *, horizon: int,
                  dt: float, suffix_weight: float,
                  acceptance: Acceptance) -> tuple[float, Realized, LassoRun]:
    """The optimal lasso on the Büchi product, realized and checked by ``monitor`` (lasso
    semantics, explicit loop), refining the grid."""
    from ltlkit._spot.buchi import buchi_tables  # Spot: `import ltlkit.synthesis` stays light

    buchi = buchi_tables(f.text, acceptance)
    failures: list[str] = []
    res = float(resolution)
    for attempt in range(max_refinements + 1):
        last = attempt == max_refinements or not _can_refine(ws, res)
        product = LassoProduct.build(buchi, ws, res, x0)
        run = product.search(suffix_weight)
        if run is None:
            reasons, refine = explain_lasso(product, buchi, Product.build(monitor, ws, res, x0),
                                            ws.aps, f.aps, res)
            if refine and not last:
                res /= 2
                continue
            raise InfeasibleError(head, reasons + failures)
        try:
            done = realize_lasso(product, run, monitor, ws, x0, res, horizon=horizon, dt=dt)
            log.info("plan: lasso of cost %.4g (prefix %.4g + %g x cycle %.4g), loop at step "
                     "%s of %d", run.cost, run.prefix_cost, suffix_weight, run.suffix_cost,
                     done.trajectory.loop, horizon)
            return res, done, run
        except NoTiming as exc:
            failures.append(f"at resolution {res:g}: {exc}")
            if exc.fatal or last:
                break
            log.info("plan: %s; refining the grid", exc)
            res /= 2
    raise _unrealizable(head, horizon, failures)


def _unrealizable(head: str, horizon: int, failures: list[str]) -> InfeasibleError:
    steps = f"{horizon} step" if horizon == 1 else f"{horizon} steps"
    return InfeasibleError(head + " (accepting routes exist, but none could be resampled into "
                           f"{steps} that the monitor accepts)", failures)


def _prepare(f: Formula, ws: Workspace, start: object,
             semantics: str) -> tuple[Monitor, np.ndarray, str]:
    """Validate the request: the Monitor, the start (d,) and the head of infeasibility errors."""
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
