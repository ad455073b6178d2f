"""Grid discretization and polyline geometry for the product-automaton planner.

The workspace box ``[lo, hi]`` is cut into cells of side at most ``resolution``; each cell is
labelled by the workspace at its centre. Cells with the same valuation form one *label class*:
they share every automaton transition, so the planner steps the monitor once per
(automaton state, label class) instead of once per (state, cell).

Polylines are checked by dense sampling: a shortcut between two waypoints is taken only when a
validator accepts the sequence of label segments along the straight line — strictly
(:func:`same_runs_as`: the segments of the route it replaces, so no region visit is added,
dropped or reordered) or by the planner's automaton test (the monitor ends up in the same state).
"""
from __future__ import annotations

import functools
import itertools
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from ltlkit.errors import ConfigError

if TYPE_CHECKING:  # pragma: no cover
    from ltlkit.workspace import Workspace

__all__ = ["Grid", "Validator", "label_classes", "labelled_grid", "runs", "same_runs_as",
           "sample_polyline", "shortcut"]

MAX_CELLS = 400_000  # a finer grid than this is refused (memory of the product search)


@dataclass(frozen=True)
class Grid:
    """A regular grid over the box ``[lo, hi]`` with ``shape`` cells per axis."""

    lo: np.ndarray  # (d,)
    hi: np.ndarray  # (d,)
    shape: tuple[int, ...]

    def __post_init__(self) -> None:
        if self.lo.shape != self.hi.shape or self.lo.ndim != 1 or len(self.shape) != self.lo.size:
            raise ConfigError("grid: lo, hi and shape must agree in dimension")
        if not np.all(self.hi > self.lo):
            raise ConfigError(f"grid: empty bounds {self.lo.tolist()} .. {self.hi.tolist()}")

    @classmethod
    def over(cls, workspace: Workspace, resolution: float) -> Grid:
        """The grid of cells of side at most ``resolution`` covering ``workspace.bounds``."""
        if not (np.isfinite(resolution) and resolution > 0):
            raise ConfigError(f"resolution must be a positive number, got {resolution!r}")
        lo = np.asarray(workspace.bounds[0], dtype=float).reshape(-1)
        hi = np.asarray(workspace.bounds[1], dtype=float).reshape(-1)
        shape = tuple(int(max(1, np.ceil((h - low) / resolution - 1e-9)))
                      for low, h in zip(lo, hi, strict=True))
        if int(np.prod(shape)) > MAX_CELLS:
            raise ConfigError(f"resolution {resolution} gives {int(np.prod(shape))} cells, "
                              f"more than {MAX_CELLS}; use a coarser resolution")
        return cls(lo, hi, shape)

    @property
    def dim(self) -> int:
        """Number of spatial dimensions."""
        return self.lo.size

    @functools.cached_property
    def n_cells(self) -> int:
        """Total number of cells."""
        return int(np.prod(self.shape))

    @property
    def cell_size(self) -> np.ndarray:
        """Side of a cell along each axis, (d,)."""
        return (self.hi - self.lo) / np.asarray(self.shape)

    def centres(self) -> np.ndarray:
        """Centres of all cells in flat (C-order) index order, (N, d)."""
        axes = [self.lo[i] + (np.arange(n) + 0.5) * self.cell_size[i]
                for i, n in enumerate(self.shape)]
        mesh = np.meshgrid(*axes, indexing="ij")
        return np.stack([m.ravel() for m in mesh], axis=-1)  # (N, d)

    def centre_of(self, cells: np.ndarray) -> np.ndarray:
        """Centres of the cells with flat indices ``cells`` (M,), (M, d)."""
        idx = np.stack(np.unravel_index(np.asarray(cells, dtype=np.int64), self.shape), axis=-1)
        return self.lo + (idx + 0.5) * self.cell_size  # (M, d)

    def cell_of(self, points: np.ndarray) -> np.ndarray:
        """Flat index of the cell holding each point, (M,); points on the far edge go inside."""
        pts = np.atleast_2d(np.asarray(points, dtype=float))  # (M, d)
        idx = np.floor((pts - self.lo) / self.cell_size).astype(np.int64)
        idx = np.clip(idx, 0, np.asarray(self.shape) - 1)
        return np.ravel_multi_index(tuple(idx.T), self.shape)

    def offsets(self) -> np.ndarray:
        """The index offset of each move of :meth:`neighbours`, ``(D, d)`` int (row 0: wait)."""
        return np.array(self._offsets(), dtype=np.int64).reshape(-1, self.dim)

    def move_lengths(self) -> np.ndarray:
        """Length in cells of each move of :meth:`neighbours`, (D,): 0 (wait), 1, sqrt 2 ..."""
        return np.array([np.sqrt(sum(map(abs, o))) for o in self._offsets()])

    def between_moves(self) -> list[list[int]]:
        """For each row of :meth:`neighbours`, the rows of the cells a diagonal move passes
        between (for (1, 1): (1, 0) and (0, 1)); empty for waits and straight moves."""
        offsets = self._offsets()
        row = {o: k for k, o in enumerate(offsets)}
        out = []
        for o in offsets:
            subs = itertools.product(*[(0, v) if v else (0,) for v in o])
            out.append([row[s] for s in subs if any(s) and s != o])
        return out

    def _offsets(self) -> list[tuple[int, ...]]:
        return sorted(itertools.product((-1, 0, 1), repeat=self.dim), key=lambda o: (any(o), o))

    @functools.cached_property
    def _neighbours(self) -> np.ndarray:
        out = self._build_neighbours()
        out.setflags(write=False)
        return out

    def neighbours(self) -> np.ndarray:
        """Moves of the king graph (8-connected in 2-D), the stay move first, (D, N), -1 off grid.

        D = 3**d: row 0 is the cell itself (the robot waits one step), the others its neighbours.
        Cached per grid (read-only).
        """
        return self._neighbours

    def _build_neighbours(self) -> np.ndarray:
        offsets = self._offsets()
        idx = np.stack(np.unravel_index(np.arange(self.n_cells), self.shape), axis=-1)  # (N, d)
        shape = np.asarray(self.shape)
        out = np.empty((len(offsets), self.n_cells), dtype=np.int64)
        for row, off in enumerate(offsets):
            moved = idx + np.asarray(off)  # (N, d)
            ok = np.all((moved >= 0) & (moved < shape), axis=1)
            flat = np.ravel_multi_index(tuple(np.clip(moved, 0, shape - 1).T), self.shape)
            out[row] = np.where(ok, flat, -1)
        return out


def label_classes(vals: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Distinct valuations and the class index of each row:
    ``(classes (K, n_ap), inverse (M,))``."""
    vals = np.asarray(vals, dtype=bool)
    n_ap = vals.shape[1]
    if n_ap == 0:
        return np.zeros((1, 0), dtype=bool), np.zeros(vals.shape[0], dtype=np.int64)
    if n_ap <= 63:
        codes = vals.astype(np.int64) @ (np.int64(1) << np.arange(n_ap, dtype=np.int64))  # (M,)
        _, first, inverse = np.unique(codes, return_index=True, return_inverse=True)
        return vals[first], inverse.reshape(-1).astype(np.int64)
    classes, inverse = np.unique(vals, axis=0, return_inverse=True)
    return classes, inverse.reshape(-1).astype(np.int64)


_LABELLED: dict[tuple[int, float], tuple[object, Grid, np.ndarray, np.ndarray]] = {}


def labelled_grid(workspace: Workspace, resolution: float) -> tuple[Grid, np.ndarray, np.ndarray]:
    """The grid over ``workspace`` with its label classes: ``(grid, classes (K, n_ap),
    cell_class (N,))``, cached per workspace object and resolution (read-only arrays)."""
    key = (id(workspace), float(resolution))
    hit = _LABELLED.get(key)
    if hit is not None and hit[0] is workspace:
        return hit[1], hit[2], hit[3]
    grid = Grid.over(workspace, resolution)
    classes, cell_class = label_classes(workspace.label(grid.centres()))
    classes.setflags(write=False)
    cell_class.setflags(write=False)
    if len(_LABELLED) >= 16:
        _LABELLED.pop(next(iter(_LABELLED)))
    _LABELLED[key] = (workspace, grid, classes, cell_class)
    return grid, classes, cell_class


def runs(vals: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Maximal runs of equal rows: ``(starts (r,), run_vals (r, n_ap))``."""
    vals = np.asarray(vals, dtype=bool)
    if vals.shape[0] == 0:
        return np.zeros(0, dtype=np.int64), vals
    change = np.any(vals[1:] != vals[:-1], axis=1)
    starts = np.concatenate([[0], np.flatnonzero(change) + 1]).astype(np.int64)
    return starts, vals[starts]


def sample_polyline(waypoints: np.ndarray, step: float) -> np.ndarray:
    """Points along the polyline at spacing <= ``step``, every vertex included, (M, d)."""
    wps = np.asarray(waypoints, dtype=float)
    if len(wps) == 1:
        return wps.copy()
    pieces = [wps[:1]]
    for a, b in itertools.pairwise(wps):
        n = max(1, int(np.ceil(np.linalg.norm(b - a) / step)))
        t = np.arange(1, n + 1) / n  # (n,)
        pieces.append(a + t[:, None] * (b - a))
    return np.concatenate(pieces, axis=0)


def _segments(a: np.ndarray, ends: np.ndarray, step: float) -> tuple[np.ndarray, np.ndarray]:
    """Points along the straight segments ``a -> ends[k]`` at spacing <= ``step``, both ends
    included: ``(points (M, d), bounds (k+1,))`` with segment k at ``bounds[k]:bounds[k+1]``."""
    n = np.maximum(1, np.ceil(np.linalg.norm(ends - a, axis=1) / step).astype(np.int64))  # (k,)
    bounds = np.concatenate([[0], np.cumsum(n + 1)])
    seg = np.repeat(np.arange(len(ends)), n + 1)  # (M,)
    t = (np.arange(bounds[-1]) - bounds[seg]) / n[seg]  # (M,) in [0, 1]
    return a + t[:, None] * (ends[seg] - a), bounds


def _same_runs(a: np.ndarray, b: np.ndarray) -> bool:
    return a.shape == b.shape and bool(np.all(a == b))


Validator = Callable[[int, int, np.ndarray], bool]  # (i, j, runs (r, n_ap) along i -> j)


def same_runs_as(letters: np.ndarray) -> Validator:
    """A strict shortcut test: the straight segment ``i -> j`` shows exactly the runs of
    ``letters[i..j]`` (n, n_ap), the valuations of the route's waypoints."""
    starts, run_vals = runs(letters)
    run_of = np.cumsum(np.isin(np.arange(len(letters)), starts)) - 1  # (n,) run of each waypoint

    def valid(i: int, j: int, seg_runs: np.ndarray) -> bool:
        return _same_runs(run_vals[run_of[i]:run_of[j] + 1], seg_runs)

    return valid


def shortcut(waypoints: np.ndarray, workspace: Workspace, valid: Validator, *,
             step: float, chunk: int = 24) -> np.ndarray:
    """Drop waypoints where a straight line passes ``valid``, (k, d).

    From each kept waypoint ``i`` the farthest later one ``j`` (among the next ``chunk``, and on
    while the farthest keeps succeeding) for which ``valid(i, j, runs along the segment)`` holds
    is kept next; the next waypoint is the fallback. Segments are sampled at ``step``.
    """
    wps = np.asarray(waypoints, dtype=float)  # (n, d)
    n = len(wps)
    kept = [0]
    i = 0
    while i < n - 1:
        best, lo = i + 1, i + 1
        while lo < n:
            cands = list(range(lo, min(lo + chunk, n)))
            pts, bounds = _segments(wps[i], wps[cands], step)
            vals = workspace.label(pts)  # (sum M, n_ap)
            found = None
            for k in range(len(cands) - 1, -1, -1):  # farthest first
                if valid(i, cands[k], runs(vals[bounds[k]:bounds[k + 1]])[1]):
                    found = cands[k]
                    break
            if found is None:
                break
            best = found
            if found < cands[-1]:
                break
            lo = found + 1
        kept.append(best)
        i = best
    return wps[kept]
