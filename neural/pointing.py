"""What a pointing gesture points at: regions of the workspace, then the tasks whose object
they are.

A deictic instruction ("dice this one here", "pull that one away") names its action but not
its object; the speaker's pointing arm does. :func:`arm_ray` reads the pointing ray from the
keypoints (OpenPose COCO-18, workspace coordinates, as :mod:`.data.gestures` makes them and a
top-down pose estimator gives them): from the shoulder of the arm that reaches farthest
through its wrist, averaged over the hold. :func:`pointed_props` turns it into a probability
over the workspace's propositions: each region gets ``exp(-angle^2 / 2 sigma^2)`` of the angle
between the ray and the direction to its centroid (normalised over the regions), and a
proposition the mass of the regions that carry it. :func:`task_log_factors` gives each of the
28 kitchen tasks ``weight * log(p(task.object) + floor)``: the factor
:class:`~ltlkit.neural.intent.IntentClassifier` multiplies its text likelihood by.

The ray's origin is the shoulder, not the elbow: the three joints lie on the ray at the hold,
and the shoulder → wrist baseline is twice the elbow → wrist one, so keypoint noise bends it
half as much (train+val deictic episodes of the fast demo run: the referent is the most
pointed-at region in 85% against 78% from the elbow). ``sigma`` and ``weight`` were chosen on
the validation split (``python benchmarks/generate.py --formula-only --split val``).

Nothing here reads a task, action or object name from the gesture: geometry in, region
probabilities out.
"""
from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np

from ltlkit.errors import DataError
from ltlkit.workspace import Workspace

__all__ = ["POINTING_FLOOR", "POINTING_SIGMA", "POINTING_WEIGHT", "arm_ray", "check_gesture",
           "pointed_props", "read_gesture", "task_log_factors"]

#: angular spread (radians) of the pointing likelihood; chosen on val among 0.02, 0.05, 0.1
POINTING_SIGMA = 0.05
#: exponent of the pointing factor against the text likelihood; chosen on val among 0.5, 1, 2
POINTING_WEIGHT = 2.0
#: probability floor of an object no region on the ray carries (the text can still win)
POINTING_FLOOR = 1e-3

_N_JOINTS = 18
_ARMS = {"right": (2, 4), "left": (5, 7)}  # shoulder, wrist (COCO-18)
_MIN_REACH = 1e-6


def check_gesture(gesture: object, field: str = "gesture") -> np.ndarray:
    """``gesture`` as a float array ``(F, 18, 3)`` (x, y, confidence per joint and frame), or
    :class:`~ltlkit.errors.DataError` naming ``field``, the shape and what is wrong."""
    try:
        g = np.asarray(gesture, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise DataError(f"{field}: keypoints must be numbers: {exc}") from None
    if g.ndim != 3 or g.shape[1:] != (_N_JOINTS, 3) or g.shape[0] < 1:
        raise DataError(f"{field}: expected keypoints (frames, {_N_JOINTS}, 3) [x, y, "
                        f"confidence] (OpenPose COCO-18), got shape {g.shape}")
    if not np.isfinite(g).all():
        frame = int(np.argwhere(~np.isfinite(g))[0][0])
        raise DataError(f"{field}: frame {frame} has a non-finite keypoint value")
    return g


def arm_ray(gesture: object) -> tuple[np.ndarray, np.ndarray] | None:
    """The pointing ray: the shoulder ``(2,)`` and the unit shoulder → wrist direction
    ``(2,)`` of the arm that reaches farthest, averaged over its hold (the frames where the
    wrist is at least 95% of its farthest from the shoulder); None when no frame sees a
    shoulder and wrist of one arm (confidence 0 = not detected)."""
    g = check_gesture(gesture)
    seen = g[..., 2] > 0  # (F, 18)
    reach = {side: np.where(seen[:, s] & seen[:, w],
                            np.linalg.norm(g[:, w, :2] - g[:, s, :2], axis=-1), -np.inf)
             for side, (s, w) in _ARMS.items()}  # (F,) per arm
    side = max(reach, key=lambda k: float(reach[k].max()))
    far = float(reach[side].max())
    if not far > _MIN_REACH:
        return None
    hold = reach[side] >= 0.95 * far  # (F,)
    s, w = _ARMS[side]
    origin = g[hold, s, :2].mean(0)
    d = (g[hold, w, :2] - g[hold, s, :2]).mean(0)
    norm = float(np.linalg.norm(d))
    return (origin, d / norm) if norm > _MIN_REACH else None


def pointed_props(gesture: object, workspace: Workspace,
                  sigma: float = POINTING_SIGMA) -> dict[str, float]:
    """Probability that the gesture points at a region carrying each proposition of
    ``workspace`` (a region's name counts as one of its propositions); empty when the
    gesture has no readable ray or the workspace is not 2-D. The regions' probabilities sum
    to 1; a proposition on several regions adds theirs."""
    if not sigma > 0:
        raise DataError(f"pointing sigma must be > 0 radians, got {sigma!r}")
    ray = arm_ray(gesture)
    if ray is None or workspace.dim != 2 or not workspace.regions:
        return {}
    origin, direction = ray
    to = np.array([np.asarray(r.centroid, dtype=np.float64)[:2] for r in workspace.regions])
    to -= origin  # (R, 2)
    cos = to @ direction / np.maximum(np.linalg.norm(to, axis=1), 1e-12)
    angle = np.arccos(np.clip(cos, -1.0, 1.0))  # (R,)
    logit = -angle**2 / (2 * sigma**2)
    p = np.exp(logit - logit.max())
    p /= p.sum()
    out: dict[str, float] = {}
    for region, pr in zip(workspace.regions, p, strict=True):
        for ap in {region.name, *region.aps}:
            out[ap] = out.get(ap, 0.0) + float(pr)
    return out


def task_log_factors(gesture: object, workspace: Workspace, objects: Sequence[str], *,
                     sigma: float = POINTING_SIGMA, weight: float = POINTING_WEIGHT,
                     floor: float = POINTING_FLOOR) -> np.ndarray:
    """``weight * log(p(object) + floor)`` per entry of ``objects`` (the tasks' objects, in
    task order), ``(K,)``; zeros when the gesture points nowhere readable (the text alone
    decides)."""
    props = pointed_props(gesture, workspace, sigma)
    if not props:
        return np.zeros(len(objects))
    return weight * np.log(np.array([props.get(o, 0.0) for o in objects]) + floor)


def read_gesture(path: str | Path, *, what: str = "keypoints") -> np.ndarray:
    """Keypoints from ``path``: a ``.npy`` array (never unpickled) or a ``.json`` list of
    frames, checked by :func:`check_gesture`; :class:`~ltlkit.errors.DataError` naming the
    file for any other suffix, an unreadable file or a bad shape (``what`` names what the
    file was given as, e.g. ``"--gesture"``)."""
    import json

    where = Path(path)
    if where.suffix not in (".npy", ".json"):
        raise DataError(f"{path}: {what} takes a .npy or .json file, got "
                        f"{where.suffix or 'no suffix'!r}")
    try:
        value: object = (np.load(where, allow_pickle=False) if where.suffix == ".npy"
                         else json.loads(where.read_text(encoding="utf-8")))
    except (OSError, ValueError) as exc:  # unreadable, pickled, or not JSON
        raise DataError(f"{path}: cannot read keypoints: {exc}") from None
    return check_gesture(value, field=str(path))
