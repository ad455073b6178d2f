"""The work of one batch task of :func:`ltlkit.check_many`: pairs in, report rows out.

The pairs of a task are grouped by formula; each formula is compiled once per process
(:class:`~ltlkit.monitor.Monitor` caches compilations) and all its traces go through one
:meth:`Monitor.check_batch <ltlkit.monitor.Monitor.check_batch>` call (padded to the longest
trace of a sub-batch), then each verdict gets the reason :func:`ltlkit.check` would give.
Verdicts are the ones ``ltlkit check`` gives pair by pair (tests hold this). A pair that cannot
be checked (an unreadable file, a bad formula, a loop under finite semantics) becomes a row
with its ``error``; it never stops the task.
"""
from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ltlkit._monitor_text import loop_refused, reason_text, unknown_aps_message
from ltlkit._types import Semantics
from ltlkit.errors import DataError, FormulaError, LtlkitError, TraceError
from ltlkit.monitor import _NAMES, Monitor, Verdict

__all__ = ["CheckOptions", "Pair", "check_chunk", "error_row", "verdict_row"]

_CELLS = 1 << 22  # at most this many padded valuation cells (bool) in one check_batch call


@dataclass(frozen=True)
class Pair:
    """One pair to check: a unique ``key`` (the report's row id, e.g. ``"pairs.csv:3"``),
    the ``formula`` text, the ``source`` (a Path to a trajectory or trace file, a list of lists
    of true propositions, or a :class:`~ltlkit.trajectory.Trace`), ``where`` it came from (for
    messages), a ``digest`` of what it is (a re-run skips a reported key only when its digest
    is the same) and ``error``: why the row could not be read (then nothing is checked)."""

    key: str
    formula: str
    source: Any
    where: str
    digest: str
    error: str | None = None
    #: a pairs-file row whose source is read by the worker (``source`` is then its file):
    #: the driver only groups the rows, so parsing inline traces scales with the workers
    fields: dict[str, Any] | None = None


@dataclass(frozen=True)
class CheckOptions:
    """How every pair is checked: the workspace labelling trajectory points (a name, a file,
    or a :class:`~ltlkit.workspace.Workspace`), the semantics, and whether a trace
    proposition the formula does not use is an error (``strict``) or a warning."""

    workspace: Any = "kitchen"
    semantics: Semantics = "finite"
    strict: bool = False


def _base(pair: Pair) -> dict[str, Any]:
    source = pair.source
    if pair.fields is not None:
        given = pair.fields.get("trajectory")
        source = given if given not in (None, "") else None
    text = str(source) if isinstance(source, (str, Path)) else "(inline)"
    return {"key": pair.key, "digest": pair.digest, "formula": pair.formula, "source": text}


def error_row(pair: Pair, message: str) -> dict[str, Any]:
    """The report row of a pair that could not be checked."""
    return {**_base(pair), "verdict": None, "ok": None, "error": message}


def verdict_row(pair: Pair, verdict: Verdict, warnings: Sequence[str]) -> dict[str, Any]:
    """The report row of a checked pair (the verdict's fields, its warnings, no error)."""
    doc = verdict.to_dict()
    doc.pop("formula")
    return {**_base(pair), **doc, "warnings": list(warnings), "error": None}


class _Named(DataError):
    """A row's error whose message already names the file and row."""


@dataclass
class _Item:
    pair: Pair
    vals: np.ndarray                     # (T, n_ap) bool in the monitor's aps order
    where: Callable[[int], str] | None   # how the reason names a step (points, regions)
    loop: int | None
    warnings: tuple[str, ...]


def check_chunk(pairs: Sequence[Pair], options: CheckOptions) -> list[dict[str, Any]]:
    """Report rows for ``pairs`` (one per pair, in the order given)."""
    rows: dict[str, dict[str, Any]] = {}
    groups: dict[str, list[Pair]] = {}
    for pair in pairs:
        if pair.error is not None:
            rows[pair.key] = error_row(pair, pair.error)
        else:
            groups.setdefault(pair.formula, []).append(pair)
    workspace: list[Any] = []  # resolved once, on the first trajectory
    for group in groups.values():
        # one monitor for the pairs labelled through the workspace, one for trace pairs
        monitors: dict[bool, Monitor] = {}
        items: dict[bool, list[_Item]] = {}
        for pair in group:
            try:
                labelled, item = _prepare(pair, options, workspace, monitors)
            except _Named as exc:
                rows[pair.key] = error_row(pair, str(exc))
                continue
            except LtlkitError as exc:
                rows[pair.key] = error_row(pair, f"{pair.where}: {exc}")
                continue
            items.setdefault(labelled, []).append(item)
        for labelled, kind in items.items():
            for item, verdict in zip(kind, batch_verdicts(monitors[labelled], kind),
                                     strict=True):
                rows[item.pair.key] = verdict_row(item.pair, verdict, item.warnings)
    return [rows[p.key] for p in pairs]


def _monitor(formula: str, semantics: Semantics, ws: Any, monitors: dict[bool, Monitor]
             ) -> Monitor:
    """The pair's monitor (over the workspace's propositions when ``ws``), made once."""
    if (ws is not None) in monitors:
        return monitors[ws is not None]
    try:
        monitors[ws is not None] = Monitor(formula, semantics,
                                           aps=None if ws is None else ws.aps)
        return monitors[ws is not None]
    except FormulaError as exc:
        if ws is None:
            raise
        raise FormulaError(f"{exc} (workspace {ws.name!r})") from None


def _prepare(pair: Pair, options: CheckOptions, workspace: list[Any],
             monitors: dict[bool, Monitor]) -> tuple[bool, _Item]:
    """Whether the pair is labelled through the workspace, and its valuations, as
    :func:`ltlkit.check` reads them."""
    from ltlkit._pairs import load_source, pair_source
    from ltlkit.trajectory import Trace, Trajectory
    from ltlkit.workspace import Workspace

    source = pair.source
    if pair.fields is not None:  # the row's own messages name the file and row already
        try:
            source = pair_source(pair.source, pair.where, pair.fields)
        except DataError as exc:
            raise _Named(str(exc)) from None
    data = load_source(source) if isinstance(source, Path) else source
    if isinstance(data, list):
        data = Trace.from_sets(data)
    notes: tuple[str, ...] = ()
    where: Callable[[int], str] | None = None
    if isinstance(data, Trajectory):
        if not workspace:
            ws = options.workspace
            workspace.append(ws if isinstance(ws, Workspace) else Workspace.resolve(ws))
        ws = workspace[0]
        try:
            trace = Trace.from_trajectory(data, ws)
        except LtlkitError as exc:  # e.g. a 3-D file, a 2-D workspace
            raise type(exc)(f"{source}: {exc}" if isinstance(source, Path) else str(exc)) \
                from None
        monitor = _monitor(pair.formula, options.semantics, ws, monitors)
        points = data.points

        def where(step: int) -> str:
            return f"step {step}, {ws.describe(points[step])}"
    elif isinstance(data, Trace):
        monitor = _monitor(pair.formula, options.semantics, None, monitors)
        trace, notes = _screen(monitor, data, options.strict)
    else:
        raise DataError(f"expected a trajectory or trace, got {type(data).__name__}")
    vals, _, loop = monitor._valuations(trace, strict=options.strict)
    if loop is not None and options.semantics != "lasso":
        raise TraceError(loop_refused(options.semantics, loop, "the trace"))
    return where is not None, _Item(pair, vals, where, loop, notes)


def _screen(monitor: Monitor, trace: Any, strict: bool) -> tuple[Any, tuple[str, ...]]:
    """The trace without the propositions the formula does not use, and the warning about
    them (TraceError when ``strict``), as ``ltlkit check`` screens a trace file."""
    from ltlkit.trajectory import Trace

    message = unknown_aps_message(trace, monitor.aps, monitor.formula, strict=strict)
    if message is None:
        return trace, ()
    if strict:
        raise TraceError(f"{message} (--strict)")
    kept = tuple(a for a in trace.aps if a in monitor.aps)
    return Trace(kept, trace.columns(kept), source=trace.source, loop=trace.loop), (message,)


def batch_verdicts(monitor: Monitor, items: Sequence[_Item]) -> list[Verdict]:
    """The verdict of each item, from as few :meth:`Monitor.check_batch` calls as the cell
    bound allows (items sorted by length so that padding stays small)."""
    from ltlkit._spot.automata import uses_next

    note = monitor.semantics == "finite" and uses_next(monitor.formula)
    n = len(monitor.aps)
    order = sorted(range(len(items)), key=lambda i: items[i].vals.shape[0])
    out: list[Verdict | None] = [None] * len(items)
    start = 0
    while start < len(order):
        stop = start + 1  # grow the sub-batch while the padded array stays under the bound
        while (stop < len(order)
               and (stop + 1 - start) * items[order[stop]].vals.shape[0] * max(n, 1) <= _CELLS):
            stop += 1
        chosen = [items[i] for i in order[start:stop]]
        for i, verdict in zip(order[start:stop], _verdicts(monitor, chosen, note), strict=True):
            out[i] = verdict
        start = stop
    return [v for v in out if v is not None]


def _verdicts(monitor: Monitor, items: Sequence[_Item], note: bool) -> list[Verdict]:
    lens = np.array([it.vals.shape[0] for it in items], dtype=np.int64)    # (B,)
    vals = np.zeros((len(items), int(lens.max()), len(monitor.aps)), dtype=bool)  # (B, T, n)
    for b, it in enumerate(items):
        vals[b, :lens[b]] = it.vals
    loops = None
    if any(it.loop is not None for it in items):
        loops = np.array([-1 if it.loop is None else it.loop for it in items], dtype=np.int64)
    batch = monitor.check_batch(vals, lens, loops=loops)
    verdicts = []
    for b, it in enumerate(items):
        code, step, T = int(batch.codes[b]), int(batch.steps[b]), int(lens[b])
        lap = int(batch.laps[b]) if batch.laps.size else 0
        valuation = frozenset(a for a, v in zip(monitor.aps, it.vals[step], strict=True) if v)
        at = f"step {step}" if it.where is None else it.where(step)
        reason = reason_text(monitor.semantics, code, bool(batch.decided[b]), at, valuation,
                             monitor.formula, note_next=note, loop=it.loop, length=T,
                             step=step, lap=lap)
        verdicts.append(Verdict(verdict=_NAMES[code], semantics=monitor.semantics, step=step,
                                valuation=valuation, reason=reason, formula=monitor.formula,
                                length=T, loop=it.loop, lap=lap))
    return verdicts

