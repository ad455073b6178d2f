"""``ltlkit smooth``: project a trajectory onto velocity and acceleration bounds.

Without ``--formula`` it only smooths (exit 0). With ``--formula`` (and ``--workspace``) it runs
verify-and-repair (:func:`ltlkit.synthesis.project`): exit 0 with an output that satisfies the
formula within the bounds (and its certificate); exit 1, writing nothing, when no such output
was found -- the repair failed, or the input itself does not satisfy the formula and smoothing
did not change that (under ``rv`` an ``inconclusive`` result is not certified either); 2 for
bad input. Every output path is checked before any work. A trajectory with a loop is smoothed
periodically (the bounds hold across the seam back to ``points[k]``) and written with its loop.
"""
from __future__ import annotations

import argparse
import json
from typing import Any

from ltlkit.errors import ConfigError, InfeasibleError, TrajectoryError

__all__ = ["register", "run"]


def register(sub: Any) -> None:
    """Add the ``smooth`` subcommand."""
    p = sub.add_parser("smooth", help="project a trajectory onto velocity/acceleration bounds",
                       description="Smooth TRAJ onto |v| <= VMAX and |a| <= AMAX (finite "
                                   "differences), keeping the start point; with --formula, "
                                   "repair the result so that it satisfies the formula (exit "
                                   "1 when it cannot) and write a certificate.")
    p.add_argument("trajectory", metavar="TRAJ", help="input trajectory (.csv, .npz or .json)")
    p.add_argument("--vmax", type=float, required=True, help="speed bound")
    p.add_argument("--amax", type=float, required=True, help="acceleration bound")
    p.add_argument("--dt", type=float, default=None,
                   help="time step (default: the file's, else 0.1)")
    p.add_argument("--norm", choices=("box", "l2"), default="box",
                   help="box: per-axis bounds with OSQP (default); l2: Euclidean bounds with "
                        "CasADi + IPOPT")
    p.add_argument("--jerk-weight", type=float, default=0.0,
                   help="weight of the squared third differences (default 0)")
    p.add_argument("--formula", metavar="F", help="LTL formula the result must keep (or @FILE)")
    p.add_argument("--workspace", default=None, metavar="kitchen|FILE",
                   help="workspace for --formula (default kitchen)")
    p.add_argument("--semantics", default=None, choices=("finite", "lasso", "rv"),
                   help="semantics for --formula (default finite, where X is the weak next; "
                        "lasso for a trajectory with a loop)")
    p.add_argument("--max-rounds", type=int, default=5, help="repair rounds (default 5)")
    p.add_argument("--out", required=True, metavar="OUT", help="output trajectory file")
    p.add_argument("--certificate", metavar="CERT", help="write the certificate (JSON)")
    p.add_argument("--json", action="store_true", help="print a JSON summary")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Smooth (and repair), write the outputs, print a summary; returns the exit status."""
    from ltlkit.cli._common import (
        TRAJECTORY_SUFFIXES,
        Input,
        Output,
        check_outputs,
        formula_input,
        workspace_input,
    )
    from ltlkit.trajectory import Trajectory

    if args.certificate and not args.formula:
        raise ConfigError("--certificate needs --formula (a certificate states a verdict)")
    if args.workspace and not args.formula:
        raise ConfigError("--workspace is only used with --formula")
    check_outputs(Output("--out", args.out, TRAJECTORY_SUFFIXES),
                  Output("--certificate", args.certificate),
                  inputs=[Input("TRAJ", args.trajectory), workspace_input(args.workspace),
                          formula_input("--formula", args.formula)])
    traj = Trajectory.load(args.trajectory, dt=args.dt)
    if args.dt is None and not traj.uniform:
        raise TrajectoryError(f"{args.trajectory}: the smoother needs a constant time step, "
                              "but the time stamps are not equally spaced (pass --dt)")
    dt = float(args.dt if args.dt is not None else traj.dt)
    if args.formula:
        return _repair(args, traj, dt)
    from ltlkit.synthesis.smoother import Smoother

    try:
        result = Smoother(traj.T, dt, args.vmax, args.amax, norm=args.norm,
                          jerk_weight=args.jerk_weight, loop=traj.loop).project(traj)
    except InfeasibleError as exc:
        return _infeasible(args, exc)
    Trajectory(result.points, dt=dt, loop=traj.loop).save(args.out)  # periodic with a loop
    doc = {"feasible": True, "status": result.status, "norm": args.norm, "T": traj.T,
           "dt": dt, "vmax": args.vmax, "amax": args.amax, "max_speed": result.max_speed,
           "max_accel": result.max_accel, "objective": result.objective,
           "solve_ms": result.solve_time * 1e3, "out": args.out}
    if args.json:
        print(json.dumps(doc))
    else:
        print(f"smooth: {result.status} ({args.norm}), max speed {result.max_speed:.6g} <= "
              f"{args.vmax:g}, max accel {result.max_accel:.6g} <= {args.amax:g}, "
              f"{result.solve_time * 1e3:.1f} ms")
        print(f"wrote {args.out}")
    return 0


def _repair(args: argparse.Namespace, traj: Any, dt: float) -> int:
    from ltlkit.cli._common import parse_formula
    from ltlkit.synthesis.repair import project

    formula = parse_formula(args.formula)  # @file; warnings as `warning: ...` on stderr
    try:
        proj = project(traj, formula, args.workspace or "kitchen", vmax=args.vmax,
                       amax=args.amax, dt=dt, semantics=args.semantics, norm=args.norm,
                       max_rounds=args.max_rounds, jerk_weight=args.jerk_weight)
    except InfeasibleError as exc:
        return _infeasible(args, exc)
    proj.trajectory.save(args.out)
    cert = proj.certificate
    if args.certificate:
        cert.save(args.certificate)
    if args.json:
        print(json.dumps({"feasible": True, "rounds": proj.rounds, "out": args.out,
                          "certificate_file": args.certificate, "certificate": cert.to_dict()}))
    else:
        print(f"smooth: {cert.verdict} under {cert.semantics} semantics after {proj.rounds} "
              f"repair round(s); max speed {cert.max_speed:.6g} <= {cert.vmax:g}, max accel "
              f"{cert.max_accel:.6g} <= {cert.amax:g} ({cert.norm})")
        print(f"wrote {args.out}" + (f" and {args.certificate}" if args.certificate else ""))
    return 0 if cert.ok else 1


def _infeasible(args: argparse.Namespace, exc: InfeasibleError) -> int:
    if args.json:
        print(json.dumps({"feasible": False, "reason": str(exc).splitlines()[0],
                          "reasons": list(exc.reasons)}))
    else:
        print(f"infeasible: {exc}")
    return 1
