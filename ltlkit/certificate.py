"""Certificates: what a trajectory was checked to satisfy, in a form anyone can re-check.

A :class:`Certificate` records the formula and semantics, the monitor's verdict and deciding
step, the workspace (name and content hash), the motion bounds and the measured maxima, and the
solver statuses. :meth:`Certificate.verify` recomputes every claim from the trajectory and the
workspace and lists each mismatch; an empty list means the trajectory is certified.

A trajectory with a loop (``Trajectory(..., loop=k)``, semantics ``lasso``) is certified as the
infinite behaviour: the certificate records ``loop``, the verdict is the monitor's over
``u · v^ω``, and the measured maxima include the seam, the step from the last point back to
``points[k]`` (one ``dt``) and the accelerations on either side of it. The ``loop`` field is
written only when set, so certificates without one read as before.
"""
from __future__ import annotations

import json
import math
from dataclasses import MISSING, asdict, dataclass, fields
from pathlib import Path
from typing import Any, Literal, get_args

import numpy as np

from ltlkit import _io
from ltlkit._types import SEMANTICS as _SEMANTICS
from ltlkit.errors import DataError

__all__ = ["BOUND_RTOL", "Certificate", "workspace_monitor"]

BOUND_RTOL = 1e-9  # relative tolerance on the speed and acceleration bounds
SCHEMA = "ltlkit.certificate/1"
MAX_BYTES = 1 << 20  # a certificate file larger than this (1 MiB) is refused unread
Norm = Literal["box", "l2"]
_VERDICTS = ("satisfied", "violated", "inconclusive")


def _version() -> str:
    from ltlkit import __version__

    return __version__


@dataclass(frozen=True)
class Certificate:
    """A checkable record that a trajectory satisfies (or not) a formula within bounds."""

    formula: str  # Spot-syntax text of the formula
    semantics: str  # "finite" | "lasso" | "rv"
    verdict: str  # "satisfied" | "violated" | "inconclusive"
    step: int  # the step that decided the verdict
    workspace: str  # workspace name
    workspace_hash: str  # Workspace.content_hash() (SHA-256 hex)
    vmax: float
    amax: float
    dt: float
    norm: str  # "box" (per-axis bounds) | "l2" (Euclidean bounds)
    max_speed: float  # measured, by finite differences in ``norm``
    max_accel: float
    bounds_ok: bool  # max_speed <= vmax and max_accel <= amax (to BOUND_RTOL relative)
    solver_statuses: tuple[str, ...] = ()
    ltlkit_version: str = ""
    length: int = 0  # T, the number of points (0: not recorded)
    rounds: int = 0  # repair rounds that were needed (0: plain smoothing sufficed)
    loop: int | None = None  # the step the last point goes back to (None: no loop)

    def __post_init__(self) -> None:
        if self.semantics not in _SEMANTICS:
            raise DataError(f"certificate field 'semantics': {_io.short(self.semantics)} is not "
                            f"one of {', '.join(_SEMANTICS)}")
        if self.verdict not in _VERDICTS:
            raise DataError(f"certificate field 'verdict': {_io.short(self.verdict)} is not "
                            f"one of {', '.join(_VERDICTS)}")
        if self.norm not in get_args(Norm):
            raise DataError(f"certificate field 'norm': {_io.short(self.norm)} is not 'box' or "
                            "'l2'")
        for name in ("vmax", "amax", "dt"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise DataError(f"certificate field {name!r}: expected a positive number, "
                                f"got {_io.short(value)}")
        for name in ("step", "length", "rounds"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 0:
                raise DataError(f"certificate field {name!r}: expected an integer >= 0, "
                                f"got {_io.short(value)}")
        for name in ("max_speed", "max_accel"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)) or value < 0:
                raise DataError(f"certificate field {name!r}: expected a number >= 0, "
                                f"got {_io.short(value)}")
        if self.loop is not None:
            if isinstance(self.loop, bool) or not isinstance(self.loop, int) or self.loop < 0:
                raise DataError(f"certificate field 'loop': expected a step number (an integer "
                                f">= 0) or null, got {_io.short(self.loop)}")
            if self.length and self.loop >= self.length:
                raise DataError(f"certificate field 'loop': step {self.loop} is past the last "
                                f"point (length {self.length})")
            if self.semantics != "lasso":
                raise DataError(f"certificate field 'loop': a loop is an infinite behaviour, "
                                f"certified under semantics 'lasso', not "
                                f"{_io.short(self.semantics)}")
        if not isinstance(self.bounds_ok, bool):
            raise DataError(f"certificate field 'bounds_ok': expected true or false, "
                            f"got {_io.short(self.bounds_ok)}")
        for name in ("formula", "workspace", "workspace_hash"):
            if not isinstance(getattr(self, name), str):
                raise DataError(f"certificate field {name!r}: expected text, "
                                f"got {_io.short(getattr(self, name))}")
        object.__setattr__(self, "solver_statuses", tuple(str(s) for s in self.solver_statuses))
        if not self.ltlkit_version:
            object.__setattr__(self, "ltlkit_version", _version())

    @property
    def ok(self) -> bool:
        """True when the verdict is "satisfied" and the bounds hold."""
        return self.verdict == "satisfied" and self.bounds_ok

    # -- construction ------------------------------------------------------------------------
    @classmethod
    def issue(cls, trajectory: Any, formula: Any, workspace: Any, *, vmax: float, amax: float,
              dt: float | None = None, semantics: str = "finite", norm: str = "box",
              solver_statuses: tuple[str, ...] = (), rounds: int = 0) -> Certificate:
        """Check ``trajectory`` now (monitor and bounds) and record the outcome; its loop, if
        any, is recorded and checked (semantics ``lasso``, bounds across the seam)."""
        from ltlkit.workspace import Workspace

        ws = Workspace.resolve(workspace)
        points = _points(trajectory)
        loop = getattr(trajectory, "loop", None)
        step_dt = float(dt if dt is not None else getattr(trajectory, "dt", 0.1))
        monitor, cols = workspace_monitor(formula, semantics, ws)
        verdict = monitor.check(ws.label(points)[:, cols], loop=loop)
        speed, accel = _motion(points, step_dt, norm, loop)
        ok = speed <= vmax * (1 + BOUND_RTOL) and accel <= amax * (1 + BOUND_RTOL)
        return cls(formula=monitor.formula, semantics=semantics, verdict=verdict.verdict,
                   step=int(verdict.step), workspace=ws.name,
                   workspace_hash=ws.content_hash(), vmax=float(vmax), amax=float(amax),
                   dt=step_dt, norm=norm, max_speed=speed, max_accel=accel, bounds_ok=bool(ok),
                   solver_statuses=tuple(solver_statuses), length=int(points.shape[0]),
                   rounds=rounds, loop=loop)

    # -- checking ----------------------------------------------------------------------------
    def verify(self, trajectory: Any, workspace: Any) -> list[str]:
        """Every way ``trajectory`` and ``workspace`` disagree with this certificate.

        Recomputes the workspace hash, length, loop, time step, maximum speed and
        acceleration, whether the bounds hold, and the monitor's verdict and step. Empty list =
        certified. A trajectory with a loop must have the certificate's loop; a bare array of
        points is read with the certificate's loop.
        """
        from ltlkit.workspace import Workspace

        ws = Workspace.resolve(workspace)
        points = _points(trajectory)
        problems = []
        if ws.content_hash() != self.workspace_hash:
            problems.append(f"workspace {ws.name!r} has hash {ws.content_hash()[:12]}..., the "
                            f"certificate was issued for {self.workspace!r} "
                            f"({self.workspace_hash[:12]}...)")
        if self.length and points.shape[0] != self.length:
            problems.append(f"trajectory has {points.shape[0]} points, certificate says "
                            f"{self.length}")
        loop = getattr(trajectory, "loop", self.loop)
        if loop != self.loop:
            problems.append(f"trajectory loop is {_loop_text(loop)}, certificate loop is "
                            f"{_loop_text(self.loop)}")
        elif loop is not None and loop >= points.shape[0]:
            problems.append(f"certificate loop {loop} is past the trajectory's last point "
                            f"({points.shape[0]} points)")
            return problems
        traj_dt = getattr(trajectory, "dt", None)
        if traj_dt is not None and not math.isclose(float(traj_dt), self.dt, rel_tol=1e-9):
            problems.append(f"trajectory dt = {float(traj_dt):.6g}, certificate dt = "
                            f"{self.dt:.6g}")
        problems += self._check_bounds(points)
        if problems and any("workspace" in p for p in problems):
            return problems  # labels of another workspace mean nothing here
        monitor, cols = workspace_monitor(self.formula, self.semantics, ws)
        verdict = monitor.check(ws.label(points)[:, cols], loop=self.loop)
        if verdict.verdict != self.verdict or verdict.step != self.step:
            problems.append(f"monitor says {verdict.verdict} at step {verdict.step} "
                            f"({verdict.reason}); certificate says {self.verdict} at step "
                            f"{self.step}")
        return problems

    def _check_bounds(self, points: np.ndarray) -> list[str]:
        problems = []
        speed, accel = _motion(points, self.dt, self.norm, self.loop)
        for what, got, claimed, bound in (("speed", speed, self.max_speed, self.vmax),
                                          ("acceleration", accel, self.max_accel, self.amax)):
            if not math.isclose(got, claimed, rel_tol=1e-6, abs_tol=1e-12):
                problems.append(f"max {what} is {got:.9g}, certificate says {claimed:.9g}")
            within = got <= bound * (1 + BOUND_RTOL)
            if self.bounds_ok and not within:
                problems.append(f"max {what} {got:.9g} exceeds the bound {bound:.9g}")
            if not self.bounds_ok and within and what == "acceleration" and (
                    speed <= self.vmax * (1 + BOUND_RTOL)):
                problems.append("certificate says the bounds fail, but they hold")
        return problems

    # -- serialization -----------------------------------------------------------------------
    def to_dict(self) -> dict[str, Any]:
        """A JSON-ready dict (with a ``schema`` tag)."""
        doc = asdict(self)
        doc["solver_statuses"] = list(self.solver_statuses)
        if self.loop is None:
            del doc["loop"]  # certificates without a loop read as before
        return {"schema": SCHEMA, **doc}

    def to_json(self, indent: int | None = 2) -> str:
        """JSON text; :meth:`from_json` reads it back to an equal certificate."""
        return json.dumps(self.to_dict(), indent=indent, sort_keys=False)

    @classmethod
    def from_dict(cls, doc: Any, *, source: str = "<dict>") -> Certificate:
        """Read a certificate document; raises :class:`DataError` naming the field."""
        if not isinstance(doc, dict):
            raise DataError(f"{source}: a certificate must be a JSON object")
        schema = doc.get("schema", SCHEMA)
        if schema != SCHEMA:
            raise DataError(f"{source}: unknown certificate schema {_io.short(schema)} "
                            f"(expected {SCHEMA!r})")
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(doc) - known - {"schema"})
        if unknown:
            raise DataError(f"{source}: unknown certificate field(s) "
                            f"{', '.join(_io.short(u) for u in unknown[:5])}"
                            f"{', ...' if len(unknown) > 5 else ''}")
        required = [f.name for f in fields(cls)
                    if f.default is MISSING and f.default_factory is MISSING]
        missing = [name for name in required if name not in doc]
        if missing:
            raise DataError(f"{source}: certificate lacks field(s) {', '.join(missing)}")
        kwargs = {k: v for k, v in doc.items() if k != "schema"}
        kwargs["solver_statuses"] = tuple(kwargs.get("solver_statuses", ()))
        try:
            return cls(**kwargs)
        except DataError as exc:
            raise DataError(f"{source}: {exc}") from None

    @classmethod
    def from_json(cls, text: str, *, source: str = "<json>") -> Certificate:
        """Parse :meth:`to_json` output."""
        try:
            doc = _io.loads_json(text, DataError)  # a key given twice is refused
        except DataError as exc:
            raise DataError(f"{source}: {exc}") from None
        return cls.from_dict(doc, source=source)

    def save(self, path: str | Path) -> Path:
        """Write the JSON to ``path``; returns the path.

        The file is replaced atomically: a failed write leaves an earlier file intact. Raises
        :class:`DataError` ``"<path>: cannot write (<reason>)"`` when it cannot.
        """
        p = Path(path)
        _io.write_text(p, self.to_json() + "\n", DataError)
        return p

    @classmethod
    def load(cls, path: str | Path) -> Certificate:
        """Read a certificate written by :meth:`save`."""
        p = Path(path)
        try:
            text = _io.read_text(p, DataError, limit=MAX_BYTES)
        except DataError as exc:
            raise DataError(f"cannot read certificate {p}: {exc}") from None
        return cls.from_json(text, source=str(p))


def workspace_monitor(formula: Any, semantics: str, ws: Any) -> tuple[Any, list[int]]:
    """A monitor over the formula's own propositions and their columns in ``ws.label``.

    Raises :class:`~ltlkit.errors.FormulaError` naming a proposition the workspace lacks.
    """
    from ltlkit.errors import FormulaError
    from ltlkit.monitor import Monitor

    monitor = Monitor(formula, semantics)  # type: ignore[arg-type]
    missing = [a for a in monitor.aps if a not in ws.aps]
    if missing:
        raise FormulaError(f"proposition(s) {', '.join(missing)} of {monitor.formula!r} are not "
                           f"in workspace {ws.name!r}")
    return monitor, [ws.aps.index(a) for a in monitor.aps]


def _points(trajectory: Any) -> np.ndarray:
    pts = np.asarray(getattr(trajectory, "points", trajectory), dtype=float)
    if pts.ndim != 2 or pts.shape[0] < 1:
        raise DataError(f"expected a trajectory of shape (T, d), got {pts.shape}")
    return pts


def _loop_text(loop: int | None) -> str:
    return "none" if loop is None else f"step {loop}"


def _motion(points: np.ndarray, dt: float, norm: str,
            loop: int | None = None) -> tuple[float, float]:
    """Max speed and acceleration of ``points (T, d)`` by finite differences, as the smoothers
    measure them: per-axis magnitude for ``box``, Euclidean norm for ``l2``. With a loop ``k``
    the points are followed by ``points[k]`` and the point after it in the cycle, which adds
    every difference of the infinite behaviour that crosses the seam."""
    if loop is not None:
        T = points.shape[0]
        points = points[[*range(T), loop, loop + 1 if loop + 1 < T else loop]]  # (T+2, d)
    def biggest(diffs: np.ndarray) -> float:
        if not diffs.size:
            return 0.0
        size = np.abs(diffs).max(axis=1) if norm == "box" else np.linalg.norm(diffs, axis=1)
        return float(size.max())
    return (biggest(np.diff(points, axis=0) / dt),
            biggest(np.diff(points, 2, axis=0) / (dt * dt)))
