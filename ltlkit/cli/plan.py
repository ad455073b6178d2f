"""``ltlkit plan``: plan a trajectory that satisfies a formula in a workspace.

Exit status 0 with a trajectory file (and optionally a plot), 1 when no trajectory satisfies the
formula (the reason on stdout), 2 for bad input (a start of the wrong dimension, outside the
workspace, or inside a region the formula forbids). Under ``--semantics lasso`` the plan is a
prefix then a cycle repeated forever: the file records the loop, the plot draws the prefix
dashed and the cycle solid with arrows back to where it starts.
"""
from __future__ import annotations

import argparse
import json
from typing import Any

from ltlkit.errors import ConfigError, InfeasibleError

__all__ = ["register", "run"]


def register(sub: Any) -> None:
    """Add the ``plan`` subcommand."""
    p = sub.add_parser("plan", help="plan a trajectory satisfying an LTL formula",
                       description="Plan a shortest trajectory satisfying FORMULA with the "
                                   "product of a grid over the workspace and the formula's "
                                   "automaton; the result is checked by the monitor.")
    p.add_argument("formula", metavar="FORMULA",
                   help="LTL formula (Spot syntax; under finite semantics X is the weak next, "
                        "X[!] the strong next) or @FILE")
    p.add_argument("--start", required=True, metavar="X,Y",
                   help="start point, comma-separated coordinates")
    p.add_argument("--workspace", default="kitchen", metavar="kitchen|FILE",
                   help="workspace: 'kitchen' (default) or a YAML/JSON file")
    p.add_argument("--semantics", default="finite", choices=("finite", "lasso"),
                   help="finite (LTLf, default) or lasso (an infinite behaviour: a prefix, then "
                        "a cycle repeated forever; the trajectory file records the loop)")
    p.add_argument("--suffix-weight", type=float, default=10.0, metavar="W",
                   help="lasso: minimize prefix cost + W x cycle cost (default 10)")
    p.add_argument("--acceptance", default="transition", choices=("transition", "state"),
                   help="lasso: Spot's Büchi acceptance on transitions (default) or states")
    p.add_argument("--horizon", type=int, default=50, metavar="T",
                   help="trajectory steps (default 50)")
    p.add_argument("--dt", type=float, default=0.1, help="time step in seconds (default 0.1)")
    p.add_argument("--resolution", type=float, default=0.02, metavar="R",
                   help="grid cell size (default 0.02)")
    p.add_argument("--out", metavar="TRAJ", help="write the trajectory (.csv, .npz or .json)")
    p.add_argument("--plot", metavar="PNG", help="draw regions, waypoints and trajectory")
    p.add_argument("--json", action="store_true", help="print a JSON summary")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Plan, write the outputs, print a summary; returns the exit status."""
    from ltlkit.cli._common import (
        TRAJECTORY_SUFFIXES,
        Output,
        check_outputs,
        formula_input,
        parse_formula,
        plot_suffixes,
        start_point,
        workspace_input,
    )
    from ltlkit.monitor import Monitor
    from ltlkit.synthesis.planner import plan, start_conflict
    from ltlkit.workspace import Workspace, validate_start

    check_outputs(Output("--out", args.out, TRAJECTORY_SUFFIXES),
                  Output("--plot", args.plot, plot_suffixes() if args.plot else ()),
                  inputs=[workspace_input(args.workspace), formula_input("FORMULA", args.formula)])
    ws = Workspace.resolve(args.workspace)
    formula = parse_formula(args.formula)  # @file; warnings as `warning: ...` on stderr
    start = validate_start(ws, start_point(args.start))  # the library's check and errors
    if set(formula.aps) <= set(ws.aps):
        monitor = Monitor(formula, semantics=args.semantics, aps=ws.aps)
        conflict = start_conflict(monitor, ws, start)
        if conflict:
            raise ConfigError(f"--start: {conflict}")
    try:
        result = plan(formula, ws, start, semantics=args.semantics, horizon=args.horizon,
                      dt=args.dt, resolution=args.resolution, suffix_weight=args.suffix_weight,
                      acceptance=args.acceptance)
    except InfeasibleError as exc:
        if args.json:
            print(json.dumps({"feasible": False, "formula": str(formula),
                              "semantics": args.semantics, "reason": str(exc).splitlines()[0],
                              "reasons": list(exc.reasons)}))
        else:
            print(f"infeasible: {exc}")
        return 1
    if args.out:
        result.trajectory.save(args.out)
    if args.plot:
        _plot(ws, result, args.plot)
    if args.json:
        doc = {"feasible": True, **result.to_dict(), "out": args.out, "plot": args.plot}
        print(json.dumps(doc))
    else:
        _print_summary(result, args)
    return 0


def _print_summary(result: Any, args: argparse.Namespace) -> None:
    def route(segments: Any) -> str:
        return " -> ".join("+".join(s) if s else "free" for s in segments)

    traj = result.trajectory
    print(f"plan: {result.verdict.verdict if result.verdict else '?'} under {result.semantics} "
          f"semantics: {traj.T} steps, {len(result.waypoints)} waypoints, "
          f"{result.plan_time * 1e3:.0f} ms")
    if result.semantics == "finite":
        print(f"route: {route(result.segments)}")
        print("also holds if the robot stays at its end forever (lasso reading): "
              + ("yes" if result.stays_satisfied else "no"))
    else:
        k = result.loop_segment
        print(f"prefix: {route(result.segments[:k + (traj.loop == traj.T - 1)])}")
        if traj.loop == traj.T - 1:
            print(f"cycle: stays at the last point (loop at step {traj.loop})")
        else:
            print(f"cycle: {route(result.segments[k:])}, steps {traj.loop}..{traj.T - 1} "
                  f"repeated forever (loop at step {traj.loop})")
        print(f"cost: {result.prefix_cost:.4g} + {result.suffix_weight:g} x "
              f"{result.suffix_cost:.4g} (prefix + weight x cycle) = {result.cost:.4g}")
    if args.out:
        print(f"wrote {args.out}")
    if args.plot:
        print(f"wrote {args.plot}")


def _plot(ws: Any, result: Any, path: str) -> None:
    import matplotlib

    matplotlib.use("Agg")

    from ltlkit.cli._common import save_figure

    traj = result.trajectory
    lasso = traj.loop is not None and traj.loop < traj.T - 1
    title = f"plan: {result.formula}" + (f"  (cycle from step {traj.loop})" if lasso else "")
    ax = ws.plot(trajectories=[traj], title=title, legend=["plan"] if lasso else None)
    wps = result.waypoints
    if not lasso:  # a lasso's dashed prefix would be confused with this line
        ax.plot(wps[:, 0], wps[:, 1], "--", color="0.35", lw=0.8, label="waypoints")
    ax.plot(wps[:, 0], wps[:, 1], "o", color="0.35", ms=3)
    save_figure(ax.figure, path, dpi=120)
