"""Preprocessing of gestures and trajectories for the neural models (numpy only).

Gestures ``(F, 18, 3)`` = x, y, confidence per joint, as in the paper, with its flaws fixed:

1. per frame, x/y are centred on the mean of the *visible* joints (confidence > 0) and divided
   by their standard deviation (one scalar over both axes, so the pose keeps its aspect ratio)
   plus 1e-6; invisible joints are set to 0; the confidence channel is kept unchanged;
2. Savitzky–Golay smoothing along time on the real frames only (before padding, so padded zeros
   never leak into real frames); short gestures use a shorter window or none;
3. fit to 30 frames: shorter ones are zero-padded with a length mask (True = real frame); longer
   ones are resampled uniformly (``long="resample"``, keeps the end of a pointing motion) or
   cut (``long="truncate"``).

Trajectories ``(T, 2)``: fit to 50 steps (pad by holding the last point, mask False), relative
displacements ``d[0] = 0, d[t] = p[t] - p[t-1]`` (so ``p = start + cumsum(d)`` exactly), then
Min–Max scaling per axis with a :class:`TrajectoryScaler` fitted on training data and saved as
JSON, which maps model outputs back to workspace coordinates.
"""
from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

import numpy as np

from ltlkit import _io
from ltlkit._io import atomic_write
from ltlkit.errors import ConfigError, DataError

__all__ = [
    "EPS",
    "GESTURE_FRAMES",
    "TRAJ_STEPS",
    "TrajectoryScaler",
    "displacements",
    "fit_length",
    "fit_trajectory",
    "from_displacements",
    "normalize_gesture",
    "preprocess_gesture",
    "smooth_gesture",
]

GESTURE_FRAMES = 30
TRAJ_STEPS = 50
EPS = 1e-6


def _check_gesture(g: np.ndarray) -> np.ndarray:
    g = np.asarray(g, dtype=np.float64)
    if g.ndim != 3 or g.shape[2] != 3 or g.shape[0] == 0:
        raise DataError(f"gesture must be (F, J, 3) [x, y, confidence] with F >= 1, "
                        f"got {g.shape}")
    if not np.isfinite(g).all():
        raise DataError("gesture contains NaN or infinite values")
    return g


def normalize_gesture(g: np.ndarray) -> np.ndarray:
    """Per-frame centring and scaling of x, y over visible joints; ``(F, J, 3)`` float32."""
    g = _check_gesture(g)
    xy, conf = g[..., :2], g[..., 2]  # (F, J, 2), (F, J)
    vis = conf > 0
    vis[~vis.any(axis=1)] = True  # a frame with no visible joint: use all of them
    w = vis[..., None].astype(np.float64)  # (F, J, 1)
    n = w.sum(axis=1, keepdims=True)  # (F, 1, 1)
    mean = (xy * w).sum(axis=1, keepdims=True) / n  # (F, 1, 2)
    var = (((xy - mean) ** 2) * w).sum(axis=(1, 2), keepdims=True) / (2 * n)  # (F, 1, 1)
    out = (xy - mean) / (np.sqrt(var) + EPS) * w  # (F, J, 2)
    return np.concatenate([out, conf[..., None]], axis=-1).astype(np.float32)


def smooth_gesture(g: np.ndarray, *, window: int = 5, polyorder: int = 2) -> np.ndarray:
    """Savitzky–Golay along time on x, y (confidence untouched); ``(F, J, 3)`` float32.

    The window shrinks to the largest odd length <= F; with fewer frames than
    ``polyorder + 2`` the gesture is returned unchanged.
    """
    from scipy.signal import savgol_filter

    if window < 3 or window % 2 == 0 or not 0 <= polyorder < window:
        raise ConfigError(f"Savitzky-Golay needs an odd window >= 3 above polyorder, got "
                          f"window={window}, polyorder={polyorder}")
    g = _check_gesture(g)
    frames = g.shape[0]
    win = min(window, frames if frames % 2 else frames - 1)
    out = g.copy()
    if win > polyorder and win >= 3:
        out[..., :2] = savgol_filter(g[..., :2], win, polyorder, axis=0, mode="interp")
    return out.astype(np.float32)


def fit_length(x: np.ndarray, length: int, *,
               long: Literal["resample", "truncate"] = "resample") -> tuple[np.ndarray, np.ndarray]:
    """Pad with zeros or shorten ``x (F, ...)`` to ``(length, ...)``; returns (x, mask)."""
    if length < 1:
        raise ConfigError(f"length must be >= 1, got {length}")
    if long not in ("resample", "truncate"):
        raise ConfigError(f"long must be 'resample' or 'truncate', got {long!r}")
    x = np.asarray(x)
    frames = x.shape[0]
    mask = np.zeros(length, dtype=bool)
    if frames >= length:
        idx = (np.round(np.linspace(0, frames - 1, length)).astype(int) if long == "resample"
               else np.arange(length))
        mask[:] = True
        return x[idx].copy(), mask
    out = np.zeros((length, *x.shape[1:]), dtype=x.dtype)
    out[:frames] = x
    mask[:frames] = True
    return out, mask


def preprocess_gesture(g: np.ndarray, *, frames: int = GESTURE_FRAMES, window: int = 5,
                       polyorder: int = 2, long: Literal["resample", "truncate"] = "resample"
                       ) -> tuple[np.ndarray, np.ndarray]:
    """Normalise, smooth and fit a gesture: ``(frames, J, 3)`` float32 and mask ``(frames,)``."""
    out = smooth_gesture(normalize_gesture(g), window=window, polyorder=polyorder)
    return fit_length(out, frames, long=long)


def fit_trajectory(points: np.ndarray, steps: int = TRAJ_STEPS) -> tuple[np.ndarray, np.ndarray]:
    """``(T, d)`` → ``(steps, d)`` (cut, or padded by holding the last point) and mask."""
    p = np.asarray(points, dtype=np.float64)
    if p.ndim != 2 or p.shape[0] == 0:
        raise DataError(f"trajectory points must be (T, d) with T >= 1, got {p.shape}")
    mask = np.zeros(steps, dtype=bool)
    mask[: min(len(p), steps)] = True
    if len(p) >= steps:
        return p[:steps].copy(), mask
    pad = np.repeat(p[-1:], steps - len(p), axis=0)
    return np.concatenate([p, pad]), mask


def displacements(points: np.ndarray) -> np.ndarray:
    """Relative displacements ``(..., T, d)``: ``d[0] = 0``, ``d[t] = p[t] - p[t-1]``."""
    p = np.asarray(points, dtype=np.float64)
    d = np.zeros_like(p)
    d[..., 1:, :] = np.diff(p, axis=-2)
    return d


def from_displacements(d: np.ndarray, start: np.ndarray) -> np.ndarray:
    """Absolute points ``start + cumsum(d)``; ``d (..., T, dim)``, ``start (..., dim)``."""
    d = np.asarray(d, dtype=np.float64)
    return np.asarray(start, dtype=np.float64)[..., None, :] + np.cumsum(d, axis=-2)


@dataclass(frozen=True)
class TrajectoryScaler:
    """Per-axis Min–Max scaling of displacements to ``feature_range`` (fitted, JSON-saved)."""

    lo: tuple[float, ...]
    hi: tuple[float, ...]
    feature_range: tuple[float, float] = (-1.0, 1.0)

    def __post_init__(self) -> None:
        if len(self.lo) != len(self.hi) or not self.lo:
            raise ConfigError("TrajectoryScaler lo and hi must be non-empty and of equal length")
        if any(h < lo for lo, h in zip(self.lo, self.hi, strict=False)):
            raise ConfigError(f"TrajectoryScaler needs hi >= lo, got lo={self.lo} hi={self.hi}")
        if not self.feature_range[0] < self.feature_range[1]:
            raise ConfigError(f"feature_range must be increasing, got {self.feature_range}")

    @classmethod
    def fit(cls, d: np.ndarray, mask: np.ndarray | None = None, *,
            feature_range: tuple[float, float] = (-1.0, 1.0)) -> TrajectoryScaler:
        """Fit on displacements ``(N, T, dim)`` (only steps where ``mask (N, T)`` is True)."""
        d = np.asarray(d, dtype=np.float64)
        if d.ndim != 3:
            raise DataError(f"TrajectoryScaler.fit expects (N, T, dim), got {d.shape}")
        real = d[np.asarray(mask, dtype=bool)] if mask is not None else d.reshape(-1, d.shape[-1])
        if len(real) == 0:
            raise DataError("TrajectoryScaler.fit: no unmasked steps")
        return cls(tuple(map(float, real.min(0))), tuple(map(float, real.max(0))),
                   (float(feature_range[0]), float(feature_range[1])))

    def _scale(self) -> tuple[np.ndarray, np.ndarray, float, float]:
        lo, hi = np.array(self.lo), np.array(self.hi)
        span = np.where(hi > lo, hi - lo, 1.0)
        return lo, span, self.feature_range[0], self.feature_range[1] - self.feature_range[0]

    def transform(self, d: np.ndarray) -> np.ndarray:
        """Displacements ``(..., dim)`` → scaled ``(..., dim)`` float32."""
        lo, span, a, width = self._scale()
        return (a + (np.asarray(d, dtype=np.float64) - lo) / span * width).astype(np.float32)

    def inverse(self, s: np.ndarray) -> np.ndarray:
        """Scaled ``(..., dim)`` → displacements ``(..., dim)`` float64."""
        lo, span, a, width = self._scale()
        return lo + (np.asarray(s, dtype=np.float64) - a) / width * span

    def to_absolute(self, s: np.ndarray, start: np.ndarray) -> np.ndarray:
        """Scaled displacements ``(..., T, dim)`` and ``start (..., dim)`` → workspace points."""
        return from_displacements(self.inverse(s), start)

    def to_dict(self) -> dict[str, object]:
        """JSON-ready parameters."""
        return {"kind": "minmax", "lo": list(self.lo), "hi": list(self.hi),
                "feature_range": list(self.feature_range)}

    def save(self, path: str | Path) -> Path:
        """Write the fitted scaler as JSON (atomically; DataError naming the file if it
        cannot be written)."""
        path = Path(path)
        atomic_write(path, json.dumps(self.to_dict(), indent=2) + "\n", error=DataError)
        return path

    @classmethod
    def load(cls, path: str | Path) -> TrajectoryScaler:
        """Read a scaler written by :meth:`save` (DataError naming the field if malformed)."""
        path = Path(path)
        try:
            doc = _io.loads_json(path.read_text(), DataError)
            return cls(tuple(map(float, doc["lo"])), tuple(map(float, doc["hi"])),
                       tuple(map(float, doc.get("feature_range", (-1.0, 1.0)))))  # type: ignore
        except (OSError, DataError) as exc:
            raise DataError(f"{path}: cannot read trajectory scaler: {exc}") from None
        except (KeyError, TypeError, ValueError) as exc:
            raise DataError(f"{path}: malformed trajectory scaler field: {exc}") from exc
