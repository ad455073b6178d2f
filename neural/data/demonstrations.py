"""Verified demonstrations: planner + smoother + human-like variation, checked by the Monitor.

One plan per (task, start cluster) from :func:`ltlkit.synthesis.planner.plan` (cached, in
memory and optionally on disk); variations are perturbed copies of it (a start offset that
fades out, a smooth lateral wobble that vanishes at both ends, a monotone time warp), projected
onto velocity/acceleration bounds by the :class:`~ltlkit.synthesis.smoother.Smoother` and checked
in one batch with :meth:`Monitor.check_batch`. Failures are redrawn with a smaller variation;
after ``max_tries`` the verified plan itself is used. Nothing unverified is ever returned.
"""
from __future__ import annotations

import copy
import functools
import hashlib
import logging
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Literal

import numpy as np

from ltlkit._io import atomic_path
from ltlkit.errors import ConfigError, DataError

if TYPE_CHECKING:  # pragma: no cover
    from ltlkit.workspace import Workspace

__all__ = ["START_CLUSTERS", "DemoConfig", "DemoGenerator"]

log = logging.getLogger(__name__)

# Where the robot's hand starts (normalized kitchen coordinates): front left, front centre,
# front right (all below the counter, outside every region).
START_CLUSTERS = ((0.10, 0.08), (0.50, 0.08), (0.90, 0.08))


@dataclass(frozen=True)
class DemoConfig:
    """Options of demonstration generation."""

    steps: int = 50  # trajectory length T
    dt: float = 0.1  # seconds per step
    vmax: float = 0.8  # per-axis speed bound of the smoother (units / s)
    amax: float = 6.0  # per-axis acceleration bound (units / s^2)
    start_jitter: float = 0.025  # std of the start offset around the cluster centre
    wobble: float = 0.015  # std of the smooth lateral perturbation
    warp: float = 0.35  # time-warp strength in [0, 1)
    max_tries: int = 4  # redraws (each with half the variation) before using the plan
    # episodes (v2): human-like variation of each episode's own plan
    hesitate: float = 0.4  # probability of a hesitation (the hand slows almost to a stop)
    detour: float = 0.03  # std of a lateral detour's amplitude
    overshoot: float = 0.025  # largest overshoot past the end point (then back)
    end_spread: float = 0.8  # how far (0 centroid .. 1 edge) the end point may move in its goal
    resolution: float = 0.02  # planner grid resolution
    semantics: Literal["finite", "lasso"] = "finite"

    def __post_init__(self) -> None:
        if self.steps < 3 or self.dt <= 0 or self.vmax <= 0 or self.amax <= 0:
            raise ConfigError("DemoConfig needs steps >= 3 and positive dt, vmax, amax")
        if not 0 <= self.warp < 1 or min(self.start_jitter, self.wobble) < 0:
            raise ConfigError("DemoConfig needs 0 <= warp < 1 and non-negative variation")
        if self.max_tries < 0:
            raise ConfigError("DemoConfig.max_tries must be >= 0")
        if not 0 <= self.hesitate <= 1 or not 0 <= self.end_spread <= 1 \
                or min(self.detour, self.overshoot) < 0:
            raise ConfigError("DemoConfig needs hesitate and end_spread in [0, 1] and "
                              "non-negative detour and overshoot")


class DemoGenerator:
    """Makes verified demonstrations for formulas in one workspace (plans cached)."""

    def __init__(self, workspace: Workspace | str | Path = "kitchen",
                 config: DemoConfig | None = None, *,
                 cache_dir: str | Path | None = None) -> None:
        from ltlkit.synthesis.smoother import Smoother
        from ltlkit.workspace import Workspace

        self.config = config or DemoConfig()
        self.workspace = Workspace.resolve(workspace)
        self.cache_dir = Path(cache_dir) if cache_dir else None
        c = self.config
        self.smoother = Smoother(c.steps, c.dt, c.vmax, c.amax)
        self._plans: dict[tuple[str, tuple[float, ...]], np.ndarray] = {}
        self.stats = {"plans": 0, "plan_cache_hits": 0, "checked": 0, "redrawn": 0,
                      "fallback_to_plan": 0}

    def with_workspace(self, workspace: Workspace) -> DemoGenerator:
        """A generator for another workspace (a layout) sharing this one's smoother, plan
        cache folder and statistics (cached plans are keyed by the workspace's content)."""
        other = copy.copy(self)
        other.workspace = workspace
        other._plans = {}
        return other

    def columns(self, formula: str) -> np.ndarray:
        """Workspace label columns of the formula's propositions (the Monitor's ``aps``)."""
        from ltlkit.monitor import Monitor

        aps = Monitor(formula, self.config.semantics).aps
        return np.array([self.workspace.aps.index(a) for a in aps], dtype=int)

    def satisfied(self, formula: str, points: np.ndarray) -> np.ndarray:
        """Monitor verdicts ``(B,)`` bool for trajectories ``points (B, T, d)`` (one batch)."""
        from ltlkit.monitor import Monitor

        monitor = Monitor(formula, self.config.semantics)  # compiled once, cached by ltlkit
        vals = self.workspace.label(points)[..., self.columns(formula)]  # (B, T, n_ap)
        return np.asarray(monitor.check_batch(vals).satisfied, dtype=bool)

    def plan_points(self, formula: str, start: tuple[float, ...]) -> np.ndarray:
        """The planned trajectory ``(T, 2)`` from ``start`` (cached)."""
        key = (str(formula), tuple(round(float(s), 6) for s in start))
        if key in self._plans:
            self.stats["plan_cache_hits"] += 1
            return self._plans[key]
        path = self._cache_file(key)
        pts = _read_plan(path) if path is not None else None
        if pts is not None:
            self.stats["plan_cache_hits"] += 1
        else:
            from ltlkit.synthesis.planner import plan

            c = self.config
            result = plan(key[0], self.workspace, np.array(key[1]), semantics=c.semantics,
                          resolution=c.resolution, horizon=c.steps, dt=c.dt)
            pts = np.asarray(result.trajectory.points, dtype=np.float64)
            pts = self.smoother.project(pts, end=pts[-1]).points  # within the bounds
            self.stats["plans"] += 1
            if path is not None:
                _write_plan(path, pts)
        if not self.satisfied(key[0], pts[None])[0]:
            raise DataError(f"the smoothed plan for `{key[0]}` from {key[1]} does not satisfy "
                            "its formula; lower DemoConfig.vmax/amax constraints")
        self._plans[key] = pts
        return pts

    def _cache_file(self, key: tuple[str, tuple[float, ...]]) -> Path | None:
        if self.cache_dir is None:
            return None
        c = self.config
        text = repr((key, c.steps, c.dt, c.vmax, c.amax, c.resolution, c.semantics,
                     self.workspace.content_hash(), _code_fingerprint()))
        return self.cache_dir / f"plan-{hashlib.sha1(text.encode()).hexdigest()[:16]}.npy"

    def variations(self, formula: str, start: tuple[float, ...], count: int,
                   rng: np.random.Generator) -> np.ndarray:
        """``count`` verified demonstrations ``(count, T, 2)`` near the plan from ``start``."""
        base = self.plan_points(formula, start)  # (T, 2)
        cols = self.columns(formula)
        out = np.empty((count, *base.shape))
        todo = np.arange(count)
        scale = 1.0
        for _ in range(self.config.max_tries + 1):
            if not len(todo):
                break
            cand = self._perturb(base, len(todo), rng, scale, cols)  # (b, T, 2)
            cand = self.smoother.project(cand, end=base[-1]).points
            ok = self.satisfied(formula, cand)  # (b,)
            self.stats["checked"] += len(todo)
            out[todo[ok]] = cand[ok]
            todo = todo[~ok]
            if len(todo):
                self.stats["redrawn"] += len(todo)
            scale *= 0.5
        if len(todo):
            self.stats["fallback_to_plan"] += len(todo)
            out[todo] = base  # the plan itself was verified in plan_points
        return out

    def _damping(self, paths: np.ndarray, cols: np.ndarray) -> np.ndarray:
        """Weights ``(b, T)`` in [0, 1]: 0 where a formula proposition changes, rising to 1
        three steps away, so the wobble cannot undo a brief visit or graze a forbidden region."""
        lab = self.workspace.label(paths)[..., cols]  # (b, T, k)
        change = np.zeros(lab.shape[:2], dtype=bool)  # (b, T)
        change[:, 1:] = (lab[:, 1:] != lab[:, :-1]).any(-1)
        change[:, :-1] |= change[:, 1:]
        T = paths.shape[1]
        t = np.arange(T)
        dist = np.full(change.shape, float(T))
        for i, row in enumerate(change):
            if row.any():
                dist[i] = np.abs(t[:, None] - t[row][None]).min(1)
        return np.clip(dist / 3.0, 0.0, 1.0)

    def _perturb(self, base: np.ndarray, b: int, rng: np.random.Generator,
                 scale: float, cols: np.ndarray) -> np.ndarray:
        """Human-like copies ``(b, T, 2)`` of ``base (T, 2)``."""
        c = self.config
        T = base.shape[0]
        s = np.linspace(0.0, 1.0, T)  # (T,)
        # monotone time warp u(s) = s + a sin(2 pi s) / (2 pi), |a| < 1
        a = rng.uniform(-c.warp, c.warp, (b, 1)) * scale
        u = s + a * np.sin(2 * np.pi * s) / (2 * np.pi)  # (b, T)
        warped = np.stack([np.stack([np.interp(ub, s, base[:, k]) for k in range(2)], -1)
                           for ub in u])  # (b, T, 2)
        k = np.arange(1, 4)  # sine modes vanishing at both ends
        coef = rng.normal(0.0, c.wobble * scale, (b, 3, 2)) / k[None, :, None]
        wobble = np.einsum("tk,bkd->btd", np.sin(np.pi * s[:, None] * k[None]), coef)
        wobble *= self._damping(warped, cols)[..., None]  # keep region entries and exits
        fade = np.clip(1.0 - s * T / 12.0, 0.0, 1.0) ** 2  # start offset fades in ~12 steps
        offset = rng.normal(0.0, c.start_jitter * scale, (b, 1, 2)) * fade[None, :, None]
        lo, hi = (np.asarray(v, dtype=float) for v in self.workspace.bounds)
        return np.clip(warped + wobble + offset, lo, hi)


@functools.cache
def _code_fingerprint() -> str:
    """A hash of the planner and smoother sources: cached plans from other code are not reused."""
    import importlib

    digest = hashlib.sha1()
    for name in ("planner", "product", "discretize", "smoother"):
        module = importlib.import_module(f"ltlkit.synthesis.{name}")
        digest.update(Path(str(module.__file__)).read_bytes())
    return digest.hexdigest()[:16]


def _read_plan(path: Path) -> np.ndarray | None:
    """A cached plan ``(T, d)``, or None when absent or unreadable (then it is planned again)."""
    if not path.is_file():
        return None
    try:
        pts = np.load(path, allow_pickle=False)
    except (OSError, ValueError) as exc:
        log.warning("ignoring unreadable plan cache %s: %s", path, exc)
        return None
    if pts.ndim != 2 or pts.dtype != np.float64 or not np.isfinite(pts).all():
        log.warning("ignoring plan cache %s: not a finite float64 (T, d) array", path)
        return None
    return pts


def _write_plan(path: Path, pts: np.ndarray) -> None:
    """Cache a plan atomically; a cache that cannot be written is logged, not raised."""
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        with atomic_path(path) as tmp:
            np.save(tmp, pts)
    except OSError as exc:
        log.warning("cannot write plan cache %s: %s", path, exc.strerror or exc)
