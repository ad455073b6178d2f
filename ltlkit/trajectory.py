"""Trajectories (points over time) and traces (valuations of atomic propositions over time).

A :class:`Trajectory` is what a robot does: ``points`` ``(T, d)`` with time stamps. A
:class:`Trace` is what a monitor reads: one set of true atomic propositions per step, a boolean
array ``(T, n_ap)`` whose columns follow ``aps``. A workspace turns the first into the second
(:meth:`Trace.from_trajectory`).

File formats (chosen by suffix; see ``docs/workspace.md``):

- trajectory CSV: header ``x,y[,z][,t]`` then one row per step; without ``t`` the steps are
  ``dt`` apart (default 0.1 s).
- trajectory NPZ: arrays ``points`` ``(T, d)`` and optionally ``times`` ``(T,)`` or ``dt``.
- trajectory JSON: ``{"points": [[x, y], ...], "dt": 0.1}`` or ``{"points": ..., "times": [...]}``
  or just ``[[x, y], ...]``.
- trace JSON: ``[["a", "b"], [], ["a"]]`` (a list of lists of true propositions) or
  ``{"aps": [...], "trace": [[...], ...]}`` to declare propositions that are never true.
- trace CSV: a header of proposition names, then one row of ``0``/``1`` per step.
- trace word (``.word``, or a string where a trace is read): Spot's word syntax,
  ``a & !b; !a & b; cycle{c; d}`` (:meth:`Trace.from_word`, :meth:`Trace.to_word`).

Rows in trajectory files are counted from 1 (the header is line 1, row 1 is line 2); trace
steps are counted from 0, like the steps of a verdict.

Loops: ``Trajectory(points, loop=k)`` and ``Trace(aps, valuations, loop=k)`` describe an
infinite behaviour ``u · v^ω`` with ``u = steps[:k]`` and ``v = steps[k:]``: after the last
step comes step ``k`` again, forever. ``loop=None`` (the default) reads the last step as
repeating forever (the robot stays where it stopped), which is the same infinite word as
``loop=T-1``; the two are still told apart (``==``, files) so a file says what it was given.
Every format carries the loop (docs/workspace.md, "Loops").
"""
from __future__ import annotations

from collections import Counter
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from ltlkit import _io
from ltlkit._names import AP_PATTERN, check_ap_name
from ltlkit.errors import TraceError, TrajectoryError

if TYPE_CHECKING:  # pragma: no cover
    from ltlkit.workspace import Workspace

__all__ = ["AP_PATTERN", "Trace", "Trajectory", "check_ap_name", "check_loop"]

# ----------------------------------------------------------------------------- Trajectory

def check_loop(loop: Any, T: int, error: type[Exception]) -> int | None:
    """``loop`` as an int in ``0 <= loop < T``, or None; ``error`` otherwise."""
    if loop is None:
        return None
    if isinstance(loop, bool | np.bool_) or not isinstance(loop, int | np.integer):
        raise error(f"loop must be a step index (an int) or None, got {loop!r}")
    k = int(loop)
    if not 0 <= k < T:
        raise error(f"loop must be a step index in 0..{T - 1} (the step the last one goes "
                    f"back to), got {k}")
    return k


def _check_times(times: np.ndarray, T: int) -> None:
    if times.shape != (T,):
        raise TrajectoryError(f"times must have shape ({T},) to match the points, got "
                              f"{times.shape}")
    bad = np.flatnonzero(~np.isfinite(times))
    if bad.size:
        raise TrajectoryError(f"row {bad[0] + 1}: time is not finite ({times[bad[0]]})")
    steps = np.diff(times)
    bad = np.flatnonzero(steps <= 0)
    if bad.size:
        i = bad[0] + 1
        raise TrajectoryError(f"row {i + 1}: time {times[i]:g} does not increase "
                              f"(previous {times[i - 1]:g})")


@dataclass(frozen=True, eq=False)
class Trajectory:
    """Points ``(T, d)`` over time.

    Give either a constant step ``dt`` (seconds) or strictly increasing time stamps ``times``
    ``(T,)``. After construction ``times`` is always an array ``(T,)`` (``t0 = 0`` when only
    ``dt`` was given) and ``dt`` is the mean step (the step itself when it is constant).
    Arrays are stored read-only as float64. Raises :class:`~ltlkit.errors.TrajectoryError` for
    empty, ragged or non-finite points and non-increasing times.

    ``loop=k`` (``0 <= k < T``) makes the behaviour infinite: ``points[k:]`` repeat forever,
    the last point stepping back to ``points[k]`` in one step of :attr:`seam_dt` seconds.
    ``loop=None`` keeps the stay-at-the-end reading (the last point repeats).
    """

    points: np.ndarray  # (T, d)
    dt: float = 0.1
    times: Any = None  # (T,) float array after construction; None: steps of dt from 0
    loop: int | None = None  # the step the last one goes back to; None: stay at the end

    def __post_init__(self) -> None:
        pts = _as_points(self.points)
        T = pts.shape[0]
        if self.times is None:
            dt = float(self.dt)
            if not np.isfinite(dt) or dt <= 0:
                raise TrajectoryError(f"dt must be a positive number, got {self.dt!r}")
            times = dt * np.arange(T, dtype=float)
        else:
            try:
                times = np.array(self.times, dtype=float)
            except (TypeError, ValueError) as exc:
                raise TrajectoryError(f"times must be numbers: {exc}") from None
            _check_times(times, T)
            dt = float((times[-1] - times[0]) / (T - 1)) if T > 1 else float(self.dt)
        loop = check_loop(self.loop, T, TrajectoryError)
        pts.setflags(write=False)
        times.setflags(write=False)
        object.__setattr__(self, "points", pts)
        object.__setattr__(self, "times", times)
        object.__setattr__(self, "dt", dt)
        object.__setattr__(self, "loop", loop)

    @property
    def T(self) -> int:
        """Number of steps."""
        return int(self.points.shape[0])

    @property
    def dim(self) -> int:
        """Spatial dimension d."""
        return int(self.points.shape[1])

    @property
    def duration(self) -> float:
        """Time from the first to the last step (seconds)."""
        return float(self.times[-1] - self.times[0])

    @property
    def seam_dt(self) -> float:
        """Seconds of the step from the last point back to ``points[loop]``: :attr:`dt` (the
        constant step, or the mean step when ``times`` are given)."""
        return self.dt

    @property
    def cycle(self) -> np.ndarray:
        """The points that repeat forever ``(T - k, d)``: ``points[loop:]``, or the last point
        when ``loop`` is None."""
        k = self.T - 1 if self.loop is None else self.loop
        return self.points[k:]

    @property
    def uniform(self) -> bool:
        """Whether the steps are equally spaced in time (to 1e-9 relative)."""
        steps = np.diff(self.times)
        return bool(steps.size == 0 or np.allclose(steps, self.dt, rtol=1e-9, atol=0.0))

    def velocities(self) -> np.ndarray:
        """Finite-difference velocities ``(T-1, d)``: ``(p[t+1] - p[t]) / (t[t+1] - t[t])``."""
        return np.diff(self.points, axis=0) / np.diff(self.times)[:, None]  # (T-1, d)

    def accelerations(self) -> np.ndarray:
        """Second differences ``(T-2, d)``; ``(p[t+1] - 2 p[t] + p[t-1]) / dt**2`` when uniform."""
        v = self.velocities()  # (T-1, d)
        if v.shape[0] < 2:
            return np.zeros((0, self.dim))
        half = (self.times[2:] - self.times[:-2]) / 2.0  # (T-2,)
        return np.diff(v, axis=0) / half[:, None]  # (T-2, d)

    def with_points(self, points: np.ndarray) -> Trajectory:
        """A trajectory with the same time stamps, the same loop and new ``points`` ``(T, d')``
        (T unchanged, so the loop still names the same step)."""
        return Trajectory(points, dt=self.dt, times=self.times, loop=self.loop)

    def with_loop(self, loop: int | None) -> Trajectory:
        """The same points and times with ``loop`` (None: stay at the end)."""
        return Trajectory(self.points, dt=self.dt, times=self.times, loop=loop)

    def unrolled(self, steps: int) -> Trajectory:
        """The first ``steps`` points of the infinite behaviour, as a finite trajectory (no
        loop) with steps of :attr:`dt`: the cycle is repeated (or, with ``loop=None``, the
        last point) until ``steps`` points are there; ``steps <= T`` truncates."""
        if isinstance(steps, bool) or not isinstance(steps, int | np.integer) or steps < 1:
            raise TrajectoryError(f"steps must be a positive int, got {steps!r}")
        k = self.T - 1 if self.loop is None else self.loop
        idx = np.arange(int(steps))
        idx = np.where(idx < self.T, idx, k + (idx - k) % (self.T - k))  # (steps,)
        return Trajectory(self.points[idx], dt=self.dt)

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Trajectory):
            return NotImplemented
        return (self.points.shape == other.points.shape
                and self.loop == other.loop
                and bool(np.array_equal(self.points, other.points))
                and bool(np.array_equal(self.times, other.times)))

    __hash__ = None  # type: ignore[assignment]

    def __repr__(self) -> str:
        loop = "" if self.loop is None else f", loop={self.loop}"
        return f"Trajectory(T={self.T}, dim={self.dim}, dt={self.dt:g}{loop})"

    # -- files ---------------------------------------------------------------------------

    @classmethod
    def load(cls, path: str | Path, *, dt: float | None = None,
             dim: int | None = None) -> Trajectory:
        """Read a trajectory from ``.csv``, ``.npz`` or ``.json``.

        ``dt`` is the step for files without time information (default 0.1); ``dim``, when
        given, is the dimension the file must have. Errors name the file and row.
        """
        from ltlkit import _trajectory_io

        path = Path(path)
        try:
            traj = _trajectory_io.read(path, cls, dt=dt)
        except TrajectoryError as exc:
            raise TrajectoryError(_io.prefixed(path, exc)) from None
        if dim is not None and traj.dim != dim:
            raise TrajectoryError(f"{path}: wrong dimension: the file has {traj.dim} "
                                  f"coordinates per row, expected {dim}")
        return traj

    def save(self, path: str | Path) -> Path:
        """Write to ``.csv`` (header ``x,y[,z],t``), ``.npz`` or ``.json`` by suffix, replacing
        the file atomically (a failed or killed write leaves an earlier file intact); raises
        :class:`TrajectoryError` naming the file when it cannot be written."""
        from ltlkit import _trajectory_io

        path = Path(path)
        _trajectory_io.write(self, path)
        return path


def _as_points(points: Any) -> np.ndarray:
    """Validate and copy points into a float array ``(T, d)``."""
    if isinstance(points, np.ndarray):
        arr = points
    else:
        rows = list(points) if isinstance(points, Iterable) else points
        if isinstance(rows, list) and rows and all(isinstance(r, Sequence) for r in rows):
            lengths = {len(r) for r in rows}
            if len(lengths) > 1:
                want = len(rows[0])
                i = next(k for k, r in enumerate(rows) if len(r) != want)
                raise TrajectoryError(f"row {i + 1}: ragged rows: expected {want} "
                                      f"coordinates, got {len(rows[i])}")
        try:
            arr = np.asarray(rows, dtype=float)
        except (TypeError, ValueError) as exc:
            raise TrajectoryError(f"points must be numbers: {exc}") from None
    if arr.ndim != 2:
        raise TrajectoryError(f"points must be a (T, d) array, got shape {arr.shape}")
    if arr.shape[0] == 0:
        raise TrajectoryError("empty trajectory: no points")
    if arr.shape[1] == 0:
        raise TrajectoryError("points have dimension 0")
    try:
        arr = np.array(arr, dtype=float)
    except (TypeError, ValueError) as exc:
        raise TrajectoryError(f"points must be numbers: {exc}") from None
    bad = np.argwhere(~np.isfinite(arr))
    if bad.size:
        r, c = bad[0]
        raise TrajectoryError(f"row {r + 1}, coordinate {c + 1}: value is not finite "
                              f"({arr[r, c]})")
    return arr


# ----------------------------------------------------------------------------- Trace

@dataclass(frozen=True, eq=False)
class Trace:
    """A sequence of valuations: ``valuations[t, j]`` is whether ``aps[j]`` holds at step t.

    ``aps`` are unique proposition names (any order; :meth:`columns` reorders); ``valuations``
    ``(T, n_ap)`` bool with T >= 1. ``points`` ``(T, d)`` and ``workspace`` (a name) are kept
    when the trace came from a trajectory, so a verdict can say where something happened;
    ``source`` is the file it was read from (:meth:`load`), for messages. A trace's ``aps``
    are the propositions it *mentions*; a monitor warns about those its formula does not use
    (:meth:`ltlkit.monitor.Monitor.check`). ``loop=k`` (``0 <= k < T``): the infinite word
    ``u · v^ω`` with ``u = valuations[:k]``, ``v = valuations[k:]`` (``loop=None``: the last
    valuation repeats). Raises :class:`~ltlkit.errors.TraceError` for bad input.
    """

    aps: tuple[str, ...]
    valuations: np.ndarray  # (T, n_ap) bool
    points: np.ndarray | None = field(default=None)  # (T, d)
    workspace: str | None = None
    source: str | None = None  # the file it was read from, if any
    loop: int | None = None  # the step the last one goes back to; None: the last one repeats

    def __post_init__(self) -> None:
        aps = tuple(self.aps) if not isinstance(self.aps, str) else (self.aps,)
        for ap in aps:
            why = check_ap_name(ap)
            if why:
                raise TraceError(why)
        dup = sorted(a for a, n in Counter(aps).items() if n > 1)
        if dup:
            raise TraceError(f"duplicate proposition {dup[0]!r} in aps")
        vals = np.asarray(self.valuations)
        if vals.ndim != 2 or vals.shape[1] != len(aps):
            raise TraceError(f"valuations must have shape (T, {len(aps)}) for aps {aps}, "
                             f"got {vals.shape}")
        if vals.shape[0] == 0:
            raise TraceError("empty trace: no steps")
        if vals.dtype != bool:
            ok = np.isin(vals, (0, 1))
            if not ok.all():
                t, j = np.argwhere(~ok)[0]
                raise TraceError(f"step {t}, proposition {aps[j]!r}: expected 0 or 1, got "
                                 f"{vals[t, j]!r}")
        vals = np.array(vals, dtype=bool)
        vals.setflags(write=False)
        object.__setattr__(self, "aps", aps)
        object.__setattr__(self, "valuations", vals)
        object.__setattr__(self, "loop", check_loop(self.loop, vals.shape[0], TraceError))
        if self.points is not None:
            pts = np.array(self.points, dtype=float)
            if pts.ndim != 2 or pts.shape[0] != vals.shape[0]:
                raise TraceError(f"points must have shape ({vals.shape[0]}, d), got {pts.shape}")
            pts.setflags(write=False)
            object.__setattr__(self, "points", pts)

    @property
    def T(self) -> int:
        """Number of steps."""
        return int(self.valuations.shape[0])

    def __len__(self) -> int:
        return self.T

    @property
    def lasso_loop(self) -> int:
        """The step the infinite word goes back to: ``loop``, or ``T - 1`` when it is None."""
        return self.T - 1 if self.loop is None else self.loop

    def with_loop(self, loop: int | None) -> Trace:
        """The same valuations (points, workspace, source) with ``loop``."""
        return replace(self, loop=loop)

    def sets(self) -> list[frozenset[str]]:
        """The true propositions at each step."""
        names = np.array(self.aps, dtype=object)
        return [frozenset(names[row].tolist()) for row in self.valuations]

    def columns(self, aps: Sequence[str], *, missing: str = "false") -> np.ndarray:
        """Valuations ``(T, len(aps))`` with columns in the order of ``aps``.

        A proposition the trace does not have is all false (``missing="false"``) or raises
        :class:`~ltlkit.errors.TraceError` (``missing="error"``).
        """
        index = {a: j for j, a in enumerate(self.aps)}
        out = np.zeros((self.T, len(aps)), dtype=bool)  # (T, n)
        for k, ap in enumerate(aps):
            j = index.get(ap)
            if j is None:
                if missing == "error":
                    raise TraceError(f"proposition {ap!r} is not in the trace "
                                     f"(it has {', '.join(self.aps) or 'none'})")
                continue
            out[:, k] = self.valuations[:, j]
        return out

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Trace):
            return NotImplemented
        return self.T == other.T and self.loop == other.loop and self.sets() == other.sets()

    __hash__ = None  # type: ignore[assignment]

    def __repr__(self) -> str:
        loop = "" if self.loop is None else f", loop={self.loop}"
        return f"Trace(T={self.T}, aps={self.aps}{loop})"

    # -- constructors --------------------------------------------------------------------

    @classmethod
    def from_trajectory(cls, trajectory: Trajectory, workspace: Workspace | str) -> Trace:
        """Label every point of ``trajectory`` with ``workspace`` (a Workspace, ``"kitchen"`` or
        a file); columns are ``workspace.aps``; the trace keeps the trajectory's loop."""
        from ltlkit.workspace import Workspace

        ws = Workspace.resolve(workspace)
        vals = ws.label(trajectory.points)  # (T, n_ap)
        return cls(ws.aps, vals, points=trajectory.points, workspace=ws.name,
                   loop=trajectory.loop)

    @classmethod
    def from_sets(cls, sets: Iterable[Iterable[str]], aps: Sequence[str] | None = None, *,
                  loop: int | None = None) -> Trace:
        """From one collection of true propositions per step.

        ``aps`` fixes the columns (and may list propositions that are never true); by default
        it is the sorted union of all propositions that occur. ``loop`` as in the class.
        """
        steps: list[list[str]] = []
        for t, step in enumerate(sets):
            if isinstance(step, str) or not isinstance(step, Iterable):
                raise TraceError(f"step {t}: expected a list of propositions, got {step!r}")
            items = list(step)
            for ap in items:
                why = check_ap_name(ap)
                if why:
                    raise TraceError(f"step {t}: {why}")
            steps.append(items)
        if not steps:
            raise TraceError("empty trace: no steps")
        if aps is None:
            aps = sorted({a for s in steps for a in s})
        aps = tuple(aps)
        index = {a: j for j, a in enumerate(aps)}
        vals = np.zeros((len(steps), len(aps)), dtype=bool)  # (T, n_ap)
        for t, items in enumerate(steps):
            for ap in items:
                j = index.get(ap)
                if j is None:
                    raise TraceError(f"step {t}: proposition {ap!r} is not one of the "
                                     f"declared aps {list(aps)}")
                vals[t, j] = True
        return cls(aps, vals, loop=loop)

    @classmethod
    def from_word(cls, text: str, aps: Sequence[str] | None = None) -> Trace:
        """From Spot's word syntax: ``"a; !a & b; cycle{c; d}"`` is the prefix ``a``,
        ``!a & b`` then ``c; d`` forever (``loop=2``). A step is a conjunction of literals
        (``1`` for nothing true); propositions a step does not name are false. Text without
        ``cycle{...}`` is a finite trace (``loop=None``). ``aps`` fixes the columns (default:
        the propositions the word names, sorted)."""
        from ltlkit import _trace_io

        return _trace_io.from_word(text, cls, aps=aps)

    def to_word(self) -> str:
        """Spot's word syntax, every proposition named in every step (``a & !b; cycle{!a &
        b}``); ``spot.parse_word`` reads it when the trace has a loop. Without a loop there is
        no ``cycle{...}``: write ``trace.with_loop(trace.T - 1)`` for the lasso reading."""
        from ltlkit import _trace_io

        return _trace_io.to_word(self)

    @classmethod
    def load(cls, path: str | Path) -> Trace:
        """Read a trace from ``.json``, ``.csv`` or ``.word`` (see the module docstring)."""
        from ltlkit import _trace_io

        path = Path(path)
        try:
            if path.suffix.lower() == ".json":
                trace = _trace_io.from_json(_io.read_json(path, TraceError), cls)
            elif path.suffix.lower() == ".csv":
                trace = _trace_io.from_csv(_io.read_text(path, TraceError), cls)
            elif path.suffix.lower() == _trace_io.WORD_SUFFIX:
                trace = _trace_io.from_word(_io.read_text(path, TraceError), cls)
            else:
                raise TraceError("unsupported trace format (use .json, .csv or .word)")
        except TraceError as exc:
            raise TraceError(_io.prefixed(path, exc)) from None
        return replace(trace, source=str(path))

    def save(self, path: str | Path) -> Path:
        """Write to ``.json`` (``{"aps": [...], "trace": [[...], ...], "loop": k}``), ``.csv``
        (0/1, a ``# loop: k`` line first) or ``.word`` (:meth:`to_word`); ``loop`` only when set.

        The file is replaced atomically; raises :class:`TraceError` naming the file when it
        cannot be written.
        """
        from ltlkit import _trace_io

        path = Path(path)
        _trace_io.write(self, path)
        return path
