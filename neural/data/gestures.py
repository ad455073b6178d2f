"""Synthetic 2-D gesture keypoints: pointing and iconic motions toward the referenced object.

A speaker stands in front of the kitchen (camera view: x to the right, y up, normalized image
coordinates). Joints follow OpenPose COCO-18 order (:data:`JOINTS`). A gesture raises the arm
nearer the object, points toward the object's position in the kitchen (the workspace is seen
from the front, so a region's x maps to left/right and its y to height), performs an iconic
motion for the action (chopping, stirring circles, pouring arcs, twisting a knob, ...) and
returns toward rest. Sway, keypoint noise, per-joint confidence and short dropouts (confidence 0)
make it look like pose-estimator output.
"""
from __future__ import annotations

import numpy as np

__all__ = ["JOINTS", "REST_POSE", "synth_gesture"]

JOINTS = ("nose", "neck", "r_shoulder", "r_elbow", "r_wrist", "l_shoulder", "l_elbow", "l_wrist",
          "r_hip", "r_knee", "r_ankle", "l_hip", "l_knee", "l_ankle", "r_eye", "l_eye", "r_ear",
          "l_ear")
# Rest pose in body units (neck at the origin, y up; the camera sees the person's right on
# the image left).
REST_POSE = np.array([
    [0.0, 0.25], [0.0, 0.0], [-0.18, -0.02], [-0.22, -0.30], [-0.22, -0.55],
    [0.18, -0.02], [0.22, -0.30], [0.22, -0.55], [-0.10, -0.60], [-0.11, -1.00],
    [-0.12, -1.40], [0.10, -0.60], [0.11, -1.00], [0.12, -1.40], [-0.05, 0.30],
    [0.05, 0.30], [-0.09, 0.27], [0.09, 0.27]])  # (18, 2)
_ARM = {"right": (2, 3, 4), "left": (5, 6, 7)}  # shoulder, elbow, wrist


def _iconic(action: str, phase: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """Offset of the wrist (F, 2) in body units for an action's iconic motion."""
    amp = rng.uniform(0.05, 0.1)
    cycles = rng.uniform(2.0, 4.0)
    w = 2 * np.pi * cycles * phase
    zero = np.zeros_like(phase)
    motions = {
        "cut": (zero, -amp * np.abs(np.sin(w))),  # chopping up and down
        "stir": (amp * np.cos(w), amp * 0.6 * np.sin(w)),  # circles
        "pour": (amp * np.sin(np.pi * phase), -amp * (1 - np.cos(np.pi * phase))),  # tilt arc
        "turn_on": (amp * 0.5 * np.cos(w / 2), amp * 0.5 * np.sin(w / 2)),  # twist a knob
        "turn_off": (amp * 0.5 * np.cos(-w / 2), amp * 0.5 * np.sin(-w / 2)),
        "pick": (zero, -amp * np.sin(np.pi * phase)),  # reach down and lift
        "place": (zero, -amp * phase),  # set down
        "remove": (zero, amp * phase),  # lift off
        "sprinkle": (amp * 0.3 * np.sin(2 * w), amp * 0.3 * np.cos(2 * w)),  # shake
        "grind": (amp * 0.4 * np.cos(2 * w), amp * 0.4 * np.sin(2 * w)),
        "serve": (amp * np.sin(np.pi * phase), amp * 0.5 * np.sin(2 * np.pi * phase)),  # scoop
        "clean": (amp * np.sin(w), zero),  # wipe side to side
        "move": (2 * amp * np.sin(np.pi * phase), zero),  # sweep
    }
    dx, dy = motions.get(action, (zero, zero))
    return np.stack([dx, dy], axis=-1)


def _envelope(frames: int, rng: np.random.Generator) -> np.ndarray:
    """0 → 1 (raise) → hold → partly back: how far the arm is from rest, (F,)."""
    t = np.linspace(0.0, 1.0, frames)
    rise, fall = rng.uniform(0.15, 0.3), rng.uniform(0.75, 0.95)
    up = np.clip(t / rise, 0, 1)
    down = 1 - 0.7 * np.clip((t - fall) / (1 - fall + 1e-9), 0, 1)
    return (3 * up**2 - 2 * up**3) * down  # smoothstep raise, partial return


def synth_gesture(target: np.ndarray, action: str, rng: np.random.Generator, *,
                  frames: int | None = None, noise: float = 0.006) -> np.ndarray:
    """A gesture ``(F, 18, 3)`` [x, y, confidence] toward ``target`` (workspace coords (2,)).

    ``frames`` defaults to a random length in [18, 60].
    """
    frames = int(frames if frames is not None else rng.integers(18, 61))
    target = np.asarray(target, dtype=np.float64)[:2]
    scale = rng.uniform(0.16, 0.24)  # body size in image units
    neck = np.array([rng.uniform(0.4, 0.6), rng.uniform(0.6, 0.75)])
    side = "right" if target[0] < 0.5 else "left"  # the arm nearer the object (image side)
    sh, el, wr = _ARM[side]
    pose = np.repeat(REST_POSE[None], frames, axis=0)  # (F, 18, 2) body units
    shoulder = REST_POSE[sh]
    # pointing direction in body units: kitchen x → left/right, kitchen y → height
    aim = np.array([(target[0] - 0.5) * 1.6, (target[1] - 0.45) * 1.2]) - shoulder * 0.2
    aim /= np.linalg.norm(aim) + 1e-9
    env = _envelope(frames, rng)[:, None]  # (F, 1)
    reach = 0.5 * aim[None] + _iconic(action, np.linspace(0, 1, frames), rng) * env
    wrist = (1 - env) * REST_POSE[wr] + env * (shoulder + reach)  # (F, 2)
    elbow = (1 - env) * REST_POSE[el] + env * (shoulder + 0.5 * reach + [0.0, -0.05])
    pose[:, wr], pose[:, el] = wrist, elbow
    sway = np.cumsum(rng.normal(0, 0.004, (frames, 1, 2)), axis=0)  # (F, 1, 2) slow drift
    xy = neck + scale * pose + sway + rng.normal(0, noise, (frames, 18, 2))
    conf = np.clip(rng.normal(0.85, 0.08, (frames, 18)), 0.05, 1.0)  # (F, 18)
    conf[:, [9, 10, 12, 13]] *= rng.uniform(0.3, 0.8)  # legs often occluded by the counter
    if rng.random() < 0.5:  # a short dropout of one joint
        j, start = int(rng.integers(0, 18)), int(rng.integers(0, frames))
        stop = min(frames, start + int(rng.integers(1, 6)))
        conf[start:stop, j] = 0.0
        xy[start:stop, j] = 0.0
    return np.concatenate([xy, conf[..., None]], axis=-1).astype(np.float32)
