"""Generating for many rows: :func:`generate_many` (``ltlkit generate --batch FILE``).

A *batch file* is a CSV file (a header row) or a JSON Lines file (``.jsonl``, ``.ndjson``,
``.json``) whose rows have ``instruction`` or ``formula`` (one of them), and optionally ``id``
(the row's key in the report; default ``<file name>:<row>``), ``seed`` (an integer; default
derived from the batch ``seed`` and the key, so a row's draw does not depend on the rows
around it), ``start`` (``X,Y``; default the batch's), and, with an ``instruction``,
``gesture`` (a ``.npy`` or ``.json`` keypoints file, relative to the batch file's folder: the
pointing that resolves "this one", as ``generate(gesture=)``) and ``session`` (an id: the rows
of one session, in the file's order, are read one after the other, each instruction after the
session's earlier ones and their gestures, as ``generate(session=)``; the batch's workspace
throughout; ``GenerateOptions.session_start``, ``--session-start``, says where a session's
first row stands in the storyline). Other columns are ignored.

Each row gets one report row (:data:`GENERATE`), in the batch's order: ``certified`` true with
the certificate's fields, the trajectory's ``points`` and where it came from (``source``), or
``certified`` false with the ``reason`` (what each stage found), or an ``error`` naming the file,
line and field when the row itself is bad. A bad row never stops the batch. Rows run in chunks
of ``batch_size`` through one task (:func:`generate_chunk`), in this process (``local``) or as
Ray tasks (``ray``); each row is generated from its own seed with one torch thread, so both
engines give the same rows. With a ``report`` (``.jsonl`` / ``.csv``,
:mod:`ltlkit._batch_report`) rows are appended as chunks finish and a re-run resumes: rows
already in it (certified or not) are skipped, error rows are generated again.
"""
from __future__ import annotations

import contextlib
import hashlib
import importlib
import json
import logging
import sys
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal, get_args

from ltlkit._batch_report import Report, Schema, collect
from ltlkit._pairs import read_pairs, where
from ltlkit._progress import Progress
from ltlkit._progress import progress as _progress
from ltlkit._ray import Failed, run_chunks
from ltlkit._types import Semantics
from ltlkit.errors import (
    ConfigError,
    DataError,
    FormulaError,
    FormulaSyntaxError,
    GroundingError,
    InfeasibleError,
    LtlkitError,
)
from ltlkit.generation import _check_settings, _resolve_model, generate
from ltlkit.workspace import Workspace, validate_start

__all__ = ["GENERATE", "GenerateManyResult", "GenerateOptions", "GenerateRow",
           "generate_chunk", "generate_many", "read_batch"]

log = logging.getLogger(__name__)

Engine = Literal["local", "ray"]

#: the report's columns: the row, what generated it, the certificate's verdict and bounds
GENERATE = Schema(
    ("key", "digest", "id", "seed", "instruction", "formula", "formula_source", "task",
     "certified", "source", "verdict", "semantics", "step", "max_speed", "max_accel",
     "blend_weight", "displacement", "counts", "certificate", "points", "reason", "error"),
    ints=("seed", "step"), floats=("max_speed", "max_accel", "blend_weight", "displacement"),
    bools=("certified",), json=("counts", "certificate", "points"))


@dataclass(frozen=True)
class GenerateOptions:
    """What every row shares (:func:`ltlkit.generate`'s keywords): ``model`` a run folder,
    None (the cached run, else the planner alone) or a model object."""

    workspace: Any = "kitchen"
    start: tuple[float, ...] | str = (0.1, 0.1)  # checked by generate_many before any row
    n_samples: int = 16
    vmax: float = 1.0
    amax: float = 4.0
    dt: float = 0.1
    semantics: Semantics = "finite"
    refine_steps: int = 40
    model: Any = None
    # where the storyline stands at a session's first row (``SessionContext.session_start``):
    # "beginning", "anywhere", or None (the classifier's default, "beginning")
    session_start: Literal["beginning", "anywhere"] | None = None


@dataclass(frozen=True)
class GenerateRow:
    """One row to generate: its ``key``, ``where`` it came from, the text, ``seed``,
    ``start`` (None: the batch's), a ``digest`` of all that, and ``error`` when unreadable."""

    key: str
    where: str
    instruction: str | None = None
    formula: str | None = None
    seed: int = 0
    start: tuple[float, ...] | None = None
    digest: str = ""
    error: str | None = None
    id: str | None = None
    gesture: str | None = None  # the keypoints file (checked when the batch was read)
    session: str | None = None
    # the session's earlier instruction rows: (instruction, keypoints file or None)
    previous: tuple[tuple[str, str | None], ...] = ()


@dataclass(frozen=True)
class GenerateManyResult:
    """``rows`` (one per batch row, in its order), how many this call ``generated`` and
    ``skipped`` (already in the report)."""

    rows: list[dict[str, Any]]
    generated: int
    skipped: int

    @property
    def counts(self) -> dict[str, int]:
        """Rows by outcome: certified, uncertified (no verified trajectory), error."""
        out = {"certified": 0, "uncertified": 0, "error": 0}
        for row in self.rows:
            out["error" if row.get("error") else
                "certified" if row.get("certified") else "uncertified"] += 1
        return out

    @property
    def errors(self) -> list[dict[str, Any]]:
        return [r for r in self.rows if r.get("error")]


def row_seed(base: int, key: str) -> int:
    """The default seed of the row ``key`` in a batch seeded ``base`` (31 bits)."""
    digest = hashlib.sha256(f"{base}\0{key}".encode()).digest()
    return int.from_bytes(digest[:4], "big") >> 1


def _given(value: Any) -> bool:
    return value not in (None, "")


def _seed(raw: Any) -> int | None:
    """A row's ``seed`` cell as an integer in [0, 2**63), else None."""
    if isinstance(raw, str) and raw.strip().isdigit():
        raw = int(raw.strip())
    if isinstance(raw, bool) or not isinstance(raw, int) or not 0 <= raw < 2**63:
        return None
    return raw


def _gesture_file(file: Path, raw: Any) -> tuple[str, str]:
    """The keypoints file of a row's ``gesture`` cell (relative to the batch file's folder)
    and a digest of its bytes; DataError naming the file when it is not readable keypoints."""
    from ltlkit.neural.pointing import read_gesture

    if not isinstance(raw, str):
        raise DataError(f"expected the path of a .npy or .json keypoints file, got {raw!r}")
    path = Path(raw) if Path(raw).is_absolute() else file.parent / raw
    read_gesture(path, what="column 'gesture'")
    return str(path), hashlib.sha256(path.read_bytes()).hexdigest()[:16]


def _parse_row(file: Path, number: int, fields: dict[str, Any], base: int,
               context: list[Any],
               sessions: dict[str, list[tuple[str, str | None]]] | None = None
               ) -> GenerateRow:
    at = where(file, number)
    rid = fields.get("id")
    key = str(rid) if _given(rid) else f"{file.name}:{number}"
    rid_text = str(rid) if _given(rid) else None

    def bad(message: str) -> GenerateRow:
        return GenerateRow(key, at, error=message, id=rid_text)

    text, formula = fields.get("instruction"), fields.get("formula")
    if _given(text) == _given(formula):
        return bad(f"{at}: give 'instruction' or 'formula' (one of them)")
    for name, value in (("instruction", text), ("formula", formula)):
        if _given(value) and (not isinstance(value, str) or not value.strip()):
            return bad(f"{at}, column {name!r}: expected non-empty text, got {value!r}")
    seed = row_seed(base, key) if not _given(fields.get("seed")) else _seed(fields["seed"])
    if seed is None:
        return bad(f"{at}, column 'seed': expected a non-negative integer, got "
                   f"{fields['seed']!r}")
    start = None
    if _given(fields.get("start")):
        raw = fields["start"]
        try:
            parts = raw if isinstance(raw, list) else str(raw).split(",")
            start = tuple(float(v) for v in parts)
        except (TypeError, ValueError):
            return bad(f"{at}, column 'start': expected X,Y, got {raw!r}")
    gesture = gesture_digest = session = None
    for name in ("gesture", "session"):
        if _given(fields.get(name)) and not _given(text):
            return bad(f"{at}, column {name!r}: goes with an 'instruction', not a 'formula'")
    if _given(fields.get("gesture")):
        try:
            gesture, gesture_digest = _gesture_file(file, fields["gesture"])
        except DataError as exc:
            return bad(f"{at}, column 'gesture': {exc}")
    if _given(fields.get("session")):
        session = str(fields["session"])
    earlier = [] if session is None or sessions is None else sessions.setdefault(session, [])
    previous = tuple(earlier)
    doc = json.dumps([text, formula, seed, start, *context, gesture_digest, session,
                      previous], sort_keys=True, default=str)
    if session is not None:
        earlier.append((str(text), gesture))
    return GenerateRow(key, at, text, formula, seed, start,
                       hashlib.sha256(doc.encode()).hexdigest()[:16], id=rid_text,
                       gesture=gesture, session=session, previous=previous)


def read_batch(path: str | Path, *, seed: int = 0, context: Sequence[Any] = ()
               ) -> list[GenerateRow]:
    """The rows of a batch file, a bad row becoming a GenerateRow with its ``error``
    (DataError only when the file cannot be read at all, or holds no row)."""
    file = Path(path)
    if not file.is_file():
        raise DataError(f"{file}: no such batch file")
    rows: list[GenerateRow] = []
    seen: dict[str, str] = {}
    sessions: dict[str, list[tuple[str, str | None]]] = {}  # earlier good rows of each
    for number, fields in read_pairs(file, lenient=True):
        if isinstance(fields, DataError):
            rows.append(GenerateRow(f"{file.name}:{number}", where(file, number),
                                    error=str(fields)))
            continue
        row = _parse_row(file, number, fields, seed, [*context], sessions)
        if row.key in seen:
            row = GenerateRow(f"{file.name}:{number}", row.where,
                              error=f"{row.where}, column 'id': {row.key!r} is the id of "
                                    f"{seen[row.key]} too; ids must be unique")
        seen.setdefault(row.key, row.where)
        rows.append(row)
    return rows


_MODELS: dict[str, Any] = {}  # a process's opened models, by run folder


def _model(model: Any) -> Any:
    """The model object of ``options.model``, opened once per process."""
    if model is not None and not isinstance(model, (str, Path)):
        return model
    name = "" if model is None else str(model)
    if name not in _MODELS:
        _MODELS[name] = _resolve_model(model)
    return _MODELS[name]


@contextlib.contextmanager
def _one_thread(needs_torch: bool) -> Iterator[None]:
    """torch on one thread while the chunk runs (as in a one-CPU Ray task), so sums are
    taken in the same order on both engines; restored afterwards. ``needs_torch``: the chunk
    will use torch (a model, an instruction's embedding), so torch is imported first rather
    than by the first row, which would then run on torch's default threads."""
    if needs_torch and "torch" not in sys.modules:
        with contextlib.suppress(ImportError):  # the neural extra is optional
            importlib.import_module("torch")
    torch = sys.modules.get("torch")
    if torch is None:
        yield
        return
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        yield
    finally:
        torch.set_num_threads(threads)


def _base(row: GenerateRow) -> dict[str, Any]:
    return {"key": row.key, "digest": row.digest, "id": row.id, "seed": row.seed,
            "instruction": row.instruction, "formula": row.formula, "error": None}


def error_row(row: GenerateRow, message: str) -> dict[str, Any]:
    return {**_base(row), "seed": None if row.error else row.seed, "error": message}


def _pointing_and_session(row: GenerateRow, start: Literal["beginning", "anywhere"] | None
                          ) -> tuple[Any, Any]:
    """The row's keypoints (None without a ``gesture``) and its ``SessionContext`` (None
    without a ``session``): the session's earlier instructions and their keypoints, and
    ``start`` its ``session_start``."""
    if row.gesture is None and row.session is None:
        return None, None
    from ltlkit.neural.intent import SessionContext
    from ltlkit.neural.pointing import read_gesture

    gesture = None if row.gesture is None else read_gesture(row.gesture)
    if row.session is None:
        return gesture, None
    return gesture, SessionContext(
        previous_texts=tuple(text for text, _ in row.previous),
        previous_gestures=tuple(None if g is None else read_gesture(g)
                                for _, g in row.previous),
        session_start=start)


def generate_chunk(rows: Sequence[GenerateRow], options: GenerateOptions
                   ) -> list[dict[str, Any]]:
    """Report rows for ``rows`` (one each, in order): the task of both engines."""
    out = []
    model = _model(options.model)
    uses_torch = model is not None or any(r.instruction for r in rows if r.error is None)
    with _one_thread(uses_torch):
        for row in rows:
            if row.error is not None:
                out.append(error_row(row, row.error))
                continue
            try:
                gesture, session = _pointing_and_session(row, options.session_start)
                g = generate(row.instruction, formula=row.formula,
                             workspace=options.workspace, start=row.start or options.start,
                             n_samples=options.n_samples, vmax=options.vmax,
                             amax=options.amax, dt=options.dt, semantics=options.semantics,
                             model=model, refine_steps=options.refine_steps,
                             seed=row.seed, gesture=gesture, session=session)
            except InfeasibleError as exc:
                reasons = "; ".join(r.splitlines()[0] for r in exc.reasons)
                out.append({**_base(row), "certified": False,
                            "reason": f"{str(exc).splitlines()[0]}"
                                      + (f" [{reasons}]" if reasons else "")})
                continue
            except (FormulaError, FormulaSyntaxError, GroundingError) as exc:  # the row's text
                column = "formula" if row.formula is not None else "instruction"
                out.append(error_row(row, f"{row.where}, column {column!r}: {exc}"))
                continue
            except ConfigError as exc:  # the row's start (the shared settings are checked)
                where = f"{row.where}, column 'start'" if row.start is not None else row.where
                out.append(error_row(row, f"{where}: {exc}"))
                continue
            except LtlkitError as exc:
                out.append(error_row(row, f"{row.where}: {exc}"))
                continue
            cert = g.certificate
            out.append({**_base(row), "formula": str(g.formula),
                        "formula_source": g.formula_source, "task": g.task,
                        "certified": bool(cert.ok), "source": g.source,
                        "verdict": cert.verdict, "semantics": cert.semantics,
                        "step": cert.step, "max_speed": cert.max_speed,
                        "max_accel": cert.max_accel, "blend_weight": g.blend_weight,
                        "displacement": g.displacement, "counts": dict(g.counts),
                        "certificate": cert.to_dict(),
                        "points": g.trajectory.points.tolist(), "reason": None})
    return [{c: r.get(c) for c in GENERATE.columns} for r in out]  # every column, in order


def generate_many(batch: str | Path, *, engine: Engine = "local", address: str | None = None,
                  report: str | Path | None = None, seed: int = 0, batch_size: int = 1,
                  retries: int = 3, options: GenerateOptions | None = None,
                  progress: bool = False) -> GenerateManyResult:
    """Generate for every row of a batch file (see the module docstring); rows in the batch's
    order. Raises DataError / ConfigError for bad arguments, an unreadable batch file, a
    report written for other rows or an unreachable cluster; never for a bad row."""
    if engine not in get_args(Engine):
        raise ConfigError(f"engine must be one of {get_args(Engine)}, got {engine!r}")
    if not (isinstance(batch_size, int) and batch_size >= 1):
        raise ConfigError(f"batch_size must be an integer >= 1, got {batch_size!r}")
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise ConfigError(f"seed must be a non-negative integer, got {seed!r}")
    opts = options or GenerateOptions()
    if opts.session_start not in (None, "beginning", "anywhere"):
        raise ConfigError(f"session_start must be 'beginning', 'anywhere' or None, got "
                          f"{opts.session_start!r}")
    # the shared settings fail here (ConfigError), not once per row
    validate_start(Workspace.resolve(opts.workspace), opts.start)
    _check_settings(50, opts.vmax, opts.amax, opts.dt, opts.n_samples)
    context = [opts.workspace if isinstance(opts.workspace, str) else
               getattr(opts.workspace, "name", str(opts.workspace)), list(opts.start),
               opts.n_samples, opts.vmax, opts.amax, opts.dt, opts.semantics,
               opts.refine_steps, None if opts.model is None else str(opts.model),
               opts.session_start]
    items = read_batch(batch, seed=seed, context=context)
    done: dict[str, dict[str, Any]] = {}
    sink = None
    if report is not None:
        if Path(report).exists() and Path(report).resolve() == Path(batch).resolve():
            raise DataError(f"report {report} is the batch file: give another report")
        sink = Report(report, GENERATE)
        done = sink.done(items, "row", "text, seed, start, workspace, bounds, model")
    todo = [r for r in items if r.key not in done]
    results = dict(done)
    chunks = [todo[i:i + batch_size] for i in range(0, len(todo), batch_size)]
    bar: Progress[Any] = _progress(total=len(todo), desc="generating", unit="row",
                                   enabled=progress, leave=True)
    collect(_run(chunks, opts, engine, address, retries), sink, results, bar)
    return GenerateManyResult([results[r.key] for r in items], len(todo),
                              len(items) - len(todo))


def _run(chunks: list[list[GenerateRow]], options: GenerateOptions, engine: Engine,
         address: str | None, retries: int) -> Iterator[list[dict[str, Any]]]:
    """Each chunk's rows, as chunks finish."""
    if engine == "local":
        for chunk in chunks:
            yield generate_chunk(chunk, options)
        return
    for index, rows in run_chunks(generate_chunk, chunks, options, address=address,
                                  retries=retries,
                                  alternative="use engine='local' (no --engine ray)"):
        if isinstance(rows, Failed):
            rows = [error_row(r, f"{r.where}: the generation task {rows}")
                    for r in chunks[index]]
        yield rows
