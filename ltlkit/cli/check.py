"""``ltlkit check``: does a trajectory (or trace) satisfy an LTL formula?

    ltlkit check FORMULA TRAJECTORY [--workspace kitchen|FILE] [--semantics S] [--strict] [--json]
    ltlkit check --pairs FILE [--workspace ...] [--semantics S] [--strict] [--json]

FORMULA is Spot-syntax text or ``@file``. TRAJECTORY is a trajectory file (CSV with header
``x,y[,z][,t]``, NPZ, or JSON points) labelled through the workspace, or a trace file (JSON list
of lists of true propositions, CSV with one 0/1 column per proposition, or a ``.word`` file in
Spot's word syntax ``a; !a & b; cycle{c; d}``). A file's loop (``# loop: k`` in CSV, ``loop``
in JSON and NPZ, ``cycle{...}`` in a word) is checked as the infinite word ``u · v^ω`` under
``--semantics lasso``; finite and rv refuse a loop. ``--pairs`` reads a CSV (header row) or
JSON Lines file whose rows have ``formula`` and either ``trajectory`` (a path, relative to the
pairs file) or ``trace`` (an inline JSON list of lists, or a Spot word); one result line per
row, then a summary. A trace that mentions a proposition the formula does not use (a typo
such as ``bowel`` for ``bowl``?) gets a one-line ``ltlkit: warning: ...`` on stderr naming the
file and the closest formula proposition; ``--strict`` makes it an error (exit 2). The
formula's propositions that a trace never mentions are false. Exit status: 0 every pair
satisfied, 1 any violated or inconclusive, 2 bad input (naming the file, row and column).

Extension seam: :func:`check_source` returns a :class:`Checked` (verdict plus the loaded
trajectory and workspace), so options such as ``--certificate`` can consume it in :func:`run`.
"""
from __future__ import annotations

import argparse
import functools
import json
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from ltlkit import _rosbag
from ltlkit._io import prefixed
from ltlkit._pairs import load_source
from ltlkit._pairs import pair_formula as _pair_formula
from ltlkit._pairs import pair_source as _pair_source
from ltlkit._pairs import read_pairs as _read_pairs
from ltlkit._progress import Progress, bars_enabled, progress, progress_lines
from ltlkit.cli._common import read_formula, warn
from ltlkit.errors import DataError, LtlkitError, TraceError, TrajectoryError, WorkspaceError

if TYPE_CHECKING:  # pragma: no cover
    from ltlkit.monitor import Verdict
    from ltlkit.trajectory import Trace, Trajectory
    from ltlkit.workspace import Workspace

__all__ = ["Checked", "check_source", "load_source", "read_formula", "register", "run"]

_PROGRESS_MIN = 50  # show a progress bar on a terminal from this many pairs


@dataclass(frozen=True)
class Checked:
    """One checked pair: the verdict, what it was computed from, and warnings to show."""

    verdict: Verdict
    trace: Trace
    trajectory: Trajectory | None   # None when the input was a trace file or inline trace
    workspace: Workspace | None
    warnings: tuple[str, ...] = ()  # e.g. trace propositions the formula does not use


def register(sub: Any) -> None:
    """Add the ``check`` subcommand."""
    p = sub.add_parser("check", help="check a trajectory or trace against an LTL formula",
                       description=__doc__.split("\n\n")[2],
                       formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("formula", nargs="?", help="LTL formula (Spot syntax) or @FILE")
    p.add_argument("trajectory", nargs="?", help="trajectory file or trace file")
    p.add_argument("--pairs", metavar="FILE|DIR", help="batch: CSV or JSON Lines of formula + "
                   "trajectory/trace rows, or a folder of such files")
    p.add_argument("--engine", choices=("local", "ray"), default=None,
                   help="with --pairs: check in this process (local, the default) or as Ray "
                   "tasks (ray: pip install 'ltlkit[distributed]'); pairs are grouped by "
                   "formula, a bad pair is reported in its row")
    p.add_argument("--address", metavar="ADDR", help="with --engine ray: the Ray cluster to "
                   "join (default: RAY_ADDRESS, else a local cluster for this run)")
    p.add_argument("--report", metavar="OUT.jsonl|OUT.csv", help="with --pairs: append one "
                   "row per pair as batches finish; a re-run with the same report skips the "
                   "pairs already in it (resumes)")
    p.add_argument("--batch-size", type=int, default=1000, metavar="N",
                   help="with --engine or --report: pairs of one formula per batch task "
                   "(default 1000)")
    p.add_argument("--workspace", default="kitchen", metavar="kitchen|FILE",
                   help="workspace labelling trajectory points (default: kitchen)")
    p.add_argument("--semantics", choices=("finite", "lasso", "rv"), default="finite",
                   help="finite: LTLf, X weak / X[!] strong (default); lasso: the file's "
                   "loop repeats forever (no loop: the last step); rv: 3-valued over "
                   "infinite extensions")
    p.add_argument("--strict", action="store_true",
                   help="a trace that mentions a proposition the formula does not use is an "
                   "error (exit 2), not a warning")
    p.add_argument("--json", action="store_true", help="JSON output (one object per line)")
    p.add_argument("--progress", action="store_true",
                   help="with --pairs: always report progress on stderr, as a bar on a terminal "
                   "and as a few plain lines otherwise (default: a bar on a terminal from "
                   f"{_PROGRESS_MIN} pairs)")
    p.add_argument("--topic", metavar="TOPIC", help="TRAJECTORY is a ROS bag (run.bag, "
                   "run.mcap, run.db3 or a ROS 2 bag folder): read this topic (the bag's "
                   "topics are listed when it has no such topic); needs 'ltlkit[ros]'")
    p.add_argument("--field", metavar="PATH", help="with --topic: the message field giving "
                   "the point, e.g. pose.pose.position (x, y[, z]) or pose.x,pose.y (default: "
                   "the first of pose.pose.position, pose.position, position, point)")
    p.add_argument("--resample", type=float, metavar="DT", help="with --topic: resample to a "
                   "fixed step of DT seconds (linear interpolation; default: the messages' "
                   "own times)")
    p.add_argument("--certificate", metavar="CERT",
                   help="re-verify a certificate (JSON from generate/smooth) against "
                   "TRAJECTORY: formula, semantics and bounds come from the certificate")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Exit status 0 all satisfied, 1 any violated/inconclusive (bad input raises)."""
    if args.certificate:
        return _run_certificate(args)
    if args.pairs:
        if args.formula or args.trajectory:
            raise DataError("give either FORMULA TRAJECTORY or --pairs FILE, not both")
        if args.engine or args.report or Path(args.pairs).is_dir():
            return _run_many(Path(args.pairs), args)
        return _run_pairs(Path(args.pairs), args)
    if args.engine or args.report or args.address:
        raise DataError("--engine, --address and --report go with --pairs")
    if not (args.formula and args.trajectory):
        raise DataError("give FORMULA and TRAJECTORY (or --pairs FILE)")
    source: Any = Path(args.trajectory)
    workspace: Any = args.workspace
    if args.topic or args.field or args.resample is not None or _rosbag.is_bag(source):
        source, workspace = _bag_source(source, args)
    checked = check_source(read_formula(args.formula), source,
                           workspace=workspace, semantics=args.semantics,
                           strict=args.strict)
    for message in checked.warnings:
        warn(message)
    _print(checked.verdict, args.json)
    return 0 if checked.verdict.ok else 1


def _bag_source(path: Path, args: argparse.Namespace) -> tuple[Trajectory, Workspace]:
    """``TRAJECTORY --topic T [--field F] [--resample DT]``: the bag's trajectory, read in
    the workspace's dimension, and the workspace."""
    from ltlkit.workspace import Workspace

    if not _rosbag.is_bag(path):
        raise DataError(f"{path}: --topic, --field and --resample read a ROS bag (.bag, "
                        ".mcap, .db3 or a ROS 2 bag folder)")
    ws = Workspace.resolve(args.workspace)
    trajectory = _rosbag.read_bag(path, args.topic, field=args.field, dim=ws.dim,
                                  resample=args.resample)
    return trajectory, ws


def _run_certificate(args: argparse.Namespace) -> int:
    """``--certificate CERT TRAJECTORY``: recompute every claim; 0 when all hold."""
    from ltlkit.certificate import Certificate
    from ltlkit.trajectory import Trajectory

    given = [a for a in (args.formula, args.trajectory) if a]
    if len(given) != 1:
        raise DataError("with --certificate give only the TRAJECTORY (the formula is in the "
                        "certificate)")
    cert = Certificate.load(args.certificate)
    trajectory = Trajectory.load(given[0])
    problems = cert.verify(trajectory, args.workspace)  # a loop must match the certificate's
    ok = not problems and cert.ok
    if args.json:
        print(json.dumps({"certified": ok, "problems": problems,
                          "certificate": cert.to_dict()}))
    elif ok:
        cycle = "" if cert.loop is None else f", looping back to step {cert.loop}"
        print(f"certified: {cert.formula} {cert.verdict} ({cert.semantics}{cycle}) at step "
              f"{cert.step}; max speed {cert.max_speed:.4g} <= {cert.vmax:g}, max accel "
              f"{cert.max_accel:.4g} <= {cert.amax:g}")
    else:
        print(f"NOT certified: {cert.formula} ({cert.semantics})")
        recorded = f"certificate records verdict {cert.verdict}, bounds_ok {cert.bounds_ok}"
        for problem in problems or [recorded]:
            print(f"  - {problem}")
    return 0 if ok else 1


def check_source(formula: str, source: Path | Any, *, workspace: str | Workspace = "kitchen",
                 semantics: str = "finite", strict: bool = False) -> Checked:
    """Check one trajectory/trace file (or an already loaded Trace/Trajectory/list of sets).

    A trace that mentions propositions the formula does not use raises :class:`TraceError`
    when ``strict``, else the message is in :attr:`Checked.warnings` (for the caller to show)
    and those propositions are ignored.
    """
    from ltlkit.monitor import check
    from ltlkit.trajectory import Trace, Trajectory

    data = load_source(source) if isinstance(source, Path) else source
    if isinstance(data, list):
        data = Trace.from_sets(data)
    ws = None
    trajectory = None
    if isinstance(data, Trajectory):
        from ltlkit.workspace import Workspace  # only trajectories need one: a trace is labelled

        ws = workspace if isinstance(workspace, Workspace) else Workspace.resolve(workspace)
        trajectory = data
        try:
            data = Trace.from_trajectory(data, ws)
        except (TrajectoryError, WorkspaceError) as exc:  # e.g. a 3-D file, a 2-D workspace
            if not isinstance(source, Path):
                raise
            raise type(exc)(prefixed(source, exc)) from None
    read: Any = data
    notes: tuple[str, ...] = ()
    if isinstance(data, Trace) and data.workspace is None:  # a trace file or inline trace
        read, notes = _screen(formula, data, semantics, strict)
    verdict = check(formula, read, workspace=ws, semantics=semantics)  # type: ignore[arg-type]
    return Checked(verdict=verdict, trace=data, trajectory=trajectory, workspace=ws,
                   warnings=notes)


def _screen(formula: str, trace: Trace, semantics: str,
            strict: bool) -> tuple[Trace, tuple[str, ...]]:
    """The trace without the propositions the formula does not use, and the warning about
    them (``TraceError`` instead when ``strict``)."""
    from ltlkit.monitor import Monitor, unknown_aps_message
    from ltlkit.trajectory import Trace

    aps = Monitor(formula, semantics).aps  # type: ignore[arg-type]  # compiled once, cached
    message = unknown_aps_message(trace, aps, formula, strict=strict)
    if message is None:
        return trace, ()
    if strict:
        raise TraceError(f"{message} (--strict)")
    kept = tuple(a for a in trace.aps if a in aps)
    return Trace(kept, trace.columns(kept), source=trace.source, loop=trace.loop), (message,)


def _line(verdict: Verdict, as_json: bool, row: int | None = None) -> str:
    """One result line: a JSON object, or ``[row: ]verdict (step, semantics): reason``."""
    if as_json:
        doc = verdict.to_dict() if row is None else {"row": row, **verdict.to_dict()}
        return json.dumps(doc)
    head = "" if row is None else f"{row}: "
    return f"{head}{verdict.verdict} (step {verdict.step}, {verdict.semantics}): {verdict.reason}"


def _print(verdict: Verdict, as_json: bool, row: int | None = None) -> None:
    print(_line(verdict, as_json, row))


def _run_pairs(path: Path, args: argparse.Namespace) -> int:
    from ltlkit.workspace import Workspace

    rows = _read_pairs(path)
    workspace: Workspace | None = None
    counts = {"satisfied": 0, "violated": 0, "inconclusive": 0}
    emit: Any = print
    note: Any = None  # stderr lines: plain print, or through the bar
    show = args.progress or (bars_enabled() and len(rows) >= _PROGRESS_MIN)
    with progress_lines():  # where no bar can be drawn: a few plain lines on stderr instead
        bar: Progress[Any] = progress(total=len(rows), desc=f"checking {path.name}",
                                      unit="pair", enabled=show, leave=True)
        if bar.is_bar:
            from tqdm import tqdm

            emit = functools.partial(tqdm.write, file=sys.stdout)  # clears and redraws the bar
            note = functools.partial(tqdm.write, file=sys.stderr)
        with bar:
            for number, row in rows:
                where = f"{path} {'line' if path.suffix.lower() != '.csv' else 'row'} {number}"
                formula = _pair_formula(where, row)
                source = _pair_source(path, where, row)
                try:
                    if workspace is None and isinstance(source, Path):
                        workspace = Workspace.resolve(args.workspace)
                    checked = check_source(formula, source, workspace=workspace or args.workspace,
                                           semantics=args.semantics, strict=args.strict)
                except LtlkitError as exc:
                    raise DataError(f"{where}: {exc}") from None
                for message in checked.warnings:
                    warn(f"{where}: {message}", write=note)
                counts[checked.verdict.verdict] += 1
                emit(_line(checked.verdict, args.json, row=number))
                bar.update()
    total = sum(counts.values())
    if args.json:
        print(json.dumps({"summary": {"pairs": total, **counts}}))
    else:
        print(f"{total} pairs: {counts['satisfied']} satisfied, {counts['violated']} violated, "
              f"{counts['inconclusive']} inconclusive")
    return 0 if counts["satisfied"] == total else 1


def _run_many(path: Path, args: argparse.Namespace) -> int:
    """``--pairs FILE|DIR`` through :func:`ltlkit.check_many`: rows to the report (or stdout),
    then the summary; exit 2 when some pair could not be checked (each named in its row)."""
    from ltlkit.batch import check_many
    from ltlkit.cli._common import Input, Output, check_outputs, workspace_input

    if args.address and args.engine != "ray":
        raise DataError("--address goes with --engine ray")
    if args.report:
        check_outputs(Output("--report", args.report, (".jsonl", ".csv")),
                      inputs=[Input("--pairs", path, folder=path.is_dir()),
                              workspace_input(args.workspace)])
    show = args.progress or bars_enabled()
    with progress_lines():
        result = check_many(path, engine=args.engine or "local", address=args.address,
                            report=args.report, workspace=args.workspace,
                            semantics=args.semantics, strict=args.strict,
                            batch_size=args.batch_size, progress=show)
    if not args.report:
        for row in result.rows:
            print(json.dumps(row) if args.json else _row_line(row))
    counts = result.counts
    total = len(result.rows)
    if args.json:
        print(json.dumps({"summary": {"pairs": total, **counts, "checked": result.checked,
                                      "skipped": result.skipped}}))
    else:
        print(f"{total} pairs: {counts['satisfied']} satisfied, {counts['violated']} violated, "
              f"{counts['inconclusive']} inconclusive, {counts['error']} not checked "
              f"({result.checked} checked now, {result.skipped} already in the report)")
    for row in result.errors[:_ERRORS_SHOWN]:
        print(f"ltlkit: error: {row['error']}", file=sys.stderr)
    if counts["error"]:
        more = counts["error"] - _ERRORS_SHOWN
        print(f"ltlkit: error: {counts['error']} pair(s) could not be checked"
              + (f" ({more} more in the report)" if more > 0 and args.report else ""),
              file=sys.stderr)
        return 2
    return 0 if counts["satisfied"] == total else 1


_ERRORS_SHOWN = 5  # bad pairs named on stderr; all are in their rows


def _row_line(row: dict[str, Any]) -> str:
    if row.get("error"):
        return f"{row['key']}: error: {row['error']}"
    return f"{row['key']}: {row['verdict']} (step {row['step']}, {row['semantics']}): " \
        f"{row['reason']}"
