"""Synthetic gesture keypoints computed from geometry and timing: pointing and miming.

A person stands at the front of the counter facing into the kitchen and is seen by the same
top-down camera as the scene (:mod:`.scenes`): keypoints are in normalized image coordinates
equal to workspace coordinates (x to the right, y away from the robot's side; pixel
``((1 - y) * size, x * size)``). Joints follow OpenPose COCO-18 order (:data:`JOINTS`).

Two kinds of gesture, both functions of points only, never of a task, action or object name:

- **deictic** (:func:`point_at`): the arm nearer the target rises and straightens toward it, so
  the shoulder → elbow → wrist ray points at the target's position; it holds, then drops back;
- **iconic** (:func:`mime`): the hand traces a scaled copy of a motion through given points
  (e.g. from the referent to where it goes), starting in front of the body toward the first.

The timing (length 18-60 frames, onset, hold, retraction), the person's size and stance, sway,
keypoint noise, per-joint confidence (the legs are hidden by the body from above) and short
dropouts (confidence 0) are drawn from the generator, so the output looks like pose-estimator
output of one person.
"""
from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ltlkit.errors import ConfigError

__all__ = ["JOINTS", "Person", "mime", "point_at", "pointing_ray", "synth_gesture"]

JOINTS = ("nose", "neck", "r_shoulder", "r_elbow", "r_wrist", "l_shoulder", "l_elbow", "l_wrist",
          "r_hip", "r_knee", "r_ankle", "l_hip", "l_knee", "l_ankle", "r_eye", "l_eye", "r_ear",
          "l_ear")
_ARM = {"right": (2, 3, 4), "left": (5, 6, 7)}  # shoulder, elbow, wrist
_LEGS = [8, 9, 10, 11, 12, 13]
# Rest pose seen from above, facing +y, in units of the shoulder half-width: (forward, right)
_REST = np.array([
    [0.45, 0.0], [0.0, 0.0], [0.0, 1.0], [0.15, 1.1], [0.35, 1.05], [0.0, -1.0], [0.15, -1.1],
    [0.35, -1.05], [-0.15, 0.55], [-0.05, 0.6], [0.05, 0.6], [-0.15, -0.55], [-0.05, -0.6],
    [0.05, -0.6], [0.38, 0.18], [0.38, -0.18], [0.12, 0.38], [0.12, -0.38]])  # (18, 2)


@dataclass(frozen=True)
class Person:
    """Where the gesturing person stands and their size (workspace units)."""

    position: tuple[float, float] = (0.5, 0.05)  # the neck, seen from above
    facing: float = 90.0  # degrees; 90 = facing +y, into the kitchen
    shoulder: float = 0.08  # half the shoulder width
    arm: float = 0.25  # shoulder to wrist, arm straight

    def __post_init__(self) -> None:
        if len(self.position) != 2 or not np.isfinite(self.position).all():
            raise ConfigError(f"Person.position must be two finite numbers, got {self.position}")
        if not (self.shoulder > 0 and self.arm > self.shoulder):
            raise ConfigError("Person needs shoulder > 0 and arm > shoulder")

    @classmethod
    def sample(cls, rng: np.random.Generator) -> Person:
        """A person at the front of the counter, of random size and stance."""
        return cls((float(rng.uniform(0.3, 0.7)), float(rng.uniform(0.04, 0.07))),
                   float(rng.uniform(80.0, 100.0)), float(rng.uniform(0.07, 0.09)),
                   float(rng.uniform(0.22, 0.28)))

    def frame(self) -> tuple[np.ndarray, np.ndarray]:
        """Unit vectors ``(forward (2,), right (2,))`` of the body seen from above."""
        a = np.deg2rad(self.facing)
        fwd = np.array([np.cos(a), np.sin(a)])
        return fwd, np.array([fwd[1], -fwd[0]])

    def rest(self) -> np.ndarray:
        """Keypoints ``(18, 2)`` at rest."""
        fwd, right = self.frame()
        return (np.asarray(self.position) + self.shoulder * (_REST[:, :1] * fwd
                                                             + _REST[:, 1:] * right))


def pointing_ray(gesture: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The pointing arm's elbow ``(2,)`` and unit elbow → wrist direction ``(2,)``, averaged
    over the hold: the frames where a detected wrist is at least 95% of its farthest from its
    shoulder (the arm on the side that reaches farthest)."""
    g = np.asarray(gesture, dtype=np.float64)
    seen = g[..., 2] > 0  # (F, 18): a joint with confidence 0 was not detected
    reach = {side: np.where(seen[:, s] & seen[:, e] & seen[:, w],
                            np.linalg.norm(g[:, w, :2] - g[:, s, :2], axis=-1), -np.inf)
             for side, (s, e, w) in _ARM.items()}  # (F,) each
    side = max(reach, key=lambda k: float(reach[k].max()))
    hold = reach[side] >= 0.95 * reach[side].max()  # (F,)
    _, e, w = _ARM[side]
    d = (g[hold, w, :2] - g[hold, e, :2]).mean(0)
    return g[hold, e, :2].mean(0), d / (np.linalg.norm(d) + 1e-12)


def _envelope(frames: int, rng: np.random.Generator) -> np.ndarray:
    """0 → 1 (raise) → hold → partly back: how far the arm is from rest, (F,)."""
    t = np.linspace(0.0, 1.0, frames)
    onset = rng.uniform(0.0, 0.15)
    rise = onset + rng.uniform(0.15, 0.3)
    fall = rng.uniform(max(rise + 0.2, 0.7), 0.95)
    up = np.clip((t - onset) / (rise - onset), 0, 1)
    down = 1 - 0.7 * np.clip((t - fall) / (1 - fall + 1e-9), 0, 1)
    return (3 * up**2 - 2 * up**3) * down  # smoothstep raise, partial return


def _arm_side(person: Person, point: np.ndarray) -> str:
    """The arm on the side of ``point`` (seen from the person)."""
    _, right = person.frame()
    return "right" if float((point - np.asarray(person.position)) @ right) >= 0 else "left"


def _finish(pose: np.ndarray, rng: np.random.Generator, noise: float) -> np.ndarray:
    """Sway, keypoint noise, confidence and a dropout: ``(F, 18, 2)`` → ``(F, 18, 3)``."""
    frames = len(pose)
    sway = np.cumsum(rng.normal(0, 0.001, (frames, 1, 2)), axis=0)  # slow drift
    xy = pose + sway + rng.normal(0, noise, pose.shape)
    conf = np.clip(rng.normal(0.85, 0.08, (frames, 18)), 0.05, 1.0)  # (F, 18)
    conf[:, _LEGS] *= rng.uniform(0.1, 0.4)  # seen from above, the body hides the legs
    if rng.random() < 0.5:  # a short dropout of one joint
        j, start = int(rng.integers(0, 18)), int(rng.integers(0, frames))
        stop = min(frames, start + int(rng.integers(1, 6)))
        conf[start:stop, j] = 0.0
        xy[start:stop, j] = 0.0
    return np.concatenate([xy, conf[..., None]], axis=-1).astype(np.float32)


def _frames(frames: int | None, rng: np.random.Generator) -> int:
    n = int(frames if frames is not None else rng.integers(18, 61))
    if n < 2:
        raise ConfigError(f"a gesture needs at least 2 frames, got {n}")
    return n


def point_at(target: Sequence[float], rng: np.random.Generator, *, person: Person | None = None,
             frames: int | None = None, noise: float = 0.003) -> np.ndarray:
    """A deictic gesture ``(F, 18, 3)`` [x, y, confidence] toward ``target (2,)``.

    At the hold the shoulder, elbow and wrist of the arm on the target's side lie on the ray
    toward the target (up to ``noise``). ``person`` defaults to :meth:`Person.sample`;
    ``frames`` to a random length in [18, 60].
    """
    person = person if person is not None else Person.sample(rng)
    n = _frames(frames, rng)
    goal = np.asarray(target, dtype=np.float64)[:2]
    rest = person.rest()
    side = _arm_side(person, goal)
    s, e, w = _ARM[side]
    ray = goal - rest[s]
    u = ray / (np.linalg.norm(ray) + 1e-12)
    # the arm a little bent, or straight; never past a target within reach
    length = min(person.arm * rng.uniform(0.9, 1.0), 0.8 * float(np.linalg.norm(ray)))
    env = _envelope(n, rng)[:, None]  # (F, 1)
    pose = np.repeat(rest[None], n, axis=0)  # (F, 18, 2)
    pose[:, w] = (1 - env) * rest[w] + env * (rest[s] + length * u)
    pose[:, e] = (1 - env) * rest[e] + env * (rest[s] + 0.5 * length * u)
    return _finish(pose, rng, noise)


def mime(path: Sequence[Sequence[float]], rng: np.random.Generator, *,
         person: Person | None = None, frames: int | None = None,
         noise: float = 0.003) -> np.ndarray:
    """An iconic gesture ``(F, 18, 3)``: the hand traces a scaled copy of the motion through
    ``path (K, 2)`` (K >= 2 workspace points), starting in front of the body toward
    ``path[0]``; the hand's displacement is parallel to the motion's (its size is scaled to
    the arm's reach)."""
    pts = np.asarray(path, dtype=np.float64)[:, :2]
    if pts.ndim != 2 or len(pts) < 2:
        raise ConfigError(f"mime needs a path of at least 2 points, got shape {pts.shape}")
    person = person if person is not None else Person.sample(rng)
    n = _frames(frames, rng)
    rest = person.rest()
    side = _arm_side(person, pts[-1])
    s, e, w = _ARM[side]
    to_first = pts[0] - rest[s]
    home = rest[s] + 0.45 * person.arm * to_first / (np.linalg.norm(to_first) + 1e-12)
    extent = float(np.abs(pts - pts[0]).max()) + 1e-9
    scale = 0.5 * person.arm / extent * rng.uniform(0.8, 1.1)
    env = _envelope(n, rng)  # (F,)
    # progress along the path during the hold, by arc length, eased
    seg = np.linalg.norm(np.diff(pts, axis=0), axis=1)
    arc = np.concatenate([[0.0], np.cumsum(seg)]) / (seg.sum() + 1e-12)  # (K,)
    t = np.linspace(0, 1, n)
    first, last = float(t[np.argmax(env > 0.95)]), float(t[::-1][np.argmax(env[::-1] > 0.95)])
    tau = np.clip((t - first) / max(last - first, 1e-6), 0, 1)
    tau = 3 * tau**2 - 2 * tau**3  # (F,)
    along = np.stack([np.interp(tau, arc, pts[:, k]) for k in range(2)], -1)  # (F, 2)
    hand = home + scale * (along - pts[0])  # (F, 2)
    pose = np.repeat(rest[None], n, axis=0)  # (F, 18, 2)
    pose[:, w] = (1 - env[:, None]) * rest[w] + env[:, None] * hand
    pose[:, e] = (1 - env[:, None]) * rest[e] + env[:, None] * (0.55 * rest[s] + 0.45 * hand)
    return _finish(pose, rng, noise)


def synth_gesture(target: Sequence[float], rng: np.random.Generator, *,
                  path: Sequence[Sequence[float]] | None = None, person: Person | None = None,
                  frames: int | None = None, noise: float = 0.003) -> np.ndarray:
    """A gesture ``(F, 18, 3)``: :func:`mime` of ``path`` when given, else :func:`point_at`
    ``target``. Geometry in, keypoints out: no name of a task, action or object is read."""
    if path is not None:
        return mime(path, rng, person=person, frames=frames, noise=noise)
    return point_at(target, rng, person=person, frames=frames, noise=noise)
