"""Loader for the real NatSGLD layout: metadata CSV + per-participant event files.

``load_natsgld(root)`` reads ``natsgld_metadata_v1.1.csv`` (one row per speech command) and the
``events/pNN.dat`` annotation files (FEVA JSON, one-line or indented, categories as ints or
strings), aligns each utterance with the category-9 scene task it falls in (overlap; if none,
the next task starting within 10 s of its end) and returns :class:`Sample` objects labelled with
that task, plus a :class:`NatsgldReport` of rows read, aligned and rejected with a reason each.

Malformed *files* (not JSON, wrong columns, an event that is not ``[cat, start, end, label]``)
raise :class:`DataError` naming the file, row/uid and field. Malformed *rows* of the CSV are
rejected with the reason (or raise with ``strict=True``).
"""
from __future__ import annotations

import logging
import re
from collections import Counter
from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Literal

import numpy as np

from ltlkit import _io
from ltlkit.errors import DataError
from ltlkit.neural.data.sample import Sample
from ltlkit.neural.data.tasks import normalize_label, task

__all__ = [
    "METADATA_COLUMNS",
    "Events",
    "NatsgldReport",
    "Rejection",
    "align",
    "is_instruction",
    "load_events",
    "load_natsgld",
]

log = logging.getLogger(__name__)

METADATA = "natsgld_metadata_v1.1.csv"
METADATA_COLUMNS = ("ID", "DBSN", "PID", "SID", "AnnotationID", "ST", "ET", "Speech")
SPEECH, SCENE = 3, 9
ROBOT = (1, 5)  # animation clips played, status ("Training Completed")
_FILLER_WORDS = {"uh", "um", "umm", "hmm", "ok", "okay", "alright", "yeah", "yup", "yes", "no",
                 "oh", "so", "good", "great", "nice", "perfect", "thanks", "thank", "you", "there",
                 "go", "we", "and", "like", "right", "well", "just", "cool", "wow"}
_WORDS = re.compile(r"[A-Za-z']+")


@dataclass(frozen=True)
class Rejection:
    """One row or event that did not become a sample, and why."""

    file: str
    row: str  # CSV row ID or event uid
    reason: str  # short category, e.g. "no task in window"
    detail: str = ""
    text: str = ""


@dataclass(frozen=True)
class NatsgldReport:
    """What :func:`load_natsgld` read, aligned and rejected."""

    root: str
    utterances: str
    rows_read: int
    aligned: int
    rejected: tuple[Rejection, ...]
    alignment: dict[str, int]  # "inside" / "boundary" / "next" -> count
    participants: dict[str, int]  # participant -> aligned samples
    event_files: tuple[str, ...]
    warnings: tuple[str, ...] = field(default=())

    def by_reason(self) -> dict[str, int]:
        """Rejected rows counted by reason."""
        return dict(Counter(r.reason for r in self.rejected).most_common())

    def to_dict(self) -> dict[str, object]:
        """A JSON-ready summary, every rejection listed with its reason."""
        return {"root": self.root, "utterances": self.utterances, "rows_read": self.rows_read,
                "aligned": self.aligned, "rejected": len(self.rejected),
                "rejected_by_reason": self.by_reason(), "alignment": dict(self.alignment),
                "participants": dict(self.participants), "event_files": list(self.event_files),
                "warnings": list(self.warnings),
                "rejections": [r.__dict__ for r in self.rejected]}

    def summary(self) -> str:
        """A few human-readable lines."""
        lines = [(f"NatSGLD at {self.root} ({self.utterances}): {self.rows_read} rows read, "
                  f"{self.aligned} aligned, {len(self.rejected)} rejected"),
                 "  alignment: " + ", ".join(f"{k} {v}" for k, v in self.alignment.items()),
                 "  aligned per participant: " + ", ".join(
                     f"P{k} {v}" for k, v in sorted(self.participants.items()))]
        for reason, n in self.by_reason().items():
            lines.append(f"  rejected ({reason}): {n}")
            examples = [r for r in self.rejected if r.reason == reason][:3]
            lines += [f"    {r.file} row {r.row}: {r.detail or r.text}"[:110] for r in examples]
        if self.rejected:
            lines.append("  (every rejection with its reason: --json)")
        lines += [f"  warning: {w}" for w in self.warnings[:10]]
        if len(self.warnings) > 10:
            lines.append(f"  ... {len(self.warnings) - 10} more warnings")
        return "\n".join(lines)


@dataclass(frozen=True)
class Events:
    """The parsed events of one participant: speech utterances, scene (task) segments and
    what the robot did (category-1 animations and category-5 status, see
    :mod:`~ltlkit.neural.data.robot_events`)."""

    participant: str
    speech: tuple[tuple[str, float, float, str], ...]  # (uid, start_ms, end_ms, text), by time
    scenes: tuple[tuple[float, float, str], ...]  # (start_ms, end_ms, task label), by time
    counts: dict[int, int]  # events per category
    # (uid, start_ms, end_ms, category, label) of categories 1 and 5, by time
    robot: tuple[tuple[str, float, float, int, str], ...] = ()


def _number(value: object, where: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, str)):
        raise DataError(f"{where}: expected a number, got {value!r}")
    try:
        return float(value)
    except ValueError:
        raise DataError(f"{where}: expected a number, got {value!r}") from None


def load_events(path: str | Path) -> Events:
    """Parse one ``events/pNN.dat`` (FEVA JSON). Raises :class:`DataError` naming file/uid/field."""
    path = Path(path)
    try:
        doc = _io.loads_json(path.read_text(encoding="utf-8"), DataError)
    except DataError as exc:  # a syntax error, a key given twice, nesting too deep
        raise DataError(f"{path}: not valid JSON ({exc})") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise DataError(f"{path}: cannot read events file: {exc}") from exc
    if not isinstance(doc, dict) or not isinstance(doc.get("data"), dict):
        raise DataError(f"{path}: expected a JSON object with a 'data' object of events")
    speech: list[tuple[str, float, float, str]] = []
    scenes: list[tuple[float, float, str]] = []
    robot: list[tuple[str, float, float, int, str]] = []
    counts: Counter[int] = Counter()
    for uid, event in doc["data"].items():
        where = f"{path}: event {uid}"
        if not isinstance(event, list) or len(event) != 4:
            raise DataError(f"{where}: expected [category, start_ms, end_ms, label], got {event!r}")
        cat = int(_number(event[0], f"{where} field category"))
        start = _number(event[1], f"{where} field start_ms")
        end = _number(event[2], f"{where} field end_ms")
        if end < start:
            raise DataError(f"{where} field end_ms: ends ({end}) before it starts ({start})")
        counts[cat] += 1
        if cat == SPEECH:
            speech.append((str(uid), start, end, str(event[3])))
        elif cat in ROBOT:
            robot.append((str(uid), start, end, cat, str(event[3]).strip()))
        elif cat == SCENE:
            try:
                scenes.append((start, end, normalize_label(str(event[3]))))
            except DataError as exc:
                raise DataError(f"{where} field label: {exc}") from None
    participant = re.sub(r"\D", "", path.stem) or path.stem
    return Events(participant, tuple(sorted(speech, key=lambda s: (s[1], s[0]))),
                  tuple(sorted(scenes)), dict(sorted(counts.items())),
                  tuple(sorted(robot, key=lambda r: (r[1], r[2], r[0]))))


def align(scenes: tuple[tuple[float, float, str], ...], start: float, end: float, *,
          window_ms: float = 10_000.0) -> tuple[str, str] | None:
    """The task an utterance ``[start, end]`` belongs to, and how it was found.

    Returns ``(label, how)`` with ``how`` "inside" (within a segment), "boundary" (crosses a
    segment boundary); where several segments overlap, the largest overlap wins (ties: the
    earlier segment) or "next" (no overlap; the next segment starting within
    ``window_ms`` after the end), or ``None``.
    """
    overlaps = [(min(end, e) - max(start, s), s, label, s <= start and end <= e)
                for s, e, label in scenes if (s < end and e > start) or s <= start == end <= e]
    if overlaps:
        best = max(overlaps, key=lambda o: (o[0], -o[1]))
        return best[2], "inside" if any(o[3] for o in overlaps) else "boundary"
    upcoming = [(s, label) for s, _, label in scenes if end <= s <= end + window_ms]
    return (min(upcoming)[1], "next") if upcoming else None


def is_instruction(text: str, *, min_words: int = 3) -> bool:
    """True for an utterance of ``min_words`` words or more that is not only fillers."""
    words = [w.lower() for w in _WORDS.findall(text)]
    return len(words) >= min_words and any(w not in _FILLER_WORDS for w in words)


def _read_metadata(path: Path) -> list[dict[str, str]]:
    header, rows = _io.read_csv_dicts(path, DataError, what="metadata CSV")
    if header != METADATA_COLUMNS:
        raise DataError(f"{path}: header must be {','.join(METADATA_COLUMNS)}, got "
                        f"{','.join(header)}")
    return rows


def _parse_row(row: Mapping[str, str | None]) -> tuple[dict[str, object], str | None]:
    """Typed fields of a metadata row, or (partial, "field X: problem")."""
    out: dict[str, object] = {}
    if None in row or any(row.get(c) is None for c in METADATA_COLUMNS):
        return out, "row: wrong number of fields"
    for col in ("ID", "DBSN", "PID", "SID", "ST", "ET"):
        value = str(row[col]).strip()
        if not re.fullmatch(r"-?\d+", value):
            return out, f"field {col}: expected an integer, got {value!r}"
        out[col] = int(value)
    if not re.fullmatch(r"[0-9A-Za-z]{32}", str(row["AnnotationID"]).strip()):
        return out, ("field AnnotationID: expected 32 alphanumeric characters, got "
                     f"{row['AnnotationID']!r}")
    out["AnnotationID"] = str(row["AnnotationID"]).strip()
    if int(out["ST"]) < 0 or int(out["ET"]) < int(out["ST"]):  # type: ignore[call-overload]
        return out, f"field ET: utterance ends ({out['ET']}) before it starts ({out['ST']})"
    out["Speech"] = re.sub(r"\s+", " ", str(row["Speech"]).replace("???", " ")).strip()
    return out, None


def _reject(rejected: list[Rejection], strict: bool, file: str, row: str, reason: str,
            detail: str = "", text: str = "") -> None:
    if strict:
        raise DataError(f"{file}: row {row}: {reason}" + (f" ({detail})" if detail else ""))
    rejected.append(Rejection(file, row, reason, detail, text))


def _sample(label: str, text: str, pid: str, uid: str, start: float, end: float) -> Sample:
    t = task(label)
    return Sample(instruction=text, task=t.label, action=t.action, object=t.object,
                  formula=t.formula, participant=pid, session=f"natsgld-p{pid}",
                  source="natsgld", uid=uid, start_ms=start, end_ms=end)


def load_natsgld(root: str | Path, *, utterances: Literal["metadata", "events"] = "metadata",
                 window_ms: float = 10_000.0, strict: bool = False
                 ) -> tuple[list[Sample], NatsgldReport]:
    """Load NatSGLD utterances labelled with their scene task.

    ``utterances="metadata"`` uses the rows of ``natsgld_metadata_v1.1.csv`` (the curated
    commands; rows of participants without an events file are rejected, as their task is
    unknown); ``"events"`` uses every category-3 speech event of the ``events/*.dat`` files.
    Samples are in session order per participant; speech, gesture and trajectory are ``None``.
    """
    root = Path(root)
    if utterances not in ("metadata", "events"):
        raise DataError(f"utterances must be 'metadata' or 'events', got {utterances!r}")
    if not root.is_dir():
        raise DataError(f"NatSGLD root {root} is not a directory")
    events = {ev.participant: ev for ev in
              (load_events(p) for p in sorted((root / "events").glob("p*.dat")))}
    rows = _metadata_rows(root, events) if utterances == "metadata" else _event_rows(events)
    gestures, warnings = _features(root) if utterances == "metadata" else ({}, [])
    samples: list[Sample] = []
    rejected: list[Rejection] = []
    how_counts: Counter[str] = Counter()
    for file, rid, pid, fields, problem in rows:
        text = str(fields.get("Speech", ""))
        if problem:
            _reject(rejected, strict, file, rid, "malformed row", problem, text)
            continue
        if not text:
            _reject(rejected, strict, file, rid, "missing speech", "empty Speech field")
            continue
        if pid not in events:
            _reject(rejected, strict, file, rid, "no events file",
                    f"events/p{pid}.dat not found; the task is unknown", text)
            continue
        start, end = float(fields["ST"]), float(fields["ET"])  # type: ignore[arg-type]
        found = align(events[pid].scenes, start, end, window_ms=window_ms)
        if found is None:
            _reject(rejected, strict, file, rid, "no task in window",
                    f"no scene overlaps [{start:.0f}, {end:.0f}] ms or starts within "
                    f"{window_ms / 1000:g} s after", text)
            continue
        how_counts[found[1]] += 1
        sample = _sample(found[0], text, pid, f"natsgld:{pid}:{rid}", start, end)
        gesture = gestures.get((pid, int(fields.get("SID", -1))))  # type: ignore[call-overload]
        samples.append(replace(sample, gesture=gesture) if gesture is not None else sample)
    if utterances == "metadata":
        warnings += _cross_check(root, events)
    report = NatsgldReport(
        root=str(root), utterances=utterances, rows_read=len(rows), aligned=len(samples),
        rejected=tuple(rejected), alignment={k: how_counts[k] for k in ("inside", "boundary",
                                                                        "next")},
        participants=dict(Counter(s.participant for s in samples)),
        event_files=tuple(f"events/p{p}.dat" for p in sorted(events)), warnings=tuple(warnings))
    log.info("%s", report.summary())
    return samples, report


_Row = tuple[str, str, str, dict[str, object], "str | None"]


def _metadata_rows(root: Path, events: dict[str, Events]) -> list[_Row]:
    path = root / METADATA
    if not path.is_file():
        raise DataError(f"{path}: metadata CSV not found")
    out = []
    for n, raw in enumerate(_read_metadata(path), start=2):
        fields, problem = _parse_row(raw)
        rid = str(fields.get("ID", f"line{n}"))
        pid = str(fields.get("PID", str(raw.get("PID") or "").strip()))
        fields.setdefault("Speech", str(raw.get("Speech") or "").strip())
        out.append((METADATA, rid, pid, fields, problem))
    return out


def _features(root: Path) -> tuple[dict[tuple[str, int], np.ndarray], list[str]]:
    """Gestures from feature files, when present, and what was found but not read."""
    from ltlkit.neural.data.natsgld_features import find_feature_files, load_gestures

    npz, archives = find_feature_files(root)
    gestures: dict[tuple[str, int], np.ndarray] = {}
    warnings = [f"{p.relative_to(root)}: keypoint archive present, not read" for p in archives]
    for path in npz:
        found, skipped = load_gestures(path)
        gestures.update(found)
        warnings += skipped
        log.info("%s: %d gestures", path, len(found))
    return gestures, warnings


def _event_rows(events: dict[str, Events]) -> list[_Row]:
    out: list[_Row] = []
    for pid, ev in sorted(events.items()):
        for uid, start, end, text in ev.speech:
            clean = re.sub(r"\s+", " ", text.replace("???", " ")).strip()
            out.append((f"events/p{pid}.dat", uid, pid,
                        {"ST": start, "ET": end, "Speech": clean}, None))
    return out


def _cross_check(root: Path, events: dict[str, Events]) -> list[str]:
    """Warnings where a CSV row disagrees with its speech event in the .dat (text or time)."""
    warnings = []
    for raw in _read_metadata(root / METADATA):
        fields, problem = _parse_row(raw)
        pid = str(fields.get("PID", ""))
        if problem or pid not in events:
            continue
        found = {uid: (s, e, t) for uid, s, e, t in events[pid].speech}
        ann = str(fields["AnnotationID"])
        if ann not in found:
            warnings.append(f"row {fields['ID']}: AnnotationID {ann} is not a speech event "
                            f"in events/p{pid}.dat")
            continue
        s, e, _ = found[ann]
        if abs(s - int(fields["ST"])) > 1 or abs(e - int(fields["ET"])) > 1:  # type: ignore
            warnings.append(f"row {fields['ID']}: times {fields['ST']}-{fields['ET']} differ from "
                            f"event {ann[:8]} ({s:.0f}-{e:.0f})")
    return warnings
