"""Trajectories from logged robot runs: ROS 1 bags (``.bag``) and ROS 2 bags (a bag folder
with ``metadata.yaml``, or a bare ``.db3`` sqlite3 or ``.mcap`` file), read with the
``rosbags`` library (``pip install 'ltlkit[ros]'``; no ROS install needed).

One topic is read; each message gives one point, from ``field`` (a dotted path into the
message, such as ``pose.pose.position``, to a value with ``x``, ``y`` [and ``z``] fields, or
a comma-separated list of dotted paths to numbers, such as ``pose.x,pose.y``). Without
``field`` the first of :data:`DEFAULT_FIELDS` the message has is used (Odometry,
PoseStamped, PointStamped, Point). A point with ``z`` read for a 2-D workspace (``dim=2``)
keeps ``x, y``. A message's time is its ``header.stamp`` when it has a non-zero one, else the
time the bag recorded it; times are kept (seconds, as in the bag) as the trajectory's time
column, or resampled by linear interpolation to a fixed step ``resample`` from the first
message.
"""
from __future__ import annotations

import math
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from ltlkit.errors import BagError, MissingDependencyError

if TYPE_CHECKING:  # pragma: no cover
    from ltlkit.trajectory import Trajectory

__all__ = ["BAG_SUFFIXES", "DEFAULT_FIELDS", "MAX_STEPS", "is_bag", "read_bag"]

BAG_SUFFIXES = (".bag", ".mcap", ".db3")
#: fields tried, in order, when none is given ("" is the message itself)
DEFAULT_FIELDS = ("pose.pose.position", "pose.position", "position", "point", "")
#: the most points a bag (or its resampling) may give
MAX_STEPS = 5_000_000


def is_bag(path: Path) -> bool:
    """Whether ``path`` names a bag: a ``.bag``/``.mcap``/``.db3`` file or a ROS 2 bag
    folder (one holding ``metadata.yaml``)."""
    if path.is_dir():
        return (path / "metadata.yaml").is_file()
    return path.suffix.lower() in BAG_SUFFIXES


def read_bag(path: str | Path, topic: str | None, *, field: str | None = None,
             dim: int | None = None, resample: float | None = None) -> Trajectory:
    """The trajectory of ``topic`` in the bag at ``path`` (see the module docstring;
    ``topic=None`` raises the error that lists the bag's topics).

    Raises :class:`~ltlkit.errors.BagError` naming the bag for an unreadable bag, a topic it
    does not have (listing its topics), a field its messages lack (listing their fields), or
    times that do not increase; MissingDependencyError without rosbags.
    """
    try:
        from rosbags.highlevel import AnyReader, AnyReaderError
        from rosbags.typesys import Stores, get_typestore
    except ImportError:
        raise MissingDependencyError("rosbags", "ros") from None
    from ltlkit.trajectory import Trajectory

    path = Path(path)
    if resample is not None and not (math.isfinite(resample) and resample > 0):
        raise BagError(f"--resample must be a positive number of seconds, got {resample!r}")
    if not path.exists():
        raise BagError(f"{path}: no such bag")
    times: list[float] = []
    points: list[tuple[float, ...]] = []
    try:
        with AnyReader([path], default_typestore=get_typestore(Stores.ROS2_HUMBLE)) as reader:
            conns = [c for c in reader.connections if c.topic == topic]
            if not conns:
                topics = sorted({c.topic for c in reader.connections})
                listed = ", ".join(f"{c.topic} ({c.msgtype}, {c.msgcount} messages)"
                                   for c in sorted(reader.connections, key=lambda c: c.topic))
                what = "give the topic to read (--topic)" if topic is None \
                    else f"no topic {topic!r}"
                raise BagError(f"{path}: {what}; the bag's topics: {listed or 'none'}",
                               topics=topics)
            reader_fields: list[str] | None = None if field is None else _split(field)
            for number, (conn, stamp, raw) in enumerate(reader.messages(connections=conns)):
                if number >= MAX_STEPS:
                    raise BagError(f"{path}: more than {MAX_STEPS:,} messages on {topic}")
                msg = reader.deserialize(raw, conn.msgtype)
                if reader_fields is None:
                    reader_fields = _default_field(path, conn.topic, msg)
                points.append(_point(path, conn.topic, number, msg, reader_fields, dim))
                times.append(_time(msg, stamp))
    except (AnyReaderError, OSError) as exc:
        raise BagError(f"{path}: cannot read the bag ({exc})") from None
    if not points:
        raise BagError(f"{path}: topic {topic} has no messages")
    t = np.asarray(times)                                               # (T,)
    pts = np.asarray(points, dtype=float)                               # (T, d)
    order = np.argsort(t, kind="stable")  # header stamps may arrive out of order
    t, pts = t[order], pts[order]
    same = np.flatnonzero(np.diff(t) <= 0)
    if same.size:
        i = int(same[0]) + 1
        raise BagError(f"{path}: {topic}: two messages with the same time {t[i]:.9f} s "
                       f"(message {int(order[i])}); times must increase")
    if resample is None:
        return Trajectory(pts, times=t)
    return _resampled(path, t, pts, resample)


def _resampled(path: Path, t: np.ndarray, pts: np.ndarray, step: float) -> Trajectory:
    from ltlkit.trajectory import Trajectory

    n = math.floor((t[-1] - t[0]) / step + 1e-9) + 1
    if n > MAX_STEPS:
        raise BagError(f"{path}: --resample {step:g} gives {n:,} steps (at most {MAX_STEPS:,})")
    grid = t[0] + step * np.arange(n)                                   # (n,)
    cols = [np.interp(grid, t, pts[:, j]) for j in range(pts.shape[1])]
    return Trajectory(np.stack(cols, axis=1), times=grid)


def _split(field: str) -> list[str]:
    return [f.strip() for f in field.split(",")]


def _get(msg: Any, dotted: str) -> Any:
    value = msg
    for name in filter(None, dotted.split(".")):
        value = getattr(value, name)
    return value


def _fields_of(msg: Any) -> list[str]:
    return sorted(n for n in getattr(msg, "__dataclass_fields__", {}))


def _default_field(path: Path, topic: str, msg: Any) -> list[str]:
    for dotted in DEFAULT_FIELDS:
        try:
            value = _get(msg, dotted)
        except AttributeError:
            continue
        if hasattr(value, "x") and hasattr(value, "y"):
            return [dotted]
    raise BagError(f"{path}: {topic}: no point field found in {type(msg).__name__} (tried "
                   f"{', '.join(repr(f) for f in DEFAULT_FIELDS[:-1])}); give --field, e.g. "
                   f"one of its fields: {', '.join(_fields_of(msg)) or 'none'}")


def _point(path: Path, topic: str, number: int, msg: Any, fields: list[str],
           dim: int | None) -> tuple[float, ...]:
    values: list[Any] = []
    for dotted in fields:
        try:
            value = _get(msg, dotted)
        except AttributeError:
            raise BagError(f"{path}: {topic} message {number}: no field {dotted!r} in "
                           f"{type(msg).__name__} (its fields: "
                           f"{', '.join(_fields_of(msg)) or 'none'})") from None
        if len(fields) == 1 and hasattr(value, "x") and hasattr(value, "y"):
            values = [value.x, value.y] + ([value.z] if hasattr(value, "z") and dim != 2
                                            else [])
        else:
            values.append(value)
    try:
        out = tuple(float(v) for v in values)
    except (TypeError, ValueError):
        raise BagError(f"{path}: {topic} message {number}: field {','.join(fields)!r} is not "
                       "numbers (a point with x, y[, z], or numeric fields)") from None
    return out


def _time(msg: Any, stamp: int) -> float:
    """The message's header stamp in seconds when it has a non-zero one, else the bag's."""
    header = getattr(msg, "header", None)
    st = getattr(header, "stamp", None)
    if st is not None:
        sec, nsec = getattr(st, "sec", 0), getattr(st, "nanosec", getattr(st, "nsec", 0))
        if sec or nsec:
            return float(sec) + float(nsec) * 1e-9
    return float(stamp) * 1e-9
