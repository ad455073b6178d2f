"""Workspaces: named regions whose membership defines the atomic propositions.

A :class:`Workspace` holds :class:`~ltlkit.region.Region` objects (boxes, discs/balls, convex
polygons) of one dimension inside ``bounds``. Each region is an atomic proposition named after
it; a region may carry extra propositions (``props``): the kitchen's burners both carry ``hot``.
A proposition is true at a point when the point lies in at least one region that is named
after it or carries it. **Borders are inclusive** (absolute tolerance
:data:`~ltlkit.region.TOLERANCE` = 1e-9).

:meth:`Workspace.label` maps points ``(..., T, d)`` to valuations ``(..., T, n_ap)`` in the
order of :attr:`Workspace.aps` (sorted). The file format (YAML or JSON) is in
``docs/workspace.md``; :meth:`Workspace.kitchen` is the embedded default modelled on the
NatSGLD kitchen.
"""
from __future__ import annotations

import difflib
import functools
import hashlib
import json
import logging
import os
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from ltlkit.errors import ConfigError, TrajectoryError, WorkspaceError
from ltlkit.region import DISC_SIDES, TOLERANCE, Region, RegionKind

if TYPE_CHECKING:  # pragma: no cover
    from matplotlib.axes import Axes

    from ltlkit.trajectory import Trajectory

__all__ = ["DISC_SIDES", "TOLERANCE", "Region", "RegionKind", "Workspace", "kitchen",
           "validate_start"]

log = logging.getLogger(__name__)

_BLOCK = 1 << 22  # bools per temporary when boxes are tested in blocks (4 MiB)


@dataclass(frozen=True, eq=False)
class Workspace:
    """Regions of one dimension d inside ``bounds = (lo (d,), hi (d,))``.

    ``bounds`` defaults to the unit square/cube; every region must lie inside it. Region names
    are unique. Raises :class:`~ltlkit.errors.WorkspaceError` for duplicate names, mixed
    dimensions, regions outside the bounds, or no regions.
    """

    regions: tuple[Region, ...]
    # (lo (d,), hi (d,)); None means the unit square/cube. Always a pair after construction.
    bounds: tuple[tuple[float, ...], tuple[float, ...]] = None  # type: ignore[assignment]
    name: str = "workspace"
    description: str = ""

    def __post_init__(self) -> None:
        regions = tuple(self.regions)
        if not regions:
            raise WorkspaceError(f"workspace {self.name!r} has no regions")
        for r in regions:
            if not isinstance(r, Region):
                raise WorkspaceError(f"workspace {self.name!r}: expected Region objects, "
                                     f"got {type(r).__name__}")
        dims = {r.dim for r in regions}
        if len(dims) > 1:
            which = ", ".join(f"{r.name} ({r.dim}-D)" for r in regions)
            raise WorkspaceError(f"workspace {self.name!r}: regions of different dimensions "
                                 f"(dimension mismatch): {which}")
        d = dims.pop()
        seen: set[str] = set()
        for r in regions:
            if r.name in seen:
                raise WorkspaceError(f"workspace {self.name!r}: duplicate region name {r.name!r}")
            seen.add(r.name)
        lo, hi = self._check_bounds(d)
        boxes = np.array([r.bbox for r in regions])  # (n_regions, 2, d): one test for all
        outside = np.any(boxes[:, 0] < lo - TOLERANCE, axis=1) | np.any(
            boxes[:, 1] > hi + TOLERANCE, axis=1)  # (n_regions,)
        if outside.any():
            r = regions[int(np.argmax(outside))]
            raise WorkspaceError(f"workspace {self.name!r}: region {r.name!r} extends "
                                 f"outside the bounds {lo.tolist()}..{hi.tolist()}")
        aps = tuple(sorted({a for r in regions for a in r.aps}))
        index = {a: j for j, a in enumerate(aps)}
        object.__setattr__(self, "regions", regions)
        object.__setattr__(self, "bounds", (tuple(lo.tolist()), tuple(hi.tolist())))
        object.__setattr__(self, "_aps", aps)
        object.__setattr__(self, "_columns", [[index[a] for a in r.aps] for r in regions])
        object.__setattr__(self, "_by_name", {r.name: r for r in regions})
        box_rows = [i for i, r in enumerate(regions) if r.kind == "box"]
        box_lo = np.array([regions[i].lo for i in box_rows], dtype=float).reshape(-1, d)
        box_hi = np.array([regions[i].hi for i in box_rows], dtype=float).reshape(-1, d)
        # boxes are tested all at once, against bounds widened by the tolerance (n_box, d)
        object.__setattr__(self, "_boxes", (np.array(box_rows, dtype=np.intp),
                                            box_lo - TOLERANCE, box_hi + TOLERANCE))
        object.__setattr__(self, "_others", [i for i, r in enumerate(regions)
                                             if r.kind != "box"])

    def _check_bounds(self, d: int) -> tuple[np.ndarray, np.ndarray]:
        if self.bounds is None:
            return np.zeros(d), np.ones(d)
        try:
            lo, hi = (np.asarray(b, dtype=float) for b in self.bounds)
        except (TypeError, ValueError):
            raise WorkspaceError(f"workspace {self.name!r}: bounds must be (lo, hi) lists of "
                                 f"numbers, got {self.bounds!r}") from None
        if lo.shape != (d,) or hi.shape != (d,):
            raise WorkspaceError(f"workspace {self.name!r}: bounds must have {d} coordinates "
                                 f"each to match the regions (dimension mismatch)")
        if not (np.isfinite(lo).all() and np.isfinite(hi).all() and np.all(hi > lo)):
            raise WorkspaceError(f"workspace {self.name!r}: bounds need finite lo < hi, got "
                                 f"{lo.tolist()}..{hi.tolist()}")
        return lo, hi

    # -- propositions --------------------------------------------------------------------

    @property
    def aps(self) -> tuple[str, ...]:
        """All propositions, sorted: region names and the props they carry."""
        return self._aps  # type: ignore[attr-defined]

    @property
    def dim(self) -> int:
        """Spatial dimension d."""
        return self.regions[0].dim

    @property
    def names(self) -> tuple[str, ...]:
        """Region names in file order."""
        return tuple(r.name for r in self.regions)

    def region(self, name: str) -> Region:
        """The region called ``name``; WorkspaceError (with suggestions) if there is none."""
        found = self._by_name.get(name)  # type: ignore[attr-defined]
        if found is None:
            raise WorkspaceError(f"workspace {self.name!r} has no region {name!r}"
                                 + _suggest(name, self.names))
        return found

    def regions_with(self, ap: str) -> tuple[Region, ...]:
        """The regions where ``ap`` holds (named ``ap`` or carrying it)."""
        if ap not in self.aps:
            raise WorkspaceError(f"workspace {self.name!r} has no proposition {ap!r}"
                                 + _suggest(ap, self.aps))
        return tuple(r for r in self.regions if ap in r.aps)

    def label(self, points: Any) -> np.ndarray:
        """Valuations ``(..., n_ap)`` bool of points ``(..., d)`` (e.g. ``(B, T, d)``), columns
        in :attr:`aps` order. Borders are inclusive.

        Raises :class:`~ltlkit.errors.TrajectoryError` naming the first non-finite point (its
        step, and its trajectory in a batch): a NaN or infinite point lies in no region, so
        labelling it would quietly satisfy every ``G !region``.
        """
        p = self._points(points)
        rows = self._membership_rows(p.reshape(-1, self.dim))  # (n_regions, N)
        out = np.zeros((len(self.aps), rows.shape[1]), dtype=bool)  # (n_ap, N)
        for inside, cols in zip(rows, self._columns, strict=True):  # type: ignore[attr-defined]
            for j in cols:
                out[j] |= inside
        return np.ascontiguousarray(out.T).reshape((*p.shape[:-1], len(self.aps)))

    def membership(self, points: Any) -> np.ndarray:
        """Region membership ``(..., n_regions)`` bool of points ``(..., d)``, columns in
        region (file) order; borders inclusive. Non-finite points raise
        :class:`~ltlkit.errors.TrajectoryError` as in :meth:`label`."""
        p = self._points(points)
        rows = self._membership_rows(p.reshape(-1, self.dim))  # (n_regions, N)
        return np.ascontiguousarray(rows.T).reshape((*p.shape[:-1], len(self.regions)))

    def _points(self, points: Any) -> np.ndarray:
        """Points ``(..., d)`` as floats: the workspace's dimension and finite."""
        try:
            p = np.asarray(points, dtype=float)
        except (TypeError, ValueError) as exc:
            raise TrajectoryError(f"points must be numbers: {exc}") from None
        if p.ndim == 0 or p.shape[-1] != self.dim:
            raise WorkspaceError(f"workspace {self.name!r} is {self.dim}-D but the points have "
                                 f"shape {p.shape} (dimension mismatch)")
        finite = np.isfinite(p).all(axis=-1)  # (...)
        if not finite.all():
            index = tuple(int(i) for i in np.argwhere(~finite)[0])
            raise TrajectoryError(f"{_position(index)}: point "
                                  f"({', '.join(f'{v:g}' for v in p[index])}) is not finite; "
                                  "a NaN or infinite point cannot be labelled")
        return p

    def _membership_rows(self, flat: np.ndarray) -> np.ndarray:
        """Membership ``(n_regions, N)`` of points ``(N, d)``, one coordinate column at a time
        (no (N, d) temporaries per region); boxes in blocks of rows at once, so ten thousand
        regions cost a few numpy calls, not ten thousand."""
        coords = [np.ascontiguousarray(flat[:, k]) for k in range(self.dim)]  # d x (N,)
        N = flat.shape[0]
        out = np.empty((len(self.regions), N), dtype=bool)  # (n_regions, N)
        box_rows, lo, hi = self._boxes  # type: ignore[attr-defined]
        step = max(1, _BLOCK // max(N, 1))  # boxes per block: temporaries of ~_BLOCK bools
        for start in range(0, len(box_rows), step):
            rows = slice(start, start + step)
            inside = np.ones((len(box_rows[rows]), N), dtype=bool)  # (b, N)
            for k, x in enumerate(coords):
                inside &= (x >= lo[rows, k, None]) & (x <= hi[rows, k, None])
            out[box_rows[rows]] = inside
        for i in self._others:  # type: ignore[attr-defined]
            r, row = self.regions[i], out[i]
            if r.kind == "disc":
                d2 = sum((x - c) ** 2 for x, c in zip(coords, r.center or (), strict=True))
                np.less_equal(d2, (float(r.radius or 0.0) + TOLERANCE) ** 2, out=row)
            else:
                row[:] = r.contains(flat)
        return out

    def where(self, point: Sequence[float]) -> tuple[str, ...]:
        """Names of the regions that contain one point ``(d,)``, in file order."""
        p = np.asarray(point, dtype=float).reshape(1, -1)
        if p.shape[1] != self.dim:
            raise WorkspaceError(f"workspace {self.name!r} is {self.dim}-D but the point has "
                                 f"{p.shape[1]} coordinates (dimension mismatch)")
        inside = self._membership_rows(p)[:, 0]  # (n_regions,)
        return tuple(self.regions[i].name for i in np.flatnonzero(inside))

    def describe(self, point: Sequence[float]) -> str:
        """One-line description of a point, e.g. ``(0.50, 0.60) in stove, burner_left``."""
        coords = ", ".join(f"{v:.2f}" for v in np.asarray(point, dtype=float))
        inside = self.where(point)
        return f"({coords}) " + (f"in {', '.join(inside)}" if inside else "in free space")

    def in_bounds(self, points: Any) -> np.ndarray:
        """Whether points ``(..., d)`` lie inside the workspace bounds ``(...)``."""
        p = np.asarray(points, dtype=float)
        lo, hi = (np.array(b) for b in self.bounds)
        return np.all((p >= lo - TOLERANCE) & (p <= hi + TOLERANCE), axis=-1)

    # -- identity and files --------------------------------------------------------------

    def to_dict(self) -> dict[str, Any]:
        """The workspace as a file document (see ``docs/workspace.md``)."""
        lo, hi = self.bounds
        doc: dict[str, Any] = {"name": self.name}
        if self.description:
            doc["description"] = self.description
        doc["bounds"] = [list(lo), list(hi)]
        doc["regions"] = [r.to_dict() for r in self.regions]
        return doc

    def content_hash(self) -> str:
        """SHA-256 (hex) of the canonical JSON of the geometry and propositions (names,
        kinds, coordinates, props, bounds; not colours, aliases or descriptions)."""
        doc = self.to_dict()
        doc.pop("description", None)
        for r in doc["regions"]:
            for key in ("color", "aliases", "description"):
                r.pop(key, None)
        text = json.dumps(doc, sort_keys=True, separators=(",", ":"))
        return hashlib.sha256(text.encode()).hexdigest()

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Workspace):
            return NotImplemented
        return self.name == other.name and self.to_dict() == other.to_dict()

    def __hash__(self) -> int:
        return hash(self.content_hash())

    def __repr__(self) -> str:
        return f"Workspace({self.name!r}, {len(self.regions)} regions, dim={self.dim})"

    @classmethod
    def from_dict(cls, doc: Any, *, source: str = "<dict>") -> Workspace:
        """Build from a file document; errors name ``source`` and the field."""
        from ltlkit import _workspace_io

        return _workspace_io.from_dict(doc, source, cls)

    @classmethod
    def load(cls, path: str | Path) -> Workspace:
        """Read a ``.yaml``/``.yml`` or ``.json`` workspace file (``docs/workspace.md``)."""
        from ltlkit import _workspace_io

        return _workspace_io.load(Path(path), cls)

    def save(self, path: str | Path) -> Path:
        """Write as YAML (``.yaml``/``.yml``) or JSON (``.json``)."""
        from ltlkit import _workspace_io

        return _workspace_io.save(self, Path(path))

    @classmethod
    def kitchen(cls) -> Workspace:
        """The embedded kitchen (``ltlkit/resources/kitchen.yaml``), normalized to [0, 1]^2."""
        return _kitchen()

    @classmethod
    def resolve(cls, spec: Workspace | str | Path | None) -> Workspace:
        """A Workspace from itself, ``None`` or ``"kitchen"`` (the default), or a file path.

        Anything else (a number, a dict...) raises :class:`~ltlkit.errors.WorkspaceError`."""
        if isinstance(spec, Workspace):
            return spec
        if spec is None or spec == "kitchen":
            return _kitchen()
        if not isinstance(spec, (str, os.PathLike)):
            raise WorkspaceError(f"expected a Workspace, 'kitchen' or a .yaml/.yml/.json file "
                                 f"path, got {type(spec).__name__} {spec!r:.60}")
        path = Path(spec)
        if path.suffix.lower() not in (".yaml", ".yml", ".json"):
            raise WorkspaceError(f"unknown workspace {str(spec)!r}: use 'kitchen' or a "
                                 ".yaml/.yml/.json file")
        return cls.load(path)

    def plot(self, ax: Axes | None = None,
             trajectories: Trajectory | np.ndarray | Iterable[Trajectory | np.ndarray] = (),
             *, labels: bool = True, title: str | None = None,
             legend: Sequence[str] | None = None) -> Axes:
        """Draw the regions (with labels) and optional trajectories (start ○, end ■).

        Returns the matplotlib Axes (``ax.figure`` is the Figure). 3-D workspaces are drawn
        as their x-y projection. matplotlib is imported here, not with ltlkit.
        """
        from ltlkit import _workspace_plot

        return _workspace_plot.plot(self, ax, trajectories, labels=labels, title=title,
                                    legend=legend)


def _position(index: tuple[int, ...]) -> str:
    """``step t`` (0-based, like verdict steps), with the trajectory's index in a batch."""
    if not index:
        return "the point"
    if len(index) == 1:
        return f"step {index[0]}"
    lead = index[0] if len(index) == 2 else index[:-1]
    return f"trajectory {lead}, step {index[-1]}"


def _suggest(name: str, options: Sequence[str]) -> str:
    close = difflib.get_close_matches(name, list(options), n=3)
    return f" (did you mean {', '.join(map(repr, close))}?)" if close else ""


@functools.cache
def _kitchen() -> Workspace:
    from importlib import resources

    from ltlkit import _workspace_io

    res = resources.files("ltlkit").joinpath("resources/kitchen.yaml")
    return _workspace_io.parse_text(res.read_text(encoding="utf-8"), "kitchen.yaml", "yaml",
                                    Workspace)


def kitchen() -> Workspace:
    """The embedded default kitchen workspace (same as :meth:`Workspace.kitchen`)."""
    return _kitchen()


def validate_start(workspace: Workspace, start: object) -> np.ndarray:
    """``start`` as a point ``(d,)`` of ``workspace``: the one check of a start point, shared
    by :func:`ltlkit.generate`, :func:`ltlkit.synthesis.plan` and ``ltlkit plan/generate``.

    A bad start is a bad argument value: :class:`~ltlkit.errors.ConfigError`, ``start must be
    d numbers`` (not numbers, text included), ``start must have d coordinates`` (wrong
    dimension), ``start must be finite`` (NaN or infinite), or ``start (x, y) lies outside the
    bounds of workspace ...`` (borders inclusive, :data:`TOLERANCE`).
    """
    d = workspace.dim
    point = None if isinstance(start, (str, bytes)) else _floats(start)
    if point is None:
        raise ConfigError(f"start must be {d} numbers, got {start!r}")
    if point.size != d:
        raise ConfigError(f"start must have {d} coordinates for workspace `{workspace.name}`, "
                          f"got {point.size}")
    if not np.all(np.isfinite(point)):
        raise ConfigError(f"start must be finite, got {_point_text(point)}")
    if not bool(workspace.in_bounds(point)):
        lo, hi = workspace.bounds
        raise ConfigError(f"start {_point_text(point)} lies outside the bounds of workspace "
                          f"`{workspace.name}` ({_point_text(lo)} .. {_point_text(hi)})")
    return point


def _floats(value: object) -> np.ndarray | None:
    """``value`` as a flat float array, or None when it is not numbers."""
    try:
        return np.asarray(value, dtype=float).reshape(-1)
    except (TypeError, ValueError):
        return None


def _point_text(point: Any) -> str:
    return "(" + ", ".join(f"{v:g}" for v in np.asarray(point, dtype=float).reshape(-1)) + ")"
