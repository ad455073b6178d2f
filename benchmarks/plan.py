"""Plan time for kitchen tasks: ltlkit's planner against a naive product BFS.

There is no planning baseline in ../shared/baselines, so the baseline is written here and
labelled as such: a Python deque over (automaton state, cell) pairs that calls ``Monitor.step``
once per edge on the cell's valuation (no label-class tabulation, no numpy frontiers). It is
NOT the same search problem as ltlkit's: the naive BFS steps the monitor on every cell it
enters, has no wait moves, lets diagonal moves cut the corner of a third region and counts
every move as 1, while ltlkit's product reads one letter per label segment, has wait
(stutter) moves, forbids corner-cutting diagonals and runs Dijkstra on move lengths (1,
sqrt 2, waits 0.25). Both search the same 0.02 grid of the kitchen with the same (already
compiled) Monitor, but the ratio compares two different products; a like-for-like baseline
is still to come.

The jobs are the ``benchmark`` ones of :data:`ltlkit.synthesis.plan_jobs.KITCHEN_PLAN_JOBS`
(the planner's tests plan all of them).

Columns: cold = first plan() of a formula (Spot translation, grid labelling, search, resampling,
monitor check); warm = median of repeated plan() calls (caches hot); build = ltlkit's set-up of
the search, ``Product.build`` with the grid labelling cache cleared (labelling, label classes,
tabulating the monitor); search = ltlkit's product search alone; naive = the baseline search
(it labels its own grid inside the timed call); ratio = naive / search; ratio+b = naive /
(build + search), the ratio with ltlkit's set-up included. Last line: JSON.
"""
from __future__ import annotations

import json
import statistics
import sys
import time
from collections import deque

import numpy as np

from ltlkit import monitor as monitor_module
from ltlkit.monitor import Monitor
from ltlkit.synthesis import discretize, planner
from ltlkit.synthesis.plan_jobs import KITCHEN_START, benchmark_jobs
from ltlkit.synthesis.product import Product
from ltlkit.workspace import Workspace

TASKS = [(t.formula, t.semantics) for t in benchmark_jobs()]  # the shared catalogue
START = np.array(KITCHEN_START)
RESOLUTION = 0.02


def naive_search(monitor: Monitor, ws: Workspace, resolution: float,
                 start: np.ndarray) -> int | None:
    """BASELINE: plain product BFS, one Monitor.step call per edge; returns the run length."""
    grid = discretize.Grid.over(ws, resolution)
    vals = ws.label(grid.centres())  # (N, n_ap)
    nbr = grid.neighbours()[1:]  # (8, N) king moves
    c0 = int(grid.cell_of(start[None])[0])
    q0 = int(monitor.step(np.array([monitor.initial]), ws.label(start[None]))[0])
    dist = {(q0, c0): 0}
    todo = deque([(q0, c0)])
    while todo:
        q, c = todo.popleft()
        if monitor.verdict_at_end(np.array([q]), vals[c][None])[0] == 1:
            return dist[(q, c)]
        for c2 in nbr[:, c]:
            if c2 < 0:
                continue
            q2 = int(monitor.step(np.array([q]), vals[c2][None])[0])
            if (q2, int(c2)) not in dist and not monitor.dead(np.array([q2]))[0]:
                dist[(q2, int(c2))] = dist[(q, c)] + 1
                todo.append((q2, int(c2)))
    return None


def _clear_caches() -> None:
    monitor_module._compile.cache_clear()
    discretize._LABELLED.clear()


def _build(monitor: Monitor, ws: Workspace) -> Product:
    """ltlkit's set-up of the search, grid labelling included (its cache cleared first)."""
    discretize._LABELLED.clear()
    return Product.build(monitor, ws, RESOLUTION, START)


def _time(fn, repeat: int) -> float:
    times = []
    for _ in range(repeat):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return statistics.median(times)


def run(repeat: int = 5, naive: bool = True) -> dict:
    """Time every task; returns the summary dict (also printed as the last line)."""
    ws = Workspace.kitchen()
    rows = []
    for formula, semantics in TASKS:
        _clear_caches()
        t = time.perf_counter()
        result = planner.plan(formula, ws, START, semantics=semantics, resolution=RESOLUTION)
        cold = time.perf_counter() - t
        assert result.verdict is not None and result.verdict.ok
        warm = _time(lambda f=formula, s=semantics: planner.plan(f, ws, START, semantics=s),
                     repeat)
        mon = Monitor(formula, semantics, aps=ws.aps)
        build = _time(lambda m=mon: _build(m, ws), repeat)
        product = Product.build(mon, ws, RESOLUTION, START)
        search = _time(product.search, repeat)
        base = _time(lambda m=mon: naive_search(m, ws, RESOLUTION, START), 1) if naive else None
        rows.append({"task": formula, "semantics": semantics, "cold_ms": cold * 1e3,
                     "warm_ms": warm * 1e3, "build_ms": build * 1e3,
                     "search_ms": search * 1e3,
                     "naive_ms": None if base is None else base * 1e3,
                     "states": mon.n_states, "waypoints": len(result.waypoints)})
    print(f"{'task':48s} {'sem':6s} {'Q':>3s} {'cold':>7s} {'warm':>7s} {'build':>7s} "
          f"{'search':>8s} {'naive*':>8s} {'ratio':>6s} {'ratio+b':>7s}")
    for r in rows:
        ratio = "" if r["naive_ms"] is None else f"{r['naive_ms'] / r['search_ms']:5.0f}x"
        ratio_b = "" if r["naive_ms"] is None else \
            f"{r['naive_ms'] / (r['build_ms'] + r['search_ms']):6.0f}x"
        naive_txt = "" if r["naive_ms"] is None else f"{r['naive_ms']:6.0f}ms"
        print(f"{r['task'][:48]:48s} {r['semantics']:6s} {r['states']:3d} {r['cold_ms']:5.0f}ms "
              f"{r['warm_ms']:5.0f}ms {r['build_ms']:5.1f}ms {r['search_ms']:6.1f}ms "
              f"{naive_txt:>8s} {ratio:>6s} {ratio_b:>7s}")
    print("* naive = baseline written in this script (plain product BFS, one Monitor.step per "
          "edge) over a different product (a letter per cell, no waits, corner cutting, unit "
          "costs): not a like-for-like comparison; ms are wall-clock on this machine")
    summary = {
        "benchmark": "plan", "grid": "kitchen 50x50 (resolution 0.02)", "tasks": len(rows),
        "warm_ms_median": statistics.median(r["warm_ms"] for r in rows),
        "warm_ms_max": max(r["warm_ms"] for r in rows),
        "cold_ms_max": max(r["cold_ms"] for r in rows),
        "build_ms_median": statistics.median(r["build_ms"] for r in rows),
        "search_ms_median": statistics.median(r["search_ms"] for r in rows),
    }
    if naive:
        summary["naive_ms_median"] = statistics.median(r["naive_ms"] for r in rows)
        summary["ratio_median"] = statistics.median(r["naive_ms"] / r["search_ms"] for r in rows)
        summary["ratio_incl_build_median"] = statistics.median(
            r["naive_ms"] / (r["build_ms"] + r["search_ms"]) for r in rows)
    return summary


if __name__ == "__main__":
    print(json.dumps(run(naive="--no-naive" not in sys.argv[1:])))
