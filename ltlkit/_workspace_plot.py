"""Drawing a workspace and trajectories with matplotlib (imported here only)."""
from __future__ import annotations

from collections.abc import Iterable, Sequence
from typing import TYPE_CHECKING, Any

import numpy as np

from ltlkit.errors import MissingDependencyError

if TYPE_CHECKING:  # pragma: no cover
    from matplotlib.axes import Axes

    from ltlkit.region import Region
    from ltlkit.workspace import Workspace

__all__ = ["plot"]

_PALETTE = ("#a6cee3", "#b2df8a", "#fb9a99", "#fdbf6f", "#cab2d6", "#ffff99", "#d9d9d9",
            "#bc80bd", "#ccebc5", "#ffed6f")  # light, so trajectories stand out
_TRAJ_COLORS = ("#1f77b4", "#d62728", "#2ca02c", "#9467bd", "#ff7f0e", "#17becf")


def _luminance(color: Any) -> float:
    from matplotlib.colors import to_rgb

    r, g, b = to_rgb(color)
    return 0.2126 * r + 0.7152 * g + 0.0722 * b


def _patch(region: Region, color: str, z: float) -> Any:
    from matplotlib import patches

    style: dict[str, Any] = {"facecolor": color, "edgecolor": "#333333", "linewidth": 0.8,
                             "alpha": 0.92, "zorder": z}
    if region.kind == "box":
        lo, hi = region.bbox
        return patches.Rectangle((lo[0], lo[1]), hi[0] - lo[0], hi[1] - lo[1], **style)
    if region.kind == "disc":
        c = region.center or (0.0, 0.0)
        return patches.Circle((c[0], c[1]), float(region.radius or 0.0), **style)
    return patches.Polygon(np.array(region.vertices), closed=True, **style)


def _as_points(item: Any) -> np.ndarray:
    pts = getattr(item, "points", item)
    return np.asarray(pts, dtype=float)  # (T, d)


def plot(ws: Workspace, ax: Axes | None, trajectories: Any, *, labels: bool = True,
         title: str | None = None, legend: Sequence[str] | None = None) -> Axes:
    """See :meth:`Workspace.plot`."""
    try:
        import matplotlib.pyplot as plt
    except ImportError as exc:  # pragma: no cover - matplotlib is a core dependency
        raise MissingDependencyError("matplotlib") from exc
    if ax is None:
        _, ax = plt.subplots(figsize=(7.0, 7.0 * _aspect(ws)), constrained_layout=True)
    # big regions first so that small ones stay visible on top
    order = sorted(range(len(ws.regions)), key=lambda i: -ws.regions[i].measure)
    centroids = np.array([r.centroid[:2] for r in ws.regions])  # (n, 2) drawn positions
    for rank, i in enumerate(order):
        region = ws.regions[i]
        color = region.color or _PALETTE[i % len(_PALETTE)]
        ax.add_patch(_patch(region, color, 1 + rank * 0.01))
        if labels:
            blo, bhi = region.bbox[0][:2], region.bbox[1][:2]
            others = np.delete(centroids, i, axis=0)  # (n-1, 2)
            holds = np.all((others >= blo) & (others <= bhi), axis=1).any()
            _label(ax, region, color, 2 + rank * 0.01, container=bool(holds))
    _draw_trajectories(ax, trajectories, legend)
    lo, hi = ws.bounds
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])
    ax.set_aspect("equal")
    ax.set_xlabel("x")
    ax.set_ylabel("y")
    ax.set_facecolor("#fbfaf7")
    ax.set_title(title if title is not None else
                 ws.name + (" (x-y projection)" if ws.dim > 2 else ""))
    return ax


def _aspect(ws: Workspace) -> float:
    lo, hi = ws.bounds
    if ws.dim < 2:
        return 0.3
    return float(np.clip((hi[1] - lo[1]) / (hi[0] - lo[0]), 0.3, 3.0))


def _label(ax: Axes, region: Region, color: str, z: float, *, container: bool) -> None:
    c = region.centroid
    small = max(region.bbox[1] - region.bbox[0]) < 0.1
    text = region.name.replace("_", "\n" if small else " ")
    if container:  # counter, shelf, stove: label in a corner so their contents stay readable
        lo, hi = region.bbox
        ax.text(lo[0] + 0.008, hi[1] - 0.008, text, ha="left", va="top", fontsize=7,
                style="italic", color="#333333" if _luminance(color) > 0.5 else "white",
                zorder=z)
        return
    ink = "#1a1a1a" if _luminance(color) > 0.45 else "white"
    ax.text(c[0], c[1], text, ha="center", va="center", fontsize=6.5 if small else 7.5,
            color=ink, zorder=z, linespacing=0.9)


def _draw_trajectories(ax: Axes, trajectories: Any, legend: Sequence[str] | None) -> None:
    if trajectories is None:
        return
    items: Iterable[Any]
    single = isinstance(trajectories, np.ndarray) and trajectories.ndim == 2
    items = [trajectories] if single or hasattr(trajectories, "points") else trajectories
    for k, item in enumerate(items):
        p = _as_points(item)  # (T, d)
        color = _TRAJ_COLORS[k % len(_TRAJ_COLORS)]
        name = legend[k] if legend is not None and k < len(legend) else None
        loop = getattr(item, "loop", None)
        ax.plot(p[0, 0], p[0, 1], "o", mfc="white", mec=color, mew=1.8, ms=8, zorder=11)
        if loop is not None and loop < len(p) - 1:
            _draw_lasso(ax, p, int(loop), color, name)
            continue
        ax.plot(p[:, 0], p[:, 1], "-", color=color, lw=1.8, zorder=10, label=name)
        ax.plot(p[:, 0], p[:, 1], ".", color=color, ms=3, zorder=10)
        ax.plot(p[-1, 0], p[-1, 1], "s", color=color, ms=7, zorder=11)
    if legend:
        ax.legend(loc="lower right", fontsize=8, framealpha=0.9)


def _draw_lasso(ax: Axes, p: np.ndarray, loop: int, color: str, name: str | None) -> None:
    """A looped trajectory ``p (T, d)``: the prefix dashed, the cycle solid and closed back to
    ``p[loop]`` (a diamond) with arrows along it and on the step from the last point back."""
    head = p[:loop + 1]
    lap = np.concatenate([p[loop:], p[loop:loop + 1]])  # (T - loop + 1, d), closed
    ax.plot(head[:, 0], head[:, 1], "--", color=color, lw=1.4, zorder=10,
            label=None if name is None else f"{name}: prefix")
    ax.plot(lap[:, 0], lap[:, 1], "-", color=color, lw=2.2, zorder=10,
            label=None if name is None else f"{name}: cycle (repeats)")
    ax.plot(p[:, 0], p[:, 1], ".", color=color, ms=3, zorder=10)
    ax.plot(p[loop, 0], p[loop, 1], "D", color=color, ms=7, zorder=11)
    style = {"arrowstyle": "-|>", "color": color, "lw": 1.6, "mutation_scale": 16}
    n = len(lap) - 1
    for i in sorted({n // 3, (2 * n) // 3, n - 1}):  # direction along the cycle, then the seam
        if np.linalg.norm(lap[i + 1, :2] - lap[i, :2]) > 0:
            ax.annotate("", xy=(lap[i + 1, 0], lap[i + 1, 1]), xytext=(lap[i, 0], lap[i, 1]),
                        arrowprops=style, zorder=12)
