"""Plan time for kitchen tasks: ltlkit's product search against networkx on the same product.

There is no planning baseline in ../shared/baselines, so the baseline is written here and
labelled as such: what a user would write with networkx, searching **the same product graph**
as ltlkit (product states ``(q, c)``; the monitor reads a letter per label segment; wait moves
that read the current letter again at ``WAIT_COST``; king moves of length 1 or sqrt 2 with no
diagonal cutting the corner of a third label class; goal: the verdict were the trace to end
there is satisfied). The baseline explores the product from the start in Python (a
``networkx.DiGraph`` with one ``add_edge`` per product edge, the monitor tabulated per (state,
label class) on demand) and runs ``networkx.single_source_dijkstra``. Both sides start from the
same compiled Monitor and include the grid labelling (its cache cleared) and the product
construction; the assertion that both plans have the same cost (to 1e-9) is part of the run.

The jobs are the ``benchmark`` ones of :data:`ltlkit.synthesis.plan_jobs.KITCHEN_PLAN_JOBS`
(the planner's tests plan all of them).

Columns: cold = first plan() of a formula (Spot translation, grid labelling, search, resampling,
monitor check); warm = median of repeated plan() calls (caches hot); build = ltlkit's
``Product.build`` with the grid labelling cache cleared; search = ltlkit's product search;
nx = the networkx baseline, labelling + product construction + Dijkstra; ratio = nx / (build +
search), set-up included on both sides; ratio(s) = nx's Dijkstra alone / ltlkit's search alone
(steady state: both products built). Last line: JSON.

    python benchmarks/plan.py [--repeat 5]
"""
from __future__ import annotations

import argparse
import json
import math
import os
import statistics
import time
from collections import deque

import networkx as nx
import numpy as np

from ltlkit import monitor as monitor_module
from ltlkit.monitor import Monitor
from ltlkit.synthesis import discretize, planner
from ltlkit.synthesis.plan_jobs import KITCHEN_START, benchmark_jobs
from ltlkit.synthesis.product import WAIT_COST, Product, allowed_moves, labelled_with_start
from ltlkit.workspace import Workspace

TASKS = [(t.formula, t.semantics) for t in benchmark_jobs()]  # the shared catalogue
START = np.array(KITCHEN_START)
RESOLUTION = 0.02


def nx_product(monitor: Monitor, ws: Workspace) -> tuple[nx.DiGraph, tuple[int, int], set]:
    """BASELINE: the product graph as a networkx DiGraph, explored from the start in Python:
    ``(graph, start node, goal nodes)``; nodes are ``(q, c)``."""
    discretize._LABELLED.clear()
    grid, classes, cell_class, c0, k0 = labelled_with_start(ws, RESOLUTION, START)
    moves = grid.neighbours()                     # (D, N), row 0: wait
    ok = allowed_moves(grid, cell_class)          # (D, N)
    costs = grid.move_lengths().tolist()
    costs[0] = WAIT_COST
    step: dict[tuple[int, int], int] = {}
    verdict: dict[tuple[int, int], bool] = {}

    def delta(q: int, k: int) -> int:
        if (q, k) not in step:
            step[q, k] = int(monitor.step(np.array([q]), classes[k][None])[0])
        return step[q, k]

    def goal(q: int, k: int) -> bool:
        if (q, k) not in verdict:
            verdict[q, k] = bool(monitor.verdict_at_end(np.array([q]), classes[k][None])[0] == 1)
        return verdict[q, k]

    dead = monitor.dead(np.arange(monitor.n_states)).tolist()
    cls = cell_class.tolist()
    move_rows = [(d, moves[d].tolist(), ok[d].tolist(), costs[d]) for d in range(len(moves))]
    start = (delta(monitor.initial, k0), c0)
    graph = nx.DiGraph()
    graph.add_node(start)
    goals = set()
    todo = deque([start])
    while todo:
        q, c = node = todo.popleft()
        if goal(q, cls[c]):
            goals.add(node)
        for d, to, allowed, cost in move_rows:
            c2 = to[c]
            if c2 < 0 or not allowed[c]:
                continue
            q2 = q if d and cls[c2] == cls[c] else delta(q, cls[c2])
            if dead[q2]:
                continue
            nxt = (q2, c2)
            if nxt not in graph:
                todo.append(nxt)
            graph.add_edge(node, nxt, weight=cost)
    return graph, start, goals


def nx_plan_cost(graph: nx.DiGraph, start: tuple[int, int], goals: set) -> float:
    """BASELINE: least cost of a run from ``start`` to a goal (networkx Dijkstra)."""
    if start in goals:
        return 0.0
    dist = nx.single_source_dijkstra_path_length(graph, start, weight="weight")
    return min((dist[g] for g in goals if g in dist), default=math.inf)


def ltlkit_cost(product: Product, path: np.ndarray | None) -> float:
    """The cost of ltlkit's run: move lengths, waits at ``WAIT_COST``."""
    if path is None:
        return math.inf
    N = product.grid.n_cells
    moves = product.grid.neighbours()
    costs = product.grid.move_lengths()
    costs[0] = WAIT_COST
    total = 0.0
    for a, b in zip(path[:-1] % N, path[1:] % N, strict=True):
        total += float(costs[np.flatnonzero(moves[:, a] == b)[0]]) if a != b else WAIT_COST
    return total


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


def run(repeat: int = 5) -> dict:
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
        ours = ltlkit_cost(product, product.search())
        t = time.perf_counter()
        graph, start, goals = nx_product(mon, ws)
        theirs = nx_plan_cost(graph, start, goals)
        nx_total = time.perf_counter() - t
        nx_search = _time(lambda g=graph, s0=start, gs=goals: nx_plan_cost(g, s0, gs), 1)
        assert abs(ours - theirs) <= 1e-9 * max(1.0, ours), (formula, ours, theirs)
        rows.append({"task": formula, "semantics": semantics, "cold_ms": cold * 1e3,
                     "warm_ms": warm * 1e3, "build_ms": build * 1e3,
                     "search_ms": search * 1e3, "nx_ms": nx_total * 1e3,
                     "nx_search_ms": nx_search * 1e3, "cost": ours,
                     "product_edges": graph.number_of_edges(),
                     "states": mon.n_states, "waypoints": len(result.waypoints)})
    print(f"{'task':44s} {'sem':6s} {'Q':>3s} {'cold':>7s} {'warm':>7s} {'build':>7s} "
          f"{'search':>8s} {'nx*':>8s} {'ratio':>6s} {'ratio(s)':>8s} {'cost':>7s}")
    for r in rows:
        ratio = r["nx_ms"] / (r["build_ms"] + r["search_ms"])
        ratio_s = r["nx_search_ms"] / r["search_ms"]
        print(f"{r['task'][:44]:44s} {r['semantics']:6s} {r['states']:3d} {r['cold_ms']:5.0f}ms "
              f"{r['warm_ms']:5.0f}ms {r['build_ms']:5.1f}ms {r['search_ms']:6.1f}ms "
              f"{r['nx_ms']:6.0f}ms {ratio:5.1f}x {ratio_s:7.1f}x {r['cost']:7.2f}")
    print("* nx = networkx baseline written in this script over the same product graph "
          "(labelling + product construction + Dijkstra); plans of equal cost asserted; ms are "
          f"wall-clock; load average {os.getloadavg()[0]:.2f}")
    summary = {
        "benchmark": "plan", "grid": "kitchen 50x50 (resolution 0.02)", "tasks": len(rows),
        "warm_ms_median": statistics.median(r["warm_ms"] for r in rows),
        "warm_ms_max": max(r["warm_ms"] for r in rows),
        "cold_ms_max": max(r["cold_ms"] for r in rows),
        "build_ms_median": statistics.median(r["build_ms"] for r in rows),
        "search_ms_median": statistics.median(r["search_ms"] for r in rows),
        "nx_ms_median": statistics.median(r["nx_ms"] for r in rows),
        "ratio_median": statistics.median(r["nx_ms"] / (r["build_ms"] + r["search_ms"])
                                          for r in rows),
        "ratio_min": min(r["nx_ms"] / (r["build_ms"] + r["search_ms"]) for r in rows),
        "ratio_search_median": statistics.median(r["nx_search_ms"] / r["search_ms"]
                                                 for r in rows),
        "equal_costs": True, "load": os.getloadavg()[0],
    }
    return summary


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=5)
    print(json.dumps(run(parser.parse_args().repeat)))
