"""Trajectory readers and writers (CSV, NPZ, JSON); see :mod:`ltlkit.trajectory`.

Errors raised here carry the row and column; :meth:`Trajectory.load` adds the file name. A loop
(``Trajectory.loop``) travels as a ``# loop: k`` comment line in CSV (:func:`csv_loop`, shared
with trace CSV), a ``loop`` array in NPZ and a ``"loop"`` field in JSON; see docs/workspace.md.
"""
from __future__ import annotations

import json
import math
import re
import zipfile
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from ltlkit import _io
from ltlkit.errors import TrajectoryError

if TYPE_CHECKING:  # pragma: no cover
    from ltlkit.trajectory import Trajectory

__all__ = ["csv_loop", "loop_header", "read", "write"]

_COORDS = ("x", "y", "z")
_TIME_NAMES = {"t": "t", "time": "t"}
_LOOP_COMMENT = re.compile(r"#\s*loop\s*:(.*)\Z", re.IGNORECASE | re.DOTALL)


def loop_header(loop: int | None) -> list[str]:
    """The CSV comment lines that record ``loop`` (none when it is None)."""
    return [] if loop is None else [f"# loop: {loop}"]


def csv_loop(text: str, rows: int, error: type[Exception]) -> int | None:
    """The loop a CSV file records in a ``# loop: k`` comment line (at most one, anywhere;
    other ``#`` lines are plain comments), checked against its ``rows`` data rows: ``k`` is a
    0-based step, so ``0 <= k < rows``. ``error`` names the line otherwise."""
    if "#" not in text:
        return None
    found: tuple[int, int] | None = None
    for line, cells in _io.csv_records(text, error):
        if not cells or not cells[0].lstrip().startswith("#"):
            continue
        match = _LOOP_COMMENT.match(",".join(cells).strip())
        if match is None:
            continue
        if found is not None:
            raise error(f"line {line}: a second '# loop:' comment (the first is on line "
                        f"{found[0]})")
        value = match.group(1).strip()
        if not value.isdigit() or not value.isascii():
            raise error(f"line {line}: '# loop:' needs a step number (0-based), got "
                        f"{_io.short(value)}")
        found = (line, int(value))
    if found is None:
        return None
    line, loop = found
    if loop >= rows:
        raise error(f"line {line}: '# loop: {loop}' names step {loop}, but the file has "
                    f"{rows} step{'s' if rows != 1 else ''} (0..{rows - 1}; steps count "
                    "from 0)")
    return loop


def read(path: Path, cls: type[Trajectory], *, dt: float | None = None) -> Trajectory:
    """Dispatch on the suffix; builds a ``cls`` (the Trajectory class: passed in, so this
    module sits below the type it builds)."""
    suffix = path.suffix.lower()
    if suffix == ".csv":
        return _read_csv(_io.read_text(path, TrajectoryError), cls, dt)
    if suffix == ".npz":
        return _read_npz(path, cls, dt)
    if suffix == ".json":
        return _from_doc(_io.read_json(path, TrajectoryError), cls, dt)
    raise TrajectoryError(f"unsupported trajectory format {suffix!r} (use .csv, .npz or .json)")


def write(traj: Trajectory, path: Path) -> None:
    """Write by suffix; time stamps are always written so the timing survives the round trip.

    The file is replaced atomically (:func:`ltlkit._io.atomic_path`): a failed or killed write
    leaves an earlier file intact. Raises :class:`TrajectoryError` ``"<path>: cannot write
    (<reason>)"`` when the file cannot be written (a missing folder, no permission).
    """
    suffix = path.suffix.lower()
    if suffix == ".csv":
        if traj.dim > 3:
            raise TrajectoryError(f"{path}: CSV holds 1 to 3 coordinates, not {traj.dim}")
        header = [*_COORDS[:traj.dim], "t"]
        lines = [*loop_header(traj.loop), ",".join(header)]
        for p, t in zip(traj.points, traj.times, strict=True):
            lines.append(",".join([*(repr(float(v)) for v in p), f"{t:.12g}"]))
        _io.write_text(path, "\n".join(lines) + "\n", TrajectoryError)
    elif suffix == ".npz":
        loop = {} if traj.loop is None else {"loop": np.int64(traj.loop)}
        with _io.atomic_path(path, error=TrajectoryError) as tmp:
            np.savez(tmp, points=traj.points, times=traj.times, dt=np.float64(traj.dt), **loop)
    elif suffix == ".json":
        doc: dict[str, Any] = {"points": traj.points.tolist(), "times": traj.times.tolist(),
                               "dt": traj.dt}
        if traj.loop is not None:
            doc["loop"] = traj.loop
        _io.write_text(path, json.dumps(doc) + "\n", TrajectoryError)
    else:
        raise TrajectoryError(f"{path}: unsupported trajectory format {suffix!r} "
                              "(use .csv, .npz or .json)")


def _header(line: int, cells: list[str]) -> tuple[list[int], int | None]:
    """Column indices of x, y[, z] and of t (or None)."""
    names = [c.strip().lower() for c in cells]
    seen: dict[str, int] = {}
    for j, name in enumerate(names):
        key = _TIME_NAMES.get(name, name)
        if key not in _COORDS and key != "t":
            raise TrajectoryError(f"header (line {line}): unknown column "
                                  f"{_io.short(cells[j].strip())} "
                                  "(expected x, y, optional z and t)")
        if key in seen:
            raise TrajectoryError(f"header (line {line}): duplicate column {key!r}")
        seen[key] = j
    for need in ("x", "y"):
        if need not in seen:
            raise TrajectoryError(f"header (line {line}): missing column {need!r} "
                                  "(expected a header x,y[,z][,t])")
    coords = [seen[c] for c in _COORDS if c in seen]
    return coords, seen.get("t")


def _number(cell: str, where: str, column: str) -> float:
    try:
        value = float(cell)
    except ValueError:
        raise TrajectoryError(f"{where}, column {column!r}: not a number: "
                              f"{_io.short(cell.strip())}") \
            from None
    if not math.isfinite(value):
        raise TrajectoryError(f"{where}, column {column!r}: value is not finite "
                              f"({_io.short(cell.strip())[1:-1]})")
    return value


def _read_csv(text: str, cls: type[Trajectory], dt: float | None) -> Trajectory:
    rows = _io.csv_rows(text, TrajectoryError)
    if not rows:
        raise TrajectoryError("empty file")
    header_line, header = rows[0]
    coords, tcol = _header(header_line, header)
    names = [header[j].strip().lower() for j in range(len(header))]
    if len(rows) == 1:
        raise TrajectoryError("empty trajectory: no data rows after the header")
    points: list[list[float]] = []
    times: list[float] = []
    for r, (line, cells) in enumerate(rows[1:], start=1):
        where = f"row {r} (line {line})"
        if len(cells) != len(header):
            raise TrajectoryError(f"{where}: ragged row: expected {len(header)} values, "
                                  f"got {len(cells)}")
        points.append([_number(cells[j], where, names[j]) for j in coords])
        if tcol is not None:
            t = _number(cells[tcol], where, names[tcol])
            if times and t <= times[-1]:
                raise TrajectoryError(f"{where}, column {names[tcol]!r}: time {t:g} does not "
                                      f"increase (previous {times[-1]:g})")
            times.append(t)
    loop = csv_loop(text, len(points), TrajectoryError)
    return cls(np.array(points), dt=0.1 if dt is None else dt,
               times=np.array(times) if tcol is not None else None, loop=loop)


def _read_npz(path: Path, cls: type[Trajectory], dt: float | None) -> Trajectory:
    try:
        with np.load(path, allow_pickle=False) as data:
            arrays = {k: np.asarray(data[k]) for k in data.files}
    except FileNotFoundError:
        raise TrajectoryError("file not found") from None
    except (OSError, ValueError, zipfile.BadZipFile) as exc:
        raise TrajectoryError(f"cannot read NPZ file: {exc}") from None
    unknown = sorted(set(arrays) - {"points", "times", "dt", "loop"})
    if unknown:
        raise TrajectoryError(f"unknown array {_io.short(unknown[0])} (expected points, times, "
                              "dt, loop)")
    if "points" not in arrays:
        raise TrajectoryError("missing array 'points'")
    pts = arrays["points"]
    if pts.dtype.kind not in "fiu":
        raise TrajectoryError(f"array 'points' must be numeric, got dtype {pts.dtype}")
    step = float(arrays["dt"]) if "dt" in arrays else (0.1 if dt is None else dt)
    loop = None
    if "loop" in arrays:
        value = arrays["loop"]
        if value.dtype.kind not in "iu" or value.size != 1:
            raise TrajectoryError(f"array 'loop' must be one integer (a 0-based step), got "
                                  f"dtype {value.dtype}, shape {value.shape}")
        loop = int(value.reshape(-1)[0])
    return cls(pts, dt=step, times=arrays.get("times"), loop=loop)


def _from_doc(doc: Any, cls: type[Trajectory], dt: float | None) -> Trajectory:
    times = None
    loop = None
    step = 0.1 if dt is None else dt
    if isinstance(doc, dict):
        unknown = sorted(set(doc) - {"points", "times", "dt", "loop"})
        if unknown:
            raise TrajectoryError(f"unknown field {_io.short(unknown[0])} (expected points, "
                                  "times, dt, loop)")
        loop = doc.get("loop")
        if loop is not None and (not isinstance(loop, int) or isinstance(loop, bool)):
            raise TrajectoryError(f"field 'loop' must be a step number (0-based) or null, got "
                                  f"{_io.short(loop)}")
        if "points" not in doc:
            raise TrajectoryError("missing field 'points'")
        times = doc.get("times")
        if "dt" in doc:
            if not isinstance(doc["dt"], (int, float)) or isinstance(doc["dt"], bool):
                raise TrajectoryError(f"field 'dt' must be a number, got {_io.short(doc['dt'])}")
            step = float(doc["dt"])
        doc = doc["points"]
    if not isinstance(doc, list):
        raise TrajectoryError("expected a list of points [[x, y], ...]")
    if not doc:
        raise TrajectoryError("empty trajectory: no points")
    width = None
    for r, row in enumerate(doc, start=1):
        if not isinstance(row, list):
            raise TrajectoryError(f"row {r}: expected a list of coordinates, got {_io.short(row)}")
        width = len(row) if width is None else width
        if len(row) != width:
            raise TrajectoryError(f"row {r}: ragged rows: expected {width} coordinates, "
                                  f"got {len(row)}")
        for c, v in enumerate(row, start=1):
            if not isinstance(v, (int, float)) or isinstance(v, bool):
                raise TrajectoryError(f"row {r}, coordinate {c}: not a number: {_io.short(v)}")
    if width not in (2, 3):
        raise TrajectoryError(f"row 1: wrong dimension: {width} coordinates (expected 2 or 3)")
    if times is not None and (not isinstance(times, list) or any(
            not isinstance(t, (int, float)) or isinstance(t, bool) for t in times)):
        raise TrajectoryError("field 'times' must be a list of numbers")
    return cls(np.array(doc, dtype=float), dt=step,
               times=None if times is None else np.array(times, dtype=float), loop=loop)
