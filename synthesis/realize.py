"""From a product run to a trajectory the Monitor accepts: shortcuts, resampling, timing.

A run's cell centres are shortcut by line of sight: first wherever the monitor, reading the
straight line's label segments, ends in the same state as along the route (so incidental
regions may change but the run stays accepting), else only where the label segments are
exactly the route's. The polyline is resampled to ``horizon`` steps: every label segment keeps
at least one sample, and the number of samples per segment (its *timing*) is chosen by a small
dynamic program over the automaton so that stuttering cannot break formulas that count steps
(``X``). Every trajectory is checked by the Monitor before it is returned.

A lasso run (:class:`~.lasso_product.LassoRun`) is realized as ``Trajectory(..., loop=k)``: the
prefix from the start to the cycle's anchor, then one lap of the cycle, which ends back at the
anchor so the step from the last point to ``points[k]`` is as short as the others. Both parts
keep exactly their label segments (strict shortcuts), so the word the trajectory spells is the
run's up to stuttering. A cycle that never leaves one cell is the stay-at-the-end plan of the
deterministic monitor (``loop = T - 1``), timed as before.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from ltlkit.trajectory import Trace, Trajectory

from .discretize import Validator, runs, same_runs_as, sample_polyline, shortcut
from .product import Product
from .timing import proportional, timing

if TYPE_CHECKING:  # pragma: no cover
    from ltlkit.monitor import Monitor, Verdict
    from ltlkit.workspace import Workspace

    from .lasso_product import LassoProduct, LassoRun

__all__ = ["NoTiming", "Realized", "realize", "realize_lasso", "run_states"]


class NoTiming(Exception):
    """A route whose resampling the monitor rejects (internal; the planner retries)."""

    def __init__(self, message: str, *, fatal: bool = False) -> None:
        self.fatal = fatal
        super().__init__(message)


@dataclass(frozen=True, eq=False)
class Realized:
    """A checked trajectory and what the plan reports about it."""

    waypoints: np.ndarray  # (n, d)
    states: tuple[int, ...]  # monitor state after each step, (T,)
    trajectory: Trajectory
    verdict: Verdict
    segments: tuple[tuple[str, ...], ...]  # true propositions of each label segment
    loop_segment: int | None = None  # the first segment of the cycle (lasso plans)


def _steps(n: int) -> str:
    return f"{n} step" if n == 1 else f"{n} steps"


def realize(product: Product, monitor: Monitor, checker: Monitor, ws: Workspace,
            x0: np.ndarray, path: np.ndarray, *, horizon: int, dt: float) -> Realized:
    """The checked trajectory of a product run, or NoTiming.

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
        except NoTiming as exc:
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
              horizon: int, dt: float, step: float) -> Realized:
    """Resample the polyline ``wps`` to ``horizon`` samples that both monitors accept."""
    fine = sample_polyline(wps, step)  # (M, d)
    starts, run_vals = runs(ws.label(fine))
    lengths = np.diff(np.append(starts, len(fine)))  # (r,)
    _fits(len(starts), horizon)
    mult = timing(monitor, run_vals, lengths, horizon)
    if mult is None:
        raise NoTiming(f"no timing of the route's {len(starts)} label segments in "
                       f"{_steps(horizon)} is accepted")
    idx = _pick(starts, lengths, mult)
    idx[0], idx[-1] = 0, len(fine) - 1
    traj = Trajectory(fine[idx], dt=dt)
    trace = Trace.from_trajectory(traj, ws)
    for m in (monitor, checker):
        verdict = m.check(trace)
        if not verdict.ok:
            raise NoTiming(f"the monitor rejected the resampled route: {verdict.reason}")
    return Realized(wps, run_states(checker, trace.valuations), traj, verdict,
                    _names(ws, run_vals))


def _fits(n_segments: int, horizon: int) -> None:
    if n_segments > horizon:
        raise NoTiming(f"the route crosses {n_segments} label segments but the horizon has "
                       f"only {_steps(horizon)}; raise the horizon to at least {n_segments}",
                       fatal=True)


def _pick(starts: np.ndarray, lengths: np.ndarray, mult: np.ndarray) -> np.ndarray:
    """Sample indices ``(sum mult,)``: ``mult[i]`` evenly spread points of run ``i``."""
    return np.concatenate([s + np.minimum(((np.arange(m) + 0.5) * n / m).astype(np.int64),
                                          n - 1)
                           for s, n, m in zip(starts, lengths, mult, strict=True)])


def _names(ws: Workspace, run_vals: np.ndarray) -> tuple[tuple[str, ...], ...]:
    return tuple(tuple(a for a, v in zip(ws.aps, row, strict=True) if v) for row in run_vals)


def run_states(monitor: Monitor, vals: np.ndarray) -> tuple[int, ...]:
    """The monitor's state after each of ``vals (T, n_ap)``, (T,)."""
    q = np.array([monitor.initial])
    out = []
    for row in vals:
        q = monitor.step(q, row[None])
        out.append(int(q[0]))
    return tuple(out)


# -- lasso runs ----------------------------------------------------------------------------

def realize_lasso(lp: LassoProduct, run: LassoRun, monitor: Monitor, ws: Workspace,
                  x0: np.ndarray, resolution: float, *, horizon: int, dt: float) -> Realized:
    """The checked ``Trajectory(..., loop=k)`` of a lasso run (``monitor``: lasso semantics),
    or NoTiming."""
    N = lp.grid.n_cells
    cells, lap = run.prefix % N, run.cycle % N  # (P,), (L+1,)
    if np.all(lap == lap[0]):  # the cycle stays in one cell: the stay-at-the-end plan
        dpa = Product.build(monitor, ws, resolution, x0)
        path = _monitor_path(dpa, cells)
        done = realize(dpa, monitor, monitor, ws, x0, path, horizon=horizon, dt=dt)
        traj = done.trajectory.with_loop(done.trajectory.T - 1)
        verdict = _accept(monitor, traj, ws)
        return Realized(done.waypoints, done.states, traj, verdict, done.segments,
                        len(done.segments) - 1)
    step = float(lp.grid.cell_size.min()) / 8
    head = _strict_polyline(lp, cells, x0, ws, step)  # (n, d), ends at the anchor
    loop_pts = lp.grid.centre_of(lap)
    loop_pts[0] = loop_pts[-1] = head[-1]
    tail = _strict_polyline(lp, lap, loop_pts[0], ws, step, points=loop_pts)
    fine_p = sample_polyline(head, step)  # (Mp, d), ends at the anchor
    fine_c = sample_polyline(tail, step)[1:]  # (Mc, d), one lap back to the anchor
    starts_p, vals_p = runs(ws.label(fine_p))
    starts_c, vals_c = runs(ws.label(fine_c))
    len_p = np.diff(np.append(starts_p, len(fine_p)))
    len_c = np.diff(np.append(starts_c, len(fine_c)))
    _fits(len(starts_p) + len(starts_c), horizon)
    mult = _lasso_timing(monitor, vals_p, vals_c, np.concatenate([len_p, len_c]), horizon)
    idx_p = _pick(starts_p, len_p, mult[:len(starts_p)])
    idx_c = _pick(starts_c, len_c, mult[len(starts_p):])
    idx_p[0], idx_p[-1], idx_c[-1] = 0, len(fine_p) - 1, len(fine_c) - 1
    points = np.concatenate([fine_p[idx_p], fine_c[idx_c]])  # (T, d)
    traj = Trajectory(points, dt=dt, loop=len(idx_p))
    verdict = _accept(monitor, traj, ws)
    states = run_states(monitor, Trace.from_trajectory(traj, ws).valuations)
    segments = _names(ws, vals_p) + _names(ws, vals_c)
    return Realized(np.concatenate([head, tail[1:]]), states, traj, verdict, segments,
                    len(starts_p))


def _lasso_timing(monitor: Monitor, vals_p: np.ndarray, vals_c: np.ndarray,
                  lengths: np.ndarray, T: int, *, tries: int = 256) -> np.ndarray:
    """Samples per label segment ``(r_p + r_c,)`` summing to ``T`` whose lasso (prefix
    segments ``vals_p``, cycle segments ``vals_c``) the monitor accepts, or NoTiming.

    The length-proportional timing first (any timing works when the formula cannot count
    steps); otherwise, checked in one batch, the timings that put every spare sample in one
    segment and random ones around the proportional timing, the accepted one closest to it.
    """
    r_p = len(vals_p)
    vals = np.concatenate([vals_p, vals_c])  # (r, n_ap)
    ideal = proportional(lengths, T)
    rng = np.random.default_rng(0)
    spare = T - len(vals)
    one = np.ones(len(vals), dtype=np.int64)
    cands = [ideal, *(one + spare * np.eye(len(vals), dtype=np.int64))]
    for _ in range(tries):
        cands.append(1 + rng.multinomial(spare, rng.dirichlet(ideal.astype(float))))
    mults = np.stack(cands)  # (B, r)
    words = np.stack([np.repeat(vals, m, axis=0) for m in mults])  # (B, T, n_ap)
    ok = monitor.check_batch(words, loops=mults[:, :r_p].sum(axis=1)).satisfied
    if not ok.any():
        raise NoTiming(f"no timing of the lasso's {r_p} + {len(vals_c)} label segments in "
                       f"{_steps(T)} that was tried is accepted")
    return mults[int(np.argmin(np.where(ok, np.abs(mults - ideal).sum(axis=1), np.inf)))]


def _accept(monitor: Monitor, traj: Trajectory, ws: Workspace) -> Verdict:
    """The Monitor's verdict on the lasso ``traj``; NoTiming unless it is satisfied."""
    verdict = monitor.check(Trace.from_trajectory(traj, ws))
    if not verdict.ok:
        raise NoTiming(f"the monitor rejected the resampled lasso: {verdict.reason}")
    return verdict


def _strict_polyline(lp: LassoProduct, cells: np.ndarray, x0: np.ndarray, ws: Workspace,
                     step: float, points: np.ndarray | None = None) -> np.ndarray:
    """Waypoints ``(n, d)`` of the cells ``cells (L,)`` (waits dropped, the first point
    ``x0``, or ``points`` when given), shortcut only where the label segments stay the
    same."""
    pts = lp.grid.centre_of(cells) if points is None else points.copy()  # (L, d)
    pts[0] = x0
    first = np.flatnonzero(np.concatenate([[True], cells[1:] != cells[:-1]]))
    if first[-1] != len(cells) - 1 and points is not None:
        first = np.append(first, len(cells) - 1)  # a lap keeps its closing point
    letters = lp.classes[lp.cell_class[cells[first]]]  # (n, n_ap)
    return shortcut(pts[first], ws, same_runs_as(letters), step=step)


def _monitor_path(dpa: Product, cells: np.ndarray) -> np.ndarray:
    """Product ids of the deterministic ``dpa`` along the cells ``cells (L,)`` of a run of the
    same move model (silent within a label class, a letter on waits and class changes)."""
    N = dpa.grid.n_cells
    k = dpa.cell_class[cells]  # (L,)
    q = dpa.start_state
    out = [q * N + int(cells[0])]
    for i in range(1, len(cells)):
        if cells[i] == cells[i - 1] or k[i] != k[i - 1]:
            q = int(dpa.delta[q, k[i]])
        out.append(q * N + int(cells[i]))
    return np.array(out, dtype=np.int64)
