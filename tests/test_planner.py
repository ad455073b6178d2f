"""Tests for the product-automaton planner (synthesis/planner.py, product.py, discretize.py)."""
from __future__ import annotations

import importlib.util
import json
import warnings

import numpy as np
import pytest

from ltlkit.errors import ConfigError, FormulaError, InfeasibleError
from ltlkit.formula import LtlWarning
from ltlkit.monitor import Monitor, check
from ltlkit.region import Region
from ltlkit.synthesis.discretize import (
    Grid,
    label_classes,
    labelled_grid,
    runs,
    same_runs_as,
    sample_polyline,
    shortcut,
)
from ltlkit.synthesis.explain import explain
from ltlkit.synthesis.plan_jobs import (
    KITCHEN_PLAN_JOBS,
    KITCHEN_START,
    PlanJob,
    benchmark_jobs,
)
from ltlkit.synthesis.planner import Plan, plan
from ltlkit.synthesis.product import Product
from ltlkit.synthesis.timing import proportional, timing
from ltlkit.trajectory import Trace, Trajectory
from ltlkit.workspace import Workspace

KITCHEN = Workspace.kitchen()
HAND = (0.1, 0.1)


@pytest.fixture(scope="module")
def room() -> Workspace:
    """A hand-made room: `goal` walled in (top right), `a` and `b` in the open, `mud` between."""
    return Workspace((
        Region.box("goal", (0.82, 0.82), (0.92, 0.92)),
        Region.box("wall_left", (0.70, 0.70), (0.74, 1.0), props=("wall",)),
        Region.box("wall_bottom", (0.70, 0.70), (1.0, 0.74), props=("wall",)),
        Region.disc("a", (0.2, 0.8), 0.08),
        Region.box("b", (0.7, 0.1), (0.9, 0.3)),
        Region.box("mud", (0.4, 0.0), (0.5, 0.6)),
    ), bounds=((0.0, 0.0), (1.0, 1.0)), name="room")


# -- discretization -------------------------------------------------------------------------

def test_grid_shape_cells_and_neighbours() -> None:
    grid = Grid.over(KITCHEN, 0.02)
    assert grid.shape == (50, 50) and grid.n_cells == 2500
    centres = grid.centres()  # (N, 2)
    assert np.array_equal(grid.cell_of(centres), np.arange(grid.n_cells))
    assert np.array_equal(grid.centre_of(np.arange(grid.n_cells)), centres)
    nbr = grid.neighbours()  # (9, N)
    assert nbr.shape == (9, 2500)
    assert np.array_equal(nbr[0], np.arange(2500))  # the wait move first
    assert int(np.sum(nbr[:, 0] >= 0)) == 4  # a corner: itself and three neighbours
    assert int(np.sum(nbr[:, 51] >= 0)) == 9
    assert np.allclose(sorted(grid.move_lengths()), [0] + [1] * 4 + [np.sqrt(2)] * 4)
    assert grid.cell_of(np.array([[1.0, 1.0]]))[0] == 2499  # the far edge goes inside


def test_grid_rejects_bad_resolution() -> None:
    for bad in (0.0, -0.1, float("nan")):
        with pytest.raises(ConfigError, match="resolution must be a positive number"):
            Grid.over(KITCHEN, bad)
    with pytest.raises(ConfigError, match="more than"):
        Grid.over(KITCHEN, 0.001)


def test_label_classes_and_runs_round_trip() -> None:
    grid, classes, cell_class = labelled_grid(KITCHEN, 0.05)
    vals = KITCHEN.label(grid.centres())
    assert np.array_equal(classes[cell_class], vals)
    assert len(np.unique(classes, axis=0)) == len(classes)
    starts, run_vals = runs(np.array([[0, 1], [0, 1], [1, 0], [1, 0], [0, 1]], dtype=bool))
    assert starts.tolist() == [0, 2, 4] and run_vals[:, 0].tolist() == [False, True, False]
    classes2, inverse2 = label_classes(np.zeros((3, 0), dtype=bool))
    assert classes2.shape == (1, 0) and inverse2.tolist() == [0, 0, 0]


def test_sample_polyline_keeps_vertices_and_spacing() -> None:
    wps = np.array([[0.0, 0.0], [0.3, 0.0], [0.3, 0.4]])
    pts = sample_polyline(wps, 0.07)
    for v in wps:
        assert np.any(np.all(np.isclose(pts, v), axis=1))
    assert np.max(np.linalg.norm(np.diff(pts, axis=0), axis=1)) <= 0.07 + 1e-12


def test_shortcut_drops_zigzag_but_keeps_region_sequence(room: Workspace) -> None:
    ys = np.linspace(0.2, 0.8, 13)
    zigzag = np.stack([0.1 + 0.02 * (np.arange(13) % 2), ys], axis=1)  # (13, 2), ends in `a`
    letters = room.label(zigzag)
    short = shortcut(zigzag, room, same_runs_as(letters), step=0.005)
    assert len(short) < 5
    assert np.allclose(short[0], zigzag[0]) and np.allclose(short[-1], zigzag[-1])
    got = runs(room.label(sample_polyline(short, 0.002)))[1]
    assert np.array_equal(got, runs(letters)[1])


def test_timing_is_proportional_unless_the_formula_counts_steps() -> None:
    lengths = np.array([10, 30, 10])
    ideal = proportional(lengths, 20)
    assert ideal.sum() == 20 and ideal.min() >= 1 and ideal.tolist() == [4, 12, 4]
    assert proportional(np.array([1, 1, 1]), 3).tolist() == [1, 1, 1]
    bowl = np.zeros((3, 1), dtype=bool)
    bowl[1, 0] = True  # segments: free, bowl, free
    counting = Monitor("F (!bowl & X[!] (bowl & X[!] (bowl & X[!] !bowl)))", aps=("bowl",))
    m = timing(counting, bowl, lengths, 20)
    assert m is not None and m.sum() == 20 and m[1] == 2 and m.min() >= 1
    assert timing(Monitor("F bowl", aps=("bowl",)), bowl, lengths, 20).tolist() == [4, 12, 4]
    never = Monitor("F (bowl & X[!] X[!] X[!] bowl & X[!] X[!] X[!] X[!] !bowl)", aps=("bowl",))
    assert timing(never, bowl[1:], np.array([1, 1]), 3) is None


# -- product search and explanations ----------------------------------------------------------

def test_product_search_ends_in_goal(room: Workspace) -> None:
    monitor = Monitor("F goal & G !mud", "finite", aps=room.aps)
    product = Product.build(monitor, room, 0.05, np.array([0.1, 0.1]))
    path = product.search()
    assert path is not None
    cells = path % product.grid.n_cells
    vals = room.label(product.grid.centre_of(cells))  # (L, n_ap)
    assert vals[-1, room.aps.index("goal")]
    assert not vals[:, room.aps.index("mud")].any()
    assert path[0] == product.start_state * product.grid.n_cells + product.start_cell


def test_walled_goal_is_explained(room: Workspace) -> None:
    monitor = Monitor("F goal & G !wall", "finite", aps=room.aps)
    product = Product.build(monitor, room, 0.02, np.array([0.1, 0.1]))
    assert product.search() is None
    reasons, refine = explain(product, room.aps, ("goal", "wall"), 0.02)
    assert refine  # a finer grid might find a gap in the wall
    assert reasons == ["every route from the start to `goal` enters `wall` (on the 0.02 grid)"]
    with pytest.raises(InfeasibleError, match=r"enters `wall` \(on the 0\.01 grid\)"):
        plan("F goal & G !wall", room, (0.1, 0.1), resolution=0.04)  # refined 0.04 -> 0.01


def test_narrow_corridor_found_by_refining() -> None:
    """At 0.05 no cell centre lies in the 0.02-wide free strip left of the counter."""
    p = plan("F onion & G !counter", KITCHEN, HAND, resolution=0.05)
    assert p.resolution < 0.05 and check("F onion & G !counter", p.trajectory, KITCHEN).ok


def test_room_plan_avoids_mud(room: Workspace) -> None:
    p = plan("F a & F b & G !mud & F goal", room, (0.1, 0.1), resolution=0.04)
    assert check("F a & F b & G !mud & F goal", p.trajectory, room).ok


def test_region_missed_by_coarse_grid_is_found_by_refining() -> None:
    ws = Workspace((Region.disc("tiny", (0.5125, 0.8125), 0.004),
                    Region.box("b", (0.1, 0.1), (0.2, 0.2))), name="tiny")
    p = plan("F tiny", ws, (0.05, 0.05), resolution=0.05)
    assert p.resolution == 0.025 and check("F tiny", p.trajectory, ws).ok
    with pytest.raises(InfeasibleError, match=r"`tiny` covers no cell of the 0\.05 grid"):
        plan("F tiny", ws, (0.05, 0.05), resolution=0.05, max_refinements=0)


def test_spec_satisfied_at_start_stays_put() -> None:
    p = plan("G !stove", KITCHEN, HAND, horizon=10)
    assert len(p.waypoints) == 1 and np.allclose(p.trajectory.points, HAND)
    assert p.trajectory.T == 10 and p.verdict is not None and p.verdict.ok


def test_plan_validates_its_fields() -> None:
    p = plan("F bowl", KITCHEN, HAND, horizon=10)
    with pytest.raises(ConfigError, match="one state per trajectory step"):
        Plan(p.waypoints, p.automaton_states[:-1], p.trajectory, p.formula, "finite")
    with pytest.raises(ConfigError, match="semantics must be one of"):
        Plan(p.waypoints, p.automaton_states, p.trajectory, p.formula, "rv")
    assert repr(p).startswith("Plan('F bowl', semantics='finite', T=10")
    doc = p.to_dict()
    assert doc["steps"] == 10 and doc["verdict"] == "satisfied" and doc["segments"][-1][0] == "bowl"


def test_three_dimensional_workspace() -> None:
    ws = Workspace((Region.box("shelf", (0.7, 0.7, 0.7), (0.9, 0.9, 0.9)),
                    Region.box("table", (0.0, 0.0, 0.0), (0.5, 0.5, 0.2))),
                   bounds=((0.0, 0.0, 0.0), (1.0, 1.0, 1.0)), name="cube")
    p = plan("F shelf & G !table", ws, (0.1, 0.1, 0.5), resolution=0.1, horizon=20)
    assert p.trajectory.dim == 3 and p.trajectory.T == 20
    assert check("F shelf & G !table", p.trajectory, ws).ok


# -- kitchen tasks ------------------------------------------------------------------------------

KITCHEN_TASKS = [(t.formula, t.semantics) for t in KITCHEN_PLAN_JOBS]


def test_the_catalogue_is_shared_with_the_benchmark() -> None:
    bench = benchmark_jobs()
    assert len(bench) == 10 and set(bench) <= set(KITCHEN_PLAN_JOBS)
    assert len(set(KITCHEN_PLAN_JOBS)) == len(KITCHEN_PLAN_JOBS)  # no task twice
    assert KITCHEN_START == HAND
    with pytest.raises(ValueError, match="semantics must be"):
        PlanJob("F bowl", "rv")  # type: ignore[arg-type]


@pytest.mark.parametrize("formula,semantics", KITCHEN_TASKS)
def test_kitchen_task_plan_satisfies_formula(formula: str, semantics: str) -> None:
    p = plan(formula, KITCHEN, HAND, semantics=semantics)
    assert isinstance(p, Plan) and p.verdict is not None and p.verdict.ok
    traj = p.trajectory
    assert traj.T == 50 and np.allclose(traj.points[0], HAND)
    assert np.allclose(p.waypoints[0], HAND) and np.allclose(p.waypoints[-1], traj.points[-1])
    # an independent check, through a fresh Trace
    verdict = Monitor(formula, semantics, aps=KITCHEN.aps).check(
        Trace.from_trajectory(traj, KITCHEN))
    assert verdict.verdict == "satisfied"
    monitor = Monitor(formula, semantics, aps=KITCHEN.aps)
    last = KITCHEN.label(traj.points[-1:])
    assert len(p.automaton_states) == traj.T
    if traj.loop is None or traj.loop == traj.T - 1:  # it stays at its end
        assert monitor.verdict_at_end(np.array(p.automaton_states[-1:]), last)[0] == 1
    assert (traj.loop is None) == (semantics == "finite")
    staying = traj.loop is None or traj.loop == traj.T - 1
    assert len(p.waypoints) <= (8 if staying else 16)  # shortcut: no staircase of cell centres
    assert p.plan_time > 0  # measured (timings are benchmarks/plan.py's, never asserted here)


def test_random_starts_all_plan_and_check() -> None:
    f = "F (onion & F (cutting_board & F pot)) & G !stove"
    rng = np.random.default_rng(7)
    starts = rng.uniform(0.0, 1.0, size=(40, 2))
    starts = starts[~KITCHEN.label(starts)[:, KITCHEN.aps.index("stove")]][:10]
    for s in starts:
        p = plan(f, KITCHEN, s)
        assert np.allclose(p.trajectory.points[0], s) and check(f, p.trajectory, KITCHEN).ok


def test_lasso_recurrence_ends_in_the_region() -> None:
    p = plan("G F bowl", KITCHEN, HAND, semantics="lasso")
    assert KITCHEN.label(p.trajectory.points[-1:])[0, KITCHEN.aps.index("bowl")]
    assert p.segments[-1] == ("bowl", "counter")


def test_sequencing_visits_regions_in_order() -> None:
    p = plan("F (onion & F (cutting_board & F pot)) & G !stove", KITCHEN, HAND)
    names = [s for seg in p.segments for s in seg]
    order = [names.index("onion"), len(names) - 1 - names[::-1].index("cutting_board"),
             names.index("pot")]
    assert order == sorted(order)
    assert "stove" not in names


def test_weak_next_obligation_is_met_not_discharged_by_ending() -> None:
    """`X F pot` holds vacuously at the last step of a finite trace; preferring plans that hold
    while the robot stays makes the plan reach the pot."""
    f = "F onion & F (cutting_board & X F pot) & G !stove"
    p = plan(f, KITCHEN, HAND)
    assert p.stays_satisfied and p.segments[-1] == ("counter", "pot")
    assert check(f, p.trajectory, KITCHEN, semantics="lasso").ok
    q = plan(f, KITCHEN, HAND, prefer_staying=False)
    assert not q.stays_satisfied and check(f, q.trajectory, KITCHEN).ok
    assert q.segments[-1] != ("counter", "pot")  # the shorter, vacuous plan


def test_finite_only_specification_falls_back() -> None:
    f = "F (pot & !X[!] true) & G !stove"  # pot at the very last step: no lasso satisfies it
    p = plan(f, KITCHEN, HAND)
    assert not p.stays_satisfied and p.segments[-1] == ("counter", "pot")
    assert check(f, p.trajectory, KITCHEN).ok


def test_short_horizon_keeps_every_region_visit() -> None:
    f = "F (onion & F (cutting_board & F pot)) & G !stove"
    p = plan(f, KITCHEN, HAND, horizon=14)
    assert p.trajectory.T == 14 and check(f, p.trajectory, KITCHEN).ok


def test_step_counting_formula_needs_exact_timing() -> None:
    """`bowl` for exactly two samples: proportional resampling fails, the timing DP fixes it."""
    f = "F (!bowl & X[!] (bowl & X[!] (bowl & X[!] !bowl)))"
    p = plan(f, KITCHEN, HAND)
    vals = KITCHEN.label(p.trajectory.points)[:, KITCHEN.aps.index("bowl")]
    assert check(f, p.trajectory, KITCHEN).ok and int(vals.sum()) == 2


def test_horizon_too_short_says_so() -> None:
    with pytest.raises(InfeasibleError, match="raise the horizon to at least"):
        plan("F (onion & F (cutting_board & F pot)) & G !stove", KITCHEN, HAND, horizon=4)


@pytest.mark.parametrize("formula,message", [
    ("F sink & G !counter", r"every cell of `sink` also lies in `counter`, which the spec"),
    ("F stove & G !stove", r"unsatisfiable"),
    ("F burner_left & G !stove", r"every cell of `burner_left` also lies in `stove`"),
    ("F (pot & X[!] lid) & G !stove", r"no route visits them in an order"),
    ("G F sink & F G stove", r"every accepting cycle of its Büchi automaton reads "
                             r"`sink & stove`, which no cell satisfies"),
])
def test_infeasible_specifications_raise(formula: str, message: str) -> None:
    semantics = "lasso" if "G F" in formula else "finite"
    with pytest.raises(InfeasibleError, match=message) as info:
        plan(formula, KITCHEN, HAND, semantics=semantics)
    assert "no trajectory from (0.1, 0.1) in workspace `kitchen`" in str(info.value)


def test_start_in_forbidden_region_raises() -> None:
    with pytest.raises(InfeasibleError, match=r"start \(0.5, 0.6\) lies in .*`stove`"):
        plan("F pot & G !stove", KITCHEN, (0.5, 0.6))


@pytest.mark.parametrize("kwargs,error,message", [
    ({"start": (0.1,)}, ConfigError, "must have 2 coordinates"),
    ({"start": (1.5, 0.1)}, ConfigError, "outside the bounds"),
    ({"start": (float("nan"), 0.1)}, ConfigError, "finite"),
    ({"start": "here"}, ConfigError, "start must be 2 numbers"),
    ({"semantics": "rv"}, ConfigError, "semantics must be one of"),
    ({"resolution": 0.0}, ConfigError, "resolution must be a positive"),
    ({"horizon": 0}, ConfigError, "horizon must be a positive integer"),
    ({"dt": -1.0}, ConfigError, "dt must be a positive"),
    ({"formula": "F banana"}, FormulaError, "`banana`, not a region"),
])
def test_bad_inputs(kwargs: dict, error: type, message: str) -> None:
    args = {"formula": "F pot", "start": HAND}
    args.update(kwargs)
    formula, start = args.pop("formula"), args.pop("start")
    with pytest.raises(error, match=message):
        plan(formula, KITCHEN, start, **args)


# -- CLI ------------------------------------------------------------------------------------

def test_cli_plan_writes_checked_trajectory_and_plot(tmp_path, capsys) -> None:
    from ltlkit.cli import main

    f = "F onion & F (cutting_board & X F pot) & G !stove"
    out, png = tmp_path / "t.csv", tmp_path / "t.png"
    assert main(["plan", f, "--start", "0.1,0.1", "--out", str(out), "--plot", str(png)]) == 0
    text = capsys.readouterr().out
    assert "satisfied" in text and "wrote" in text
    assert png.stat().st_size > 10_000
    traj = Trajectory.load(out)
    assert traj.T == 50 and check(f, traj, KITCHEN).ok
    if importlib.util.find_spec("ltlkit.cli.check") is not None:  # `ltlkit check` accepts it
        assert main(["check", f, str(out)]) == 0
        capsys.readouterr()


def test_cli_plan_json_and_exit_codes(tmp_path, capsys) -> None:
    from ltlkit.cli import main

    out = tmp_path / "gfbowl.json"
    assert main(["plan", "G F bowl", "--start", "0.1,0.1", "--semantics", "lasso",
                 "--horizon", "30", "--json", "--out", str(out)]) == 0
    doc = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert doc["feasible"] and doc["steps"] == 30 and doc["verdict"] == "satisfied"
    assert check("G F bowl", Trajectory.load(out), KITCHEN, semantics="lasso").ok
    if importlib.util.find_spec("ltlkit.cli.check") is not None:
        assert main(["check", "G F bowl", str(out), "--semantics", "lasso"]) == 0
        capsys.readouterr()
    assert main(["plan", "F sink & G !counter", "--start", "0.1,0.1"]) == 1
    assert "every cell of `sink` also lies in `counter`" in capsys.readouterr().out
    assert main(["plan", "F sink & G !counter", "--start", "0.1,0.1", "--json"]) == 1
    assert json.loads(capsys.readouterr().out)["feasible"] is False
    for formula, start, message in [
            ("F pot & G !stove", "0.1", "2 coordinates"),
            ("F pot & G !stove", "2,0.1", "outside the bounds"),
            ("F pot & G !stove", "a,b", "start must be 2 numbers, got 'a,b'"),
            ("F pot & G !stove", "0.5,0.6", "lies in `stove`"),
            ("F banana", "0.1,0.1", "`banana`, not a region"),
            ("F (pot", "0.1,0.1", "column")]:
        assert main(["plan", formula, "--start", start]) == 2
        err = capsys.readouterr().err
        assert err.startswith("ltlkit: error:") and message in err


@pytest.mark.parametrize("option, name, message", [  # checked before planning
    ("--out", "missing/p.csv", "missing/p.csv: cannot write (folder "),
    ("--out", "missing/p.npz", "missing/p.npz: cannot write (folder "),
    ("--out", "missing/p.json", "missing/p.json: cannot write (folder "),
    ("--plot", "missing/p.png", "missing/p.png: cannot write (folder "),
    ("--plot", "p.xyz", "p.xyz: cannot write (unsupported format '.xyz'; use "),
])
def test_cli_plan_unwritable_output_exits_2(tmp_path, capsys, option, name, message) -> None:
    from ltlkit.cli import main

    assert main(["plan", "F bowl", "--start", "0.1,0.1", option, str(tmp_path / name)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("ltlkit: error:") and message in err


@pytest.mark.parametrize("content, code, out_words, err_words", [
    ("F bowl & G !stove\n", 0, "plan: satisfied", ""),
    ("F bowl & G !Fstove\n", 0, "plan: satisfied", "warning: 'Fstove' is read as 'F stove'"),
    ("", 2, "", "f.ltl: empty formula file"),
    (None, 2, "", "f.ltl: cannot read formula file"),
])
def test_cli_plan_reads_at_files_and_reports_warnings(tmp_path, capsys, content, code,
                                                      out_words, err_words) -> None:
    from ltlkit.cli import main

    path = tmp_path / "f.ltl"
    if content is not None:
        path.write_text(content)
    with warnings.catch_warnings():
        warnings.simplefilter("error", LtlWarning)  # a raw LtlWarning would fail the command
        assert main(["plan", f"@{path}", "--start", "0.1,0.1"]) == code
    captured = capsys.readouterr()
    assert out_words in captured.out and err_words in captured.err
    assert "LtlWarning" not in captured.err
    if not err_words:
        assert captured.err == ""


def test_regions_named_like_operators_plan_and_check() -> None:
    # Spot prints such names in quotes ("Fridge", "Goal"); they must still match the regions
    ws = Workspace([Region.box("Fridge", (0.7, 0.7), (0.9, 0.9)),
                    Region.box("Goal", (0.1, 0.7), (0.3, 0.9))], name="odd")
    spec = 'F ("Fridge" & F "Goal")'
    p = plan(spec, ws, (0.1, 0.1))
    assert check(spec, p.trajectory, ws).verdict == "satisfied"
    assert check(spec, p.trajectory.points[:2], ws).verdict == "violated"
