"""Checking many pairs of a formula and a trajectory or trace: :func:`check_many`.

Two engines run the same batch task (:func:`ltlkit._batch_check.check_chunk`), so their
verdicts are the same: ``local`` runs the batches one after another in this process, ``ray``
runs them as Ray tasks on a cluster (a local one started for the call, or the one at
``address``; see docs/distributed.md). Pairs are grouped by formula and cut into batches of at
most ``batch_size`` pairs of one formula, so a worker compiles a formula once and checks the
whole batch with one :meth:`Monitor.check_batch <ltlkit.monitor.Monitor.check_batch>` call.

With a ``report`` (``.jsonl`` or ``.csv``, see :mod:`ltlkit._batch_report`) each batch's rows
are appended and flushed as the batch finishes, and a re-run with the same report checks only
the pairs not yet in it: an interrupted run resumes. A pair that cannot be checked (an
unreadable file, a bad formula, a malformed row) is reported in its row with its ``error``; a
Ray task that fails (its worker killed, say) is retried ``retries`` times, and if it still
fails, its pairs are reported with that error (and checked again by the next re-run).

Ray is imported only by the ``ray`` engine (``pip install 'ltlkit[distributed]'``).
"""
from __future__ import annotations

import hashlib
import json
import logging
from collections.abc import Iterable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, Literal, get_args

from ltlkit._batch_check import CheckOptions, Pair, check_chunk, error_row
from ltlkit._batch_report import Report, collect
from ltlkit._pairs import PAIRS_SUFFIXES, pair_formula, pairs_files, read_pairs, where
from ltlkit._progress import Progress
from ltlkit._progress import progress as _progress
from ltlkit._ray import Failed, run_chunks
from ltlkit._types import Semantics
from ltlkit.errors import ConfigError, DataError

if TYPE_CHECKING:  # pragma: no cover
    from ltlkit.workspace import Workspace

__all__ = ["CheckManyResult", "Engine", "check_many", "read_pairs_input"]

log = logging.getLogger(__name__)

Engine = Literal["local", "ray"]


@dataclass(frozen=True)
class CheckManyResult:
    """What :func:`check_many` found: ``rows`` (one per pair, in the pairs' order; the
    columns of :data:`ltlkit._batch_report.COLUMNS`), how many pairs this call ``checked``
    and how many it ``skipped`` (already in the report)."""

    rows: list[dict[str, Any]]
    checked: int
    skipped: int

    @property
    def counts(self) -> dict[str, int]:
        """Pairs by outcome: satisfied, violated, inconclusive, error."""
        out = {"satisfied": 0, "violated": 0, "inconclusive": 0, "error": 0}
        for row in self.rows:
            out["error" if row.get("error") else str(row["verdict"])] += 1
        return out

    @property
    def errors(self) -> list[dict[str, Any]]:
        """The rows of the pairs that could not be checked."""
        return [r for r in self.rows if r.get("error")]


def check_many(pairs: str | Path | Iterable[tuple[str, Any]], *, engine: Engine = "local",
               address: str | None = None, report: str | Path | None = None,
               workspace: str | Workspace = "kitchen", semantics: Semantics = "finite",
               strict: bool = False, batch_size: int = 1000, retries: int = 3,
               runtime_env: dict[str, Any] | None = None,
               progress: bool = False) -> CheckManyResult:
    """Check many (formula, trajectory or trace) pairs; see the module docstring.

    ``pairs``: a pairs file or folder (see :mod:`ltlkit._pairs`: CSV or JSON Lines rows with
    ``formula`` and ``trajectory`` or ``trace``), or ``(formula, source)`` tuples with
    ``source`` a trajectory/trace file path, a list of lists of true propositions or a
    :class:`~ltlkit.trajectory.Trace` (keys ``"0"``, ``"1"``, ... by position). ``engine``:
    ``"local"`` or ``"ray"``; ``address``: the Ray cluster to join (None: the one this process
    is connected to, else ``RAY_ADDRESS``, else a new local one, shut down at the end);
    ``runtime_env``: Ray's runtime environment for the workers (e.g. ``{"pip": ["ltlkit"]}``).
    ``report``: a ``.jsonl`` or ``.csv`` file the rows are appended to as batches finish,
    and from which a re-run resumes. Raises DataError / ConfigError for bad arguments, a
    report written for other pairs, or an unreachable cluster; never for a bad pair.
    """
    if engine not in get_args(Engine):
        raise ConfigError(f"engine must be one of {get_args(Engine)}, got {engine!r}")
    if semantics not in get_args(Semantics):
        raise ConfigError(f"semantics must be one of {get_args(Semantics)}, got {semantics!r}")
    if not (isinstance(batch_size, int) and batch_size >= 1):
        raise ConfigError(f"batch_size must be an integer >= 1, got {batch_size!r}")
    if not (isinstance(retries, int) and retries >= 0):
        raise ConfigError(f"retries must be an integer >= 0, got {retries!r}")
    options = CheckOptions(workspace=workspace, semantics=semantics, strict=strict)
    context = _digest_context(options)
    if isinstance(pairs, (str, Path)):
        items = read_pairs_input(Path(pairs), context)
        inputs = pairs_files(Path(pairs))
    else:
        items = [_given_pair(i, pair, context) for i, pair in enumerate(pairs)]
        inputs = []
    done: dict[str, dict[str, Any]] = {}
    sink = None
    if report is not None:
        _refuse_input(Path(report), Path(pairs) if isinstance(pairs, (str, Path)) else None,
                      inputs)
        sink = Report(report)
        done = sink.done(items, "pair", "formula, source, semantics, workspace, strict")
    todo = [p for p in items if p.key not in done]
    results = dict(done)
    bar: Progress[Any] = _progress(total=len(todo), desc="checking pairs", unit="pair",
                                   enabled=progress, leave=True)
    collect(_run(todo, options, engine, address, batch_size, retries, runtime_env), sink,
            results, bar)
    return CheckManyResult(rows=[results[p.key] for p in items], checked=len(todo),
                           skipped=len(items) - len(todo))


def _digest_context(options: CheckOptions) -> list[Any]:
    ws = options.workspace
    return [options.semantics, ws if isinstance(ws, str) else getattr(ws, "name", str(ws)),
            options.strict]


def _digest(formula: Any, source: Any, context: list[Any]) -> str:
    text = json.dumps([formula, source, *context], sort_keys=True, default=str)
    return hashlib.sha256(text.encode("utf-8")).hexdigest()[:16]


def read_pairs_input(path: Path, context: Sequence[Any] = ()) -> list[Pair]:
    """The pairs of a pairs file or folder, a malformed row becoming a Pair with its
    ``error`` (DataError only when a file cannot be read at all). Keys are
    ``<file name>:<row>``."""
    items = []
    for file in pairs_files(path):
        for number, fields in read_pairs(file, lenient=True):
            key, at = f"{file.name}:{number}", where(file, number)
            if isinstance(fields, DataError):
                items.append(Pair(key, "", None, at, "", error=str(fields)))
                continue
            raw = [fields.get("trajectory"), fields.get("trace")]
            try:
                formula = pair_formula(at, fields)
            except DataError as exc:
                items.append(Pair(key, str(fields.get("formula") or ""), None, at, "",
                                  error=str(exc)))
                continue
            # the source is read where the pair is checked (pair_source in the batch task)
            items.append(Pair(key, formula, file, at, _digest(formula, raw, [*context]),
                              fields={"trajectory": raw[0], "trace": raw[1]}))
    return items


def _given_pair(index: int, pair: Any, context: list[Any]) -> Pair:
    """A ``(formula, source)`` tuple given in Python as a Pair keyed by its position."""
    from ltlkit.trajectory import Trace

    key, at = str(index), f"pair {index}"
    if not (isinstance(pair, tuple) and len(pair) == 2):
        return Pair(key, "", None, at, "", error=f"{at}: expected a (formula, source) tuple, "
                    f"got {type(pair).__name__}")
    formula, source = pair
    if isinstance(source, str):
        source = Path(source)
    described = source.to_word() if isinstance(source, Trace) else source
    if not isinstance(formula, str) or not formula.strip():
        return Pair(key, str(formula), source, at, "",
                    error=f"{at}: the formula must be non-empty text, got {formula!r}")
    return Pair(key, formula, source, at, _digest(formula, described, context))


def _refuse_input(report: Path, given: Path | None, inputs: Sequence[Path]) -> None:
    """DataError when the report would overwrite a pairs file, or be read as one."""
    for path in inputs:
        if report.exists() and report.resolve() == path.resolve():
            raise DataError(f"report {report} is the pairs file {path}: give another report")
    if (given is not None and given.is_dir() and report.suffix.lower() in PAIRS_SUFFIXES
            and report.resolve().parent == given.resolve()):
        raise DataError(f"report {report} is inside the pairs folder {given}, where it would "
                        "be read as pairs: write it elsewhere")


def _batches(items: Sequence[Pair], batch_size: int) -> list[list[Pair]]:
    """Batches of at most ``batch_size`` pairs of one formula (formulas in first-seen order;
    rows that could not be read form batches of their own)."""
    groups: dict[str, list[Pair]] = {}
    bad: list[Pair] = []
    for pair in items:
        if pair.error is not None:
            bad.append(pair)
        else:
            groups.setdefault(pair.formula, []).append(pair)
    out = [g[i:i + batch_size] for g in groups.values() for i in range(0, len(g), batch_size)]
    return out + [bad[i:i + batch_size] for i in range(0, len(bad), batch_size)]


def _run(items: Sequence[Pair], options: CheckOptions, engine: Engine, address: str | None,
         batch_size: int, retries: int, runtime_env: dict[str, Any] | None
         ) -> Iterator[list[dict[str, Any]]]:
    """Each batch's rows, as batches finish."""
    batches = _batches(items, batch_size)
    if engine == "local":
        for batch in batches:
            yield check_chunk(batch, options)
        return
    yield from _ray_run(batches, options, address, retries, runtime_env)


def _ray_run(batches: list[list[Pair]], options: CheckOptions, address: str | None,
             retries: int, runtime_env: dict[str, Any] | None
             ) -> Iterator[list[dict[str, Any]]]:
    """The batches as Ray tasks (:func:`ltlkit._ray.run_chunks`), rows as each finishes; a
    batch whose task failed every try has its pairs reported with that error."""
    for index, rows in run_chunks(check_chunk, batches, options, address=address,
                                  retries=retries, runtime_env=runtime_env):
        if isinstance(rows, Failed):
            batch = batches[index]
            log.warning("a batch of %d pairs failed: %s", len(batch), rows)
            rows = [error_row(p, f"{p.where}: the batch task {rows}") for p in batch]
        yield rows
