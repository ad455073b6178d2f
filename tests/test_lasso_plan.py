"""Prefix–suffix (lasso) planning: the Büchi product, its optimal lasso, real cycles.

The optimality test builds the product of tiny grids with the formula's Büchi automaton again,
cell by cell in plain Python (an implementation independent of synthesis/lasso_product.py's
numpy expansion), and compares the search's cost with Floyd–Warshall over that explicit graph.
"""
from __future__ import annotations

import itertools
import json
import math

import numpy as np
import pytest

from ltlkit._spot.buchi import buchi_tables
from ltlkit.errors import ConfigError, InfeasibleError
from ltlkit.monitor import Monitor, check
from ltlkit.region import Region
from ltlkit.synthesis.discretize import Grid
from ltlkit.synthesis.lasso_product import LassoProduct
from ltlkit.synthesis.planner import plan
from ltlkit.synthesis.product import WAIT_COST
from ltlkit.trajectory import Trace, Trajectory
from ltlkit.workspace import Workspace

KITCHEN = Workspace.kitchen()
HAND = (0.1, 0.1)
PATROL = "G F sink & G F stove & G !knife"

# -- the Büchi tables ------------------------------------------------------------------------


@pytest.mark.parametrize("acceptance", ["transition", "state"])
def test_buchi_tables_match_spot(acceptance: str) -> None:
    import spot
    from spot import buddy

    f = "G F a & G (b -> X !b) & F G !c"
    tables = buchi_tables(f, acceptance)  # type: ignore[arg-type]
    options = ("buchi", "small") + (("sbacc",) if acceptance == "state" else ())
    aut = spot.translate(f, *options)
    assert tables.n_states == aut.num_states() and tables.initial == aut.get_init_state_number()
    letters = np.array(list(itertools.product((False, True), repeat=len(tables.aps))))
    reads = tables.edges_on(letters)  # (M, 2^n)
    bdd_dict = aut.get_dict()
    for m, e in enumerate(aut.edges()):
        assert (tables.edge_src[m], tables.edge_dst[m]) == (e.src, e.dst)
        assert tables.edge_acc[m] == bool(list(e.acc.sets()))
        for u, letter in enumerate(letters):
            cube = spot.formula_to_bdd(spot.formula(" & ".join(
                a if v else f"!{a}" for a, v in zip(tables.aps, letter, strict=True))),
                bdd_dict, aut)
            assert reads[m, u] == ((cube & e.cond) != buddy.bddfalse)
    if acceptance == "state":  # every edge out of an accepting state is marked, no other
        for s in range(aut.num_states()):
            marks = tables.edge_acc[tables.edge_src == s]
            assert marks.all() == aut.state_is_accepting(s) and marks.any() == marks.all()


def test_buchi_tables_reject_a_bad_acceptance() -> None:
    with pytest.raises(ConfigError, match="acceptance must be"):
        buchi_tables("G F a", "rabin")  # type: ignore[arg-type]


# -- optimality against an explicit product ---------------------------------------------------

FORMULAS = ("G F a", "G F a & G F b", "G F a & G !b", "F G a", "G F a & F G !b",
            "G (a -> F b) & G F a", "G F a & G F b & G !c", "F a & G F b", "G F (a | b) & G !c",
            "(a U b) & G F c", "F G (a | b)", "G F a & G F b & G F c", "G (b -> X !b) & G F b",
            "G F a & X X G !c", "F (a & X b) & G F c")


def _explicit_optimum(ws: Workspace, f: str, acceptance: str, res: float, start: np.ndarray,
                      w: float) -> float:
    """min over accepting edges u -> v of d(s, u) + w (c(e) + d(v, u)) by Floyd–Warshall on
    the product built cell by cell (silent moves inside a label class, letters on waits and
    class changes, no diagonal cutting a third label's corner)."""
    buchi = buchi_tables(f, acceptance)  # type: ignore[arg-type]
    grid = Grid.over(ws, res)
    n = grid.shape
    lab = ws.label(grid.centres())  # (N, n_ap)
    s_cell = int(grid.cell_of(start[None])[0])
    lab[s_cell] = ws.label(start[None])[0]
    cols = [ws.aps.index(a) for a in buchi.aps]
    reads = buchi.edges_on(lab[:, cols])  # (M, N) edge m reads cell c's valuation
    key = [tuple(row) for row in lab]
    Q, N = buchi.n_states, grid.n_cells
    V = Q * N
    dist = np.full((V, V), np.inf)
    acc_edges: list[tuple[int, int, float]] = []
    side = grid.cell_size
    for c in range(N):
        i, j = divmod(c, n[1])
        for di, dj in itertools.product((-1, 0, 1), repeat=2):
            a, b = i + di, j + dj
            if not (0 <= a < n[0] and 0 <= b < n[1]):
                continue
            t = a * n[1] + b
            if di and dj and not all(key[x] in (key[c], key[t])
                                     for x in (i * n[1] + b, a * n[1] + j)):
                continue  # the diagonal would cut the corner of a third label
            cost = (WAIT_COST * float(side.min()) if c == t
                    else math.hypot(di * side[0], dj * side[1]))
            if c != t and key[c] == key[t]:
                for q in range(Q):
                    dist[q * N + c, q * N + t] = min(dist[q * N + c, q * N + t], cost)
                continue
            for m in range(len(buchi.edge_src)):
                if reads[m, t]:
                    u, v = buchi.edge_src[m] * N + c, buchi.edge_dst[m] * N + t
                    dist[u, v] = min(dist[u, v], cost)
                    if buchi.edge_acc[m]:
                        acc_edges.append((u, v, cost))
    edge = dist.copy()
    np.fill_diagonal(dist, np.minimum(np.diag(dist), 0.0))
    for k in range(V):
        dist = np.minimum(dist, dist[:, k:k + 1] + dist[k:k + 1, :])
    starts = [buchi.edge_dst[m] * N + s_cell for m in range(len(buchi.edge_src))
              if buchi.edge_src[m] == buchi.initial and reads[m, s_cell]]
    if not starts:
        return math.inf
    d_s = dist[starts].min(axis=0)  # (V,)
    best = math.inf
    for u, v, cost in acc_edges:
        back = 0.0 if v == u else dist[v, u]
        assert edge[u, v] <= cost
        best = min(best, d_s[u] + w * (cost + back))
    return best


def _tiny_world(rng: np.random.Generator) -> Workspace:
    regions = []
    for name in ("a", "b", "c"):
        lo = rng.integers(0, 16, size=2) / 20
        hi = np.minimum(lo + rng.integers(3, 10, size=2) / 20, 1.0)
        regions.append(Region.box(name, tuple(lo), tuple(hi)))
    return Workspace(regions, bounds=((0.0, 0.0), (1.0, 1.0)), name="tiny")


def test_lasso_cost_equals_explicit_optimum_on_random_grids() -> None:
    rng = np.random.default_rng(16)
    compared = feasible = cycles = 0
    for trial in range(240):
        ws = _tiny_world(rng)
        f = FORMULAS[trial % len(FORMULAS)]
        acceptance = ("transition", "state")[trial % 2]
        res = (0.25, 0.2, 1 / 3)[trial % 3]
        w = float(rng.choice([0.5, 1.0, 3.0, 10.0]))
        start = rng.uniform(0.01, 0.99, size=2)
        product = LassoProduct.build(buchi_tables(f, acceptance), ws, res, start)  # type: ignore[arg-type]
        run = product.search(w)
        want = _explicit_optimum(ws, f, acceptance, res, start, w)
        compared += 1
        if run is None:
            assert want == math.inf, (trial, f, want)
            continue
        feasible += 1
        cycles += len(set((run.cycle % product.grid.n_cells).tolist())) > 1
        assert run.cost == pytest.approx(want, rel=1e-9, abs=1e-12), (trial, f)
        _assert_is_an_accepting_lasso(product, run)
    assert compared >= 200 and feasible >= 150 and cycles >= 40  # 174 and 52 with this seed


def _assert_is_an_accepting_lasso(product: LassoProduct, run) -> None:
    """The run's ids follow product edges, the cycle closes and its first edge accepts."""
    edges = {(int(s), int(d)): (float(c), bool(a)) for s, d, c, a in
             zip(product.src, product.dst, product.cost, product.acc, strict=True)}
    assert run.prefix[0] in set(product.starts.tolist()) and run.prefix[-1] == run.cycle[0]
    assert run.cycle[0] == run.cycle[-1] and edges[(run.cycle[0], run.cycle[1])][1]
    for path, want in ((run.prefix, run.prefix_cost), (run.cycle, run.suffix_cost)):
        cost = sum(edges[(int(a), int(b))][0] for a, b in itertools.pairwise(path))
        assert cost == pytest.approx(want, rel=1e-9, abs=1e-12)


def test_plan_reports_the_product_optimum() -> None:
    rng = np.random.default_rng(3)
    planned = 0
    for trial in range(12):
        ws = _tiny_world(rng)
        f = FORMULAS[trial % 12]
        start = rng.uniform(0.01, 0.99, size=2)
        want = _explicit_optimum(ws, f, "transition", 0.25, start, 10.0)
        try:
            p = plan(f, ws, start, semantics="lasso", resolution=0.25, max_refinements=0,
                     horizon=30)
        except InfeasibleError:
            assert want == math.inf, (trial, f)
            continue
        planned += 1
        assert p.cost == pytest.approx(want, rel=1e-9) and p.trajectory.loop is not None
        assert check(f, p.trajectory, ws, semantics="lasso").ok
    assert planned >= 6


# -- patrols in the kitchen -------------------------------------------------------------------

def test_patrol_is_planned_as_a_real_cycle_and_verified() -> None:
    grid_vals = KITCHEN.label(Grid.over(KITCHEN, 0.01).centres())
    both = grid_vals[:, KITCHEN.aps.index("sink")] & grid_vals[:, KITCHEN.aps.index("stove")]
    assert not both.any()  # so the stay-at-the-end reading can never satisfy the patrol
    p = plan(PATROL, KITCHEN, HAND, semantics="lasso")
    traj = p.trajectory
    assert traj.T == 50 and traj.loop is not None and 0 < traj.loop < traj.T - 1
    assert p.verdict is not None and p.verdict.ok and not p.stays_satisfied
    trace = Trace.from_trajectory(traj, KITCHEN)
    assert Monitor(PATROL, "lasso", aps=KITCHEN.aps).check(trace).ok  # an independent check
    assert not check(PATROL, traj.with_loop(None), KITCHEN, semantics="lasso").ok
    lap = KITCHEN.label(traj.cycle)
    for name in ("sink", "stove"):
        assert lap[:, KITCHEN.aps.index(name)].any()
    assert not KITCHEN.label(traj.points)[:, KITCHEN.aps.index("knife")].any()
    seam = np.linalg.norm(traj.points[-1] - traj.points[traj.loop])
    assert seam <= 2 * np.linalg.norm(np.diff(traj.points, axis=0), axis=1).max() + 1e-12
    cycle_names = {a for seg in p.segments[p.loop_segment:] for a in seg}
    assert {"sink", "stove"} <= cycle_names
    assert p.cost == pytest.approx(p.prefix_cost + 10.0 * p.suffix_cost)


@pytest.mark.parametrize("formula", ["G F bowl", "F G shelf", "F lid & G !stove"])
def test_a_cycle_in_one_cell_is_the_stay_at_the_end_plan(formula: str) -> None:
    p = plan(formula, KITCHEN, HAND, semantics="lasso")
    traj = p.trajectory
    assert traj.loop == traj.T - 1 and p.stays_satisfied
    assert check(formula, traj.with_loop(None), KITCHEN, semantics="lasso").ok
    assert p.segments[p.loop_segment] == p.segments[-1]


def test_state_based_acceptance_and_the_suffix_weight() -> None:
    f = "G F sink & G F bowl"
    light = plan(f, KITCHEN, HAND, semantics="lasso", suffix_weight=0.5)
    heavy = plan(f, KITCHEN, HAND, semantics="lasso", suffix_weight=20.0)
    state = plan(f, KITCHEN, HAND, semantics="lasso", acceptance="state")
    for p in (light, heavy, state):
        assert p.trajectory.loop is not None and check(f, p.trajectory, KITCHEN, "lasso").ok
    assert heavy.suffix_cost <= light.suffix_cost + 1e-12  # a heavier lap is never longer
    assert heavy.prefix_cost >= light.prefix_cost - 1e-12
    doc = state.to_dict()
    assert doc["loop"] == state.trajectory.loop and doc["suffix_weight"] == 10.0
    assert doc["cost"] == pytest.approx(state.cost)


# -- infeasible cycles ------------------------------------------------------------------------

SPLIT = Workspace((Region.box("a", (0.05, 0.4), (0.2, 0.6)),
                   Region.box("b", (0.8, 0.4), (0.95, 0.6)),
                   Region.box("wall", (0.45, 0.0), (0.55, 1.0))),
                  bounds=((0.0, 0.0), (1.0, 1.0)), name="split")


@pytest.mark.parametrize("ws, formula, message", [
    (KITCHEN, "G F sink & F G stove", "every accepting cycle of its Büchi automaton reads "
                                      "`sink & stove`, which no cell satisfies"),
    (KITCHEN, "G F sink & G !counter", "every cell of `sink` also lies in `counter`"),
    (SPLIT, "G F a & G F b & F G !wall", "every accepting cycle must visit `a` and `b` and "
                                         "stay out of `wall`"),
    (SPLIT, "F b & G F a & G (b -> G !wall)", "every accepting cycle must visit `a` and stay "
                                              "out of `wall`"),
    (SPLIT, "G F a & G F b & G !wall", "every route from the start to `b` enters `wall`"),
])
def test_infeasible_cycles_raise_with_a_reason(ws: Workspace, formula: str, message: str) -> None:
    with pytest.raises(InfeasibleError, match="under lasso semantics") as info:
        plan(formula, ws, HAND, semantics="lasso", resolution=0.05, max_refinements=1)
    assert any(message in r for r in info.value.reasons), info.value.reasons


@pytest.mark.parametrize("kwargs, message", [
    ({"suffix_weight": 0.0}, "suffix_weight must be a positive number"),
    ({"suffix_weight": -1.0}, "suffix_weight must be a positive number"),
    ({"suffix_weight": float("nan")}, "suffix_weight must be a positive number"),
    ({"suffix_weight": True}, "suffix_weight must be a positive number"),
    ({"acceptance": "rabin"}, "acceptance must be 'transition' or 'state'"),
])
def test_bad_lasso_options(kwargs: dict, message: str) -> None:
    with pytest.raises(ConfigError, match=message):
        plan("G F bowl", KITCHEN, HAND, semantics="lasso", **kwargs)


# -- the CLI ------------------------------------------------------------------------------------

def test_cli_plans_a_patrol_with_its_loop_and_plot(tmp_path, capsys) -> None:
    from ltlkit.cli import main

    out, png = tmp_path / "patrol.csv", tmp_path / "patrol.png"
    assert main(["plan", PATROL, "--start", "0.1,0.1", "--semantics", "lasso",
                 "--out", str(out), "--plot", str(png)]) == 0
    text = capsys.readouterr().out
    assert "cycle" in text and "loop at step" in text and "wrote" in text
    assert png.stat().st_size > 10_000
    traj = Trajectory.load(out)
    assert traj.loop is not None and 0 < traj.loop < traj.T - 1
    assert check(PATROL, traj, KITCHEN, semantics="lasso").ok
    assert main(["check", PATROL, str(out), "--semantics", "lasso"]) == 0
    capsys.readouterr()
    assert main(["plan", PATROL, "--start", "0.1,0.1", "--semantics", "lasso", "--json",
                 "--suffix-weight", "2", "--acceptance", "state"]) == 0
    doc = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert doc["feasible"] and isinstance(doc["loop"], int)
    assert doc["suffix_weight"] == 2.0 and doc["verdict"] == "satisfied"
    assert main(["plan", "G F sink & F G stove", "--start", "0.1,0.1", "--semantics",
                 "lasso"]) == 1
    assert "which no cell satisfies" in capsys.readouterr().out
