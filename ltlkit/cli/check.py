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

from ltlkit import _io
from ltlkit._io import prefixed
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
    p.add_argument("--pairs", metavar="FILE", help="batch: CSV or JSON Lines of formula + "
                   "trajectory/trace rows")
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
        return _run_pairs(Path(args.pairs), args)
    if not (args.formula and args.trajectory):
        raise DataError("give FORMULA and TRAJECTORY (or --pairs FILE)")
    checked = check_source(read_formula(args.formula), Path(args.trajectory),
                           workspace=args.workspace, semantics=args.semantics,
                           strict=args.strict)
    for message in checked.warnings:
        warn(message)
    _print(checked.verdict, args.json)
    return 0 if checked.verdict.ok else 1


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


def load_source(path: Path) -> Trace | Trajectory:
    """A Trace (trace files) or Trajectory (trajectory files), told apart by content."""
    from ltlkit.trajectory import Trace, Trajectory

    if not path.is_file():
        raise TrajectoryError(f"{path}: no such file")
    suffix = path.suffix.lower()
    if suffix == ".json":
        try:
            doc = _io.loads_json(_io.read_text(path, TrajectoryError), TrajectoryError)
        except TrajectoryError as exc:
            raise TrajectoryError(f"{path}: not valid JSON ({exc})") from None
        return Trace.load(path) if _is_trace_doc(doc) else Trajectory.load(path)
    if suffix == ".word":
        return Trace.load(path)
    if suffix == ".csv":
        try:  # the first record that is not a comment (such as '# loop: 3'; BOM dropped:
            # Excel exports); a malformed one names its line
            text = _io.read_text(path, TrajectoryError)
            records = (cells for _, cells in _io.csv_records(text, TrajectoryError)
                       if cells and not cells[0].lstrip().startswith("#"))
            header = next(records, [])
        except TrajectoryError as exc:
            raise TrajectoryError(_io.prefixed(path, exc)) from None
        names = {h.strip().lower() for h in header}
        return Trajectory.load(path) if names and names <= {"x", "y", "z", "t"} \
            else Trace.load(path)
    return Trajectory.load(path)


def _is_trace_doc(doc: Any) -> bool:
    """A trace document: ``{"trace": ...}``, a Spot word (a string), ``[]``, ``[[], ...]``, or
    a list whose elements
    (steps, and the items of list steps) hold at least as many strings as numbers -- so a
    malformed trace such as ``[["stove"], "bowl"]`` or ``[["stove"], [3]]`` reaches
    :meth:`Trace.load` and its message, while ``[[0.1, 0.1], [0.2, "y"]]`` stays a trajectory."""
    if isinstance(doc, dict):
        return "trace" in doc
    if isinstance(doc, str):
        return True
    if not isinstance(doc, list):
        return False
    leaves = [a for step in doc for a in (step if isinstance(step, list) else [step])]
    strings = sum(isinstance(a, str) for a in leaves)
    numbers = sum(isinstance(a, (int, float)) and not isinstance(a, bool) for a in leaves)
    return strings >= numbers if strings else not leaves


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


def _read_pairs(path: Path) -> list[tuple[int, dict[str, Any]]]:
    """Rows ``(number, fields)``: CSV rows numbered from 1 after the header, JSON Lines by
    line."""
    try:
        text = path.read_text(encoding="utf-8-sig")  # a BOM (Excel export) is not a header
    except (OSError, UnicodeDecodeError) as exc:
        reason = exc.strerror if isinstance(exc, OSError) else f"not UTF-8: {exc.reason}"
        raise DataError(f"{path}: cannot read pairs file ({reason})") from None
    rows: list[tuple[int, dict[str, Any]]] = []
    if path.suffix.lower() in (".jsonl", ".ndjson", ".json"):
        for number, line in enumerate(text.splitlines(), start=1):
            if not line.strip():
                continue
            try:
                doc = _io.loads_json(line, DataError)  # a key given twice is refused
            except DataError as exc:
                raise DataError(f"{path} line {number}: not valid JSON ({exc})") from None
            if not isinstance(doc, dict):
                raise DataError(f"{path} line {number}: expected a JSON object")
            rows.append((number, doc))
    else:
        rows = _csv_pairs(path, text)
    if not rows:
        raise DataError(f"{path}: no pairs")
    return rows


def _csv_pairs(path: Path, text: str) -> list[tuple[int, dict[str, Any]]]:
    """CSV rows as :class:`csv.DictReader` reads them (blank lines skipped, missing fields
    None), numbered from 1 after the header; a malformed record names its line and column."""
    records = (r for _, r in _io.csv_records(text, DataError) if r)
    try:
        header = next(records, [])
        rows = []
        for number, cells in enumerate(records, start=1):
            if len(cells) > len(header):
                raise DataError(f"{path} row {number}: {len(cells) - len(header)} more "
                                f"field(s) than the header {header} (quote a formula with "
                                "commas)")
            fields = {**dict.fromkeys(header), **dict(zip(header, cells, strict=False))}
            rows.append((number, fields))
    except DataError as exc:
        raise DataError(_io.prefixed(path, exc)) from None
    return rows


def _given(value: Any) -> bool:
    return value not in (None, "")


def _pair_formula(where: str, row: dict[str, Any]) -> str:
    formula = row.get("formula")
    if not _given(formula):
        raise DataError(f"{where}: missing column 'formula'")
    if not isinstance(formula, str):
        raise DataError(f"{where}, column 'formula': not a string: {formula!r}")
    if not formula.strip():
        raise DataError(f"{where}: missing column 'formula' (the value is blank)")
    return formula


def _pair_source(path: Path, where: str, row: dict[str, Any]) -> Path | list | Trace:
    trajectory, trace = row.get("trajectory"), row.get("trace")
    if _given(trajectory) and _given(trace):
        raise DataError(f"{where}: both 'trajectory' and 'trace' given (ambiguous); give one")
    if _given(trajectory):
        source = Path(str(trajectory))
        return source if source.is_absolute() else path.parent / source
    if not _given(trace):
        raise DataError(f"{where}: missing column 'trajectory' or 'trace'")
    if isinstance(trace, str):
        if not trace.lstrip().startswith(("[", "{", '"')):  # not JSON: a Spot word
            return _word(where, trace)
        try:
            trace = _io.loads_json(trace, DataError)  # nesting too deep is a DataError too
        except DataError as exc:
            raise DataError(f"{where}, column 'trace': not valid JSON ({exc})") from None
        if isinstance(trace, str):
            return _word(where, trace)
    if not isinstance(trace, list):
        raise DataError(f"{where}, column 'trace': expected a list of lists of propositions "
                        "or a Spot word")
    return trace


def _word(where: str, text: str) -> Trace:
    """A pairs row's ``trace`` given as a Spot word (``a; cycle{b}``)."""
    from ltlkit.trajectory import Trace

    try:
        return Trace.from_word(text)
    except TraceError as exc:
        raise DataError(f"{where}, column 'trace': {exc}") from None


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
