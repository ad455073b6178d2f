"""``ltlkit generate``: an instruction (or a formula) in, a certified trajectory out.

Exit 0 with a certificate, 1 when no verified trajectory exists (the reasons are printed),
2 on bad input.

``--batch FILE`` (CSV or JSON Lines rows with ``instruction`` or ``formula``, optional ``id``,
``seed``, ``start``) generates one result row per input row, in this process or as Ray tasks
(``--engine ray``), streamed to ``--report`` (or printed): exit 0 every row certified, 1 some
row has no verified trajectory (its reason in its row), 2 some row is bad (named in its row).
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import TYPE_CHECKING

from ltlkit.cli._common import (
    TRAJECTORY_SUFFIXES,
    Input,
    Output,
    check_outputs,
    formula_input,
    plot_suffixes,
    read_formula,
    save_figure,
    start_point,
    workspace_input,
)
from ltlkit.errors import ConfigError, InfeasibleError

if TYPE_CHECKING:
    from ltlkit.generation import Generation

__all__ = ["read_gesture", "register", "run", "source_text", "summary"]


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("generate", help="generate a verified trajectory from an instruction",
                       description=__doc__)
    p.add_argument("instruction", nargs="?", help="natural-language instruction")
    p.add_argument("--formula", help="an LTL formula instead of an instruction (or @file)")
    p.add_argument("--workspace", default="kitchen", help="kitchen (default) or a YAML/JSON file")
    p.add_argument("--start", default="0.1,0.1", help="start point X,Y (default 0.1,0.1)")
    p.add_argument("--vmax", type=float, default=1.0, help="speed bound (default 1.0)")
    p.add_argument("--amax", type=float, default=4.0, help="acceleration bound (default 4.0)")
    p.add_argument("--dt", type=float, default=0.1, help="time step in seconds (default 0.1)")
    p.add_argument("--semantics", choices=("finite", "lasso", "rv"), default="finite")
    p.add_argument("--samples", type=int, default=16, help="generator samples (default 16)")
    p.add_argument("--refine-steps", type=int, default=40,
                   help="guided-refinement gradient steps per sample (default 40; 0: off)")
    p.add_argument("--session-start", choices=("beginning", "anywhere"), default=None,
                   help="with --batch rows that have a 'session' column: where a session's "
                   "first row stands in the storyline (default: beginning)")
    p.add_argument("--gesture", metavar="KEYPOINTS.npy|.json",
                   help="the speaker's pose keypoints (frames, 18, 3): x, y in workspace "
                   "coordinates and a confidence, OpenPose COCO-18 order; what they point at "
                   "is what 'this one' means")
    p.add_argument("--model", help="a trained run directory (default: the cached demo run)")
    p.add_argument("--out", help="where to write the trajectory (csv/npz/json; not with "
                   "--batch)")
    p.add_argument("--plot", help="write a plot of the trajectory over the workspace (PNG)")
    p.add_argument("--certificate", help="write the certificate (JSON)")
    p.add_argument("--json", action="store_true", help="print the result as JSON")
    p.add_argument("--seed", type=int, default=None, help="seed of the generator's noise (the "
                   "same seed, the same result); with --batch, the rows' default seeds derive "
                   "from it (default 0)")
    p.add_argument("--batch", metavar="FILE", help="CSV or JSON Lines rows with instruction or "
                   "formula (optional id, seed, start): one result row per input row")
    p.add_argument("--engine", choices=("local", "ray"), default=None,
                   help="with --batch: generate in this process (local, the default) or as Ray "
                   "tasks (ray: pip install 'ltlkit[distributed]'); the same rows either way")
    p.add_argument("--address", metavar="ADDR", help="with --engine ray: the Ray cluster to "
                   "join (default: RAY_ADDRESS, else a local cluster for this run)")
    p.add_argument("--report", metavar="OUT.jsonl|OUT.csv", help="with --batch: append the "
                   "rows as they finish; a re-run with the same report skips the rows in it")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from ltlkit.generation import generate

    if args.batch is not None:
        return _run_batch(args)
    if args.engine or args.address or args.report or args.session_start:
        raise ConfigError("--engine, --address, --report and --session-start go with --batch")
    if args.out is None:
        raise ConfigError("--out is required (where to write the trajectory)")
    if (args.instruction is None) == (args.formula is None):
        raise ConfigError("give either an INSTRUCTION or --formula, not both or neither")
    check_outputs(Output("--out", args.out, TRAJECTORY_SUFFIXES),
                  Output("--plot", args.plot, plot_suffixes() if args.plot else ()),
                  Output("--certificate", args.certificate),
                  inputs=[workspace_input(args.workspace), formula_input("--formula", args.formula),
                          Input("--model", args.model, folder=True),
                          Input("--gesture", args.gesture)])
    formula = None if args.formula is None else read_formula(args.formula)
    gesture = None if args.gesture is None else read_gesture(args.gesture)
    try:
        result = generate(args.instruction, formula=formula, workspace=args.workspace,
                          start=start_point(args.start), n_samples=args.samples,
                          vmax=args.vmax, amax=args.amax, dt=args.dt,
                          semantics=args.semantics, model=args.model,
                          refine_steps=args.refine_steps, seed=args.seed, gesture=gesture)
    except InfeasibleError as exc:
        print(f"ltlkit: no verified trajectory: {exc}", file=sys.stderr)
        return 1
    result.trajectory.save(args.out)
    if args.certificate:
        result.certificate.save(args.certificate)
    if args.plot:
        save_plot(result, args.plot)
    if args.json:
        print(json.dumps(result.to_dict(), indent=2))
    else:
        print(summary(result))
    return 0


def read_gesture(path: str) -> object:
    """Keypoints from ``path`` (``--gesture``): :func:`ltlkit.neural.pointing.read_gesture`."""
    from ltlkit.neural.pointing import read_gesture as read

    return read(path, what="--gesture")


def _run_batch(args: argparse.Namespace) -> int:
    """``--batch FILE`` through :func:`ltlkit.generate_many`: rows to the report (or stdout),
    then the summary."""
    from ltlkit._generate_batch import GenerateOptions, generate_many
    from ltlkit._progress import bars_enabled, progress_lines

    if args.instruction is not None or args.formula is not None:
        raise ConfigError("give either --batch FILE or an INSTRUCTION / --formula, not both")
    if args.out or args.plot or args.certificate or args.gesture:
        raise ConfigError("--out, --plot, --certificate and --gesture go with one "
                          "instruction; with --batch the rows (points and certificate) go to "
                          "--report, and a row's keypoints come from its 'gesture' column")
    if args.address and args.engine != "ray":
        raise ConfigError("--address goes with --engine ray")
    check_outputs(Output("--report", args.report, (".jsonl", ".csv")),
                  inputs=[Input("--batch", args.batch), workspace_input(args.workspace),
                          Input("--model", args.model, folder=True)])
    options = GenerateOptions(workspace=args.workspace, start=start_point(args.start),
                              n_samples=args.samples, vmax=args.vmax, amax=args.amax,
                              dt=args.dt, semantics=args.semantics,
                              refine_steps=args.refine_steps, model=args.model,
                              session_start=args.session_start)
    with progress_lines():
        result = generate_many(args.batch, engine=args.engine or "local",
                               address=args.address, report=args.report,
                               seed=0 if args.seed is None else args.seed, options=options,
                               progress=bars_enabled())
    if not args.report:
        for row in result.rows:
            print(json.dumps(row) if args.json else _row_line(row))
    n = result.counts
    if args.json:
        print(json.dumps({"summary": {"rows": len(result.rows), **n,
                                      "generated": result.generated,
                                      "skipped": result.skipped}}))
    else:
        print(f"{len(result.rows)} rows: {n['certified']} certified, {n['uncertified']} with "
              f"no verified trajectory, {n['error']} bad ({result.generated} generated now, "
              f"{result.skipped} already in the report)")
    for row in result.errors[:5]:
        print(f"ltlkit: error: {row['error']}", file=sys.stderr)
    if n["error"]:
        print(f"ltlkit: error: {n['error']} row(s) could not be generated", file=sys.stderr)
        return 2
    return 0 if n["certified"] == len(result.rows) else 1


def _row_line(row: dict) -> str:
    if row.get("error"):
        return f"{row['key']}: error: {row['error']}"
    if not row.get("certified"):
        return f"{row['key']}: no verified trajectory: {row['reason']}"
    return (f"{row['key']}: certified ({row['source']}) {row['formula']}: {row['verdict']} "
            f"at step {row['step']}, max speed {row['max_speed']:.3f}, max accel "
            f"{row['max_accel']:.3f}")


def summary(g: Generation) -> str:
    """Human-readable lines for one :class:`~ltlkit.generation.Generation`."""
    c = g.certificate
    lines = []
    if g.instruction:
        lines.append(f"instruction: {g.instruction}")
    task = f" (task {g.task})" if g.task else ""
    lines.append(f"formula:     {g.formula}  [{g.formula_source}{task}]")
    n = g.counts
    refined = (f", refined {n['satisfied_refined']}/{n['refined']}" if "refined" in n else "")
    lines.append(f"source:      {source_text(g)}; samples {n.get('samples', 0)}, satisfied "
                 f"as drawn {n.get('satisfied_raw', 0)}, after smoothing "
                 f"{n.get('satisfied_smoothed', 0)}{refined}{_moved(g)}")
    lines.append(f"certificate: {c.verdict} ({c.semantics}) at step {c.step}; max speed "
                 f"{c.max_speed:.3f} <= {c.vmax:g}, max accel {c.max_accel:.3f} <= {c.amax:g}")
    return "\n".join(lines)


def source_text(g: Generation) -> str:
    """``g.source``, with the plan's weight for a blended result (``blended (w=0.30)``)."""
    if g.source == "blended" and g.blend_weight is not None:
        return f"blended (w={g.blend_weight:.2f})"
    return g.source


def _moved(g: Generation) -> str:
    """How far the certified trajectory is from its raw sample, when it came from one."""
    return "" if g.displacement is None else f"; moved {g.displacement:.3f} from its raw sample"


def save_plot(result: Generation, path: str | Path) -> None:
    """Draw the generated trajectory over the kitchen workspace and save it (PNG, ...).

    Raises :class:`~ltlkit.errors.DataError` naming ``path`` when it cannot be written.
    """
    import matplotlib

    matplotlib.use("Agg")

    from ltlkit.workspace import Workspace

    ws = result.workspace or Workspace.resolve(result.certificate.workspace)
    ax = ws.plot(trajectories=[result.trajectory],
                 title=f"{result.formula}\n({result.source}, {result.certificate.verdict})")
    fig = ax.get_figure(root=True)
    assert fig is not None
    save_figure(fig, path, dpi=120)
