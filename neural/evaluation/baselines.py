"""Non-learned baselines of the kitchen benchmark and the planner reference (numpy, no torch).

Every baseline predicts what the models predict, from what they are given at test time: the
first H steps of a trajectory (``observed``, per row) and, per baseline, the speech embedding,
the episode's workspace and its gold formula. Trajectories are ``(N, T, d)`` in normalized
workspace coordinates; a baseline reads only the steps ``t < H`` of ``points`` (the future may
be anything, even NaN) and returns ``(N, T, d)`` with those steps copied and the rest predicted.

- :func:`constant_velocity`: the mean of the last ``window`` observed displacements, held
  (H = 1: no displacement observed, the point stays);
- :func:`straight_line`: from the last observed point to a goal point at constant speed,
  arriving at the last step; the goal is :func:`goal_point` of the episode's gold formula in
  the episode's own workspace;
- :func:`nearest_episode`: the training episode nearest by speech embedding (cosine) and start
  point, shifted so that its step ``H - 1`` lies on the query's last observed point;
- :func:`planner_reference`: the planner given the gold formula (a reference, not a baseline:
  it knows the formula the models have to infer).

How the goal region is chosen (:func:`goal_proposition`, :func:`goal_region`): the goal
proposition is the target of the innermost ``F`` of the formula (the last region it requires
reaching: ``cutting_board`` in ``F(onion & F(knife & F cutting_board)) & G !stove``); its region
is the one of the episode's workspace that makes it true, and where several do (a distractor
copy ``bowl_2`` also makes ``bowl`` true) the one whose centroid is nearest the last observed
point. It is read from the formula and the workspace only, never from the demonstration.

Choices (the constant-velocity window, the nearest-neighbour start weight) are made on the
validation split only (:func:`tune`): the test split is scored once.
"""
from __future__ import annotations

import logging
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from ltlkit.errors import DataError, InfeasibleError
from ltlkit.formula import Formula
from ltlkit.grammar.ast import Atom, Binary, Bounded, Node, Unary, children
from ltlkit.neural.data.episodes import planning_view
from ltlkit.neural.data.layouts import instances, region_class
from ltlkit.neural.data.preprocess import fit_trajectory
from ltlkit.neural.data.tasks import task

if TYPE_CHECKING:  # pragma: no cover
    from ltlkit.neural.data.demonstrations import DemoGenerator
    from ltlkit.neural.data.sample import Sample
    from ltlkit.region import Region
    from ltlkit.workspace import Workspace

__all__ = [
    "EpisodeLibrary",
    "constant_velocity",
    "goal_point",
    "goal_proposition",
    "goal_region",
    "nearest_episode",
    "planner_reference",
    "speech_matrix",
    "straight_line",
    "tune",
]

log = logging.getLogger(__name__)


def _check(points: np.ndarray, observed: Any) -> tuple[np.ndarray, np.ndarray]:
    """``points`` as floats (N, T, d) and ``observed`` as ints (N,) with 1 <= H < T."""
    pts = np.asarray(points, dtype=float)
    if pts.ndim != 3:
        raise DataError(f"points must be (N, T, d), got {pts.shape}")
    obs = np.broadcast_to(np.asarray(observed, dtype=int), pts.shape[:1]).copy()
    if (obs < 1).any() or (obs >= pts.shape[1]).any():
        raise DataError(f"observed steps must be in [1, {pts.shape[1]}), got "
                        f"{sorted(set(obs.tolist()))}")
    return pts, obs


def _history(pts: np.ndarray, obs: np.ndarray) -> np.ndarray:
    """(N, T, d): the observed steps of ``pts``, NaN after them (nothing later is read)."""
    keep = np.arange(pts.shape[1])[None] < obs[:, None]  # (N, T)
    return np.where(keep[..., None], pts, np.nan)


def _last(hist: np.ndarray, obs: np.ndarray) -> np.ndarray:
    """(N, d): the last observed point of each row."""
    return hist[np.arange(len(obs)), obs - 1]


def constant_velocity(points: np.ndarray, observed: Any, *, window: int = 1) -> np.ndarray:
    """Hold the mean of the last ``window`` observed displacements: ``p[t] = p[H-1] + (t - H +
    1) · v`` for ``t >= H`` (v = 0 when H = 1). ``points`` (N, T, d), ``observed`` (N,) or one H.
    """
    if isinstance(window, bool) or not isinstance(window, int) or window < 1:
        raise DataError(f"window must be an integer >= 1, got {window!r}")
    pts, obs = _check(points, observed)
    hist = _history(pts, obs)
    _, t_all, d = pts.shape
    out = hist.copy()
    for i, h in enumerate(obs):
        k = min(window, h - 1)  # displacements observed
        v = np.zeros(d) if k == 0 else (hist[i, h - 1] - hist[i, h - 1 - k]) / k  # (d,)
        out[i, h:] = hist[i, h - 1] + np.arange(1, t_all - h + 1)[:, None] * v
    return out


def straight_line(points: np.ndarray, observed: Any, goals: np.ndarray) -> np.ndarray:
    """From the last observed point to ``goals`` (N, d) at constant speed, reaching the goal
    at the last step ``T - 1``."""
    pts, obs = _check(points, observed)
    goals = np.asarray(goals, dtype=float)
    if goals.shape != (pts.shape[0], pts.shape[2]):
        raise DataError(f"goals must be (N, d) = {(pts.shape[0], pts.shape[2])}, "
                        f"got {goals.shape}")
    hist = _history(pts, obs)
    t_all = pts.shape[1]
    out = hist.copy()
    for i, h in enumerate(obs):
        frac = np.arange(1, t_all - h + 1) / (t_all - h)  # (T - H,), 1 at the last step
        out[i, h:] = hist[i, h - 1] + frac[:, None] * (goals[i] - hist[i, h - 1])
    return out


def _depth_first(node: Node, depth: int, found: list[tuple[int, Node]]) -> None:
    """Collect ``(F depth, operand)`` of every eventuality (``F``, bounded ``F``, ``U``)."""
    if isinstance(node, Unary) and node.op == "F":
        found.append((depth + 1, node.arg))
        depth += 1
    elif isinstance(node, Bounded) and node.op == "F":
        found.append((depth + 1, node.arg))
        depth += 1
    elif isinstance(node, Binary) and node.op in ("U", "M"):
        found.append((depth + 1, node.right))
    for child in children(node):
        _depth_first(child, depth, found)


def _first_atom(node: Node) -> str | None:
    """The proposition an eventuality's operand reaches: itself, or a conjunction's first
    plain proposition (``onion`` in ``onion & F(...)``)."""
    if isinstance(node, Atom):
        return node.name
    if isinstance(node, Binary) and node.op == "&":
        for side in (node.left, node.right):
            if isinstance(side, Atom):
                return side.name
        return _first_atom(node.left) or _first_atom(node.right)
    return None


def goal_proposition(formula: Any) -> str:
    """The goal proposition of ``formula`` (see the module docstring): the target of its most
    deeply nested eventuality, the last of them on a tie. DataError when it has none."""
    found: list[tuple[int, Node]] = []
    _depth_first(Formula.coerce(formula).node, 0, found)
    targets = [(depth, i, _first_atom(arg)) for i, (depth, arg) in enumerate(found)]
    targets = [t for t in targets if t[2] is not None]
    if not targets:
        raise DataError(f"`{formula}` has no eventuality over a proposition: no goal region")
    return str(max(targets)[2])


def goal_region(formula: Any, workspace: Workspace, near: Sequence[float]) -> Region:
    """The region of :func:`goal_proposition` in ``workspace``; of several, the one whose
    centroid is nearest ``near`` (the last observed point). DataError when none has it."""
    prop = goal_proposition(formula)
    regions = [r for r in workspace.regions if prop in r.aps]
    if not regions:
        raise DataError(f"workspace {workspace.name!r} has no region where {prop!r} holds")
    here = np.asarray(near, dtype=float)
    return min(regions, key=lambda r: float(np.linalg.norm(r.centroid - here)))


def goal_point(formula: Any, workspace: Workspace, near: Sequence[float]) -> np.ndarray:
    """The centroid (d,) of :func:`goal_region`."""
    return np.asarray(goal_region(formula, workspace, near).centroid, dtype=float)


@dataclass(frozen=True, eq=False)
class EpisodeLibrary:
    """Training episodes for :func:`nearest_episode`: unit speech embeddings (M, E) (zeros
    where absent), start points (M, d) and whole trajectories (M, T, d)."""

    speech: np.ndarray
    starts: np.ndarray
    points: np.ndarray

    def __post_init__(self) -> None:
        pts = np.asarray(self.points, dtype=float)
        speech = np.asarray(self.speech, dtype=float)
        if pts.ndim != 3 or not len(pts) or speech.shape[:1] != pts.shape[:1]:
            raise DataError(f"EpisodeLibrary needs (M, T, d) points and (M, E) speech for the "
                            f"same M >= 1, got {pts.shape} and {speech.shape}")
        object.__setattr__(self, "points", pts)
        object.__setattr__(self, "speech", _unit(speech))
        object.__setattr__(self, "starts", np.asarray(self.starts, dtype=float))

    @classmethod
    def from_samples(cls, samples: Sequence[Sample], steps: int) -> EpisodeLibrary:
        """The library of samples with a trajectory (fitted to ``steps`` steps)."""
        kept = [s for s in samples if s.trajectory is not None]
        if not kept:
            raise DataError("no training episode with a trajectory for the nearest baseline")
        pts = np.stack([fit_trajectory(np.asarray(s.trajectory.points)[:, :2], steps)[0]
                        for s in kept])  # type: ignore[union-attr]
        return cls(speech_matrix(kept), pts[:, 0], pts)


def speech_matrix(samples: Sequence[Sample], dim: int | None = None) -> np.ndarray:
    """(N, E) speech embeddings of ``samples``, zeros where a sample has none."""
    dims = {s.speech.shape[0] for s in samples if s.speech is not None}
    e = dim if dim is not None else (dims.pop() if dims else 1)
    return np.stack([np.zeros(e) if s.speech is None else np.asarray(s.speech, float)
                     for s in samples])


def _unit(x: np.ndarray) -> np.ndarray:
    norm = np.linalg.norm(x, axis=-1, keepdims=True)
    return np.where(norm > 0, x / np.where(norm > 0, norm, 1.0), 0.0)


def nearest_episode(library: EpisodeLibrary, speech: np.ndarray, points: np.ndarray,
                    observed: Any, *, start_weight: float = 1.0
                    ) -> tuple[np.ndarray, np.ndarray]:
    """(predictions (N, T, d), chosen library indices (N,)).

    The distance of query i to episode j is ``(1 - cos(speech_i, speech_j)) + start_weight ·
    |start_i - start_j|``; the chosen episode's steps ``t >= H`` are shifted by
    ``p_i[H-1] - q_j[H-1]`` (it continues from the query's last observed point).
    """
    pts, obs = _check(points, observed)
    if pts.shape[1:] != library.points.shape[1:]:
        raise DataError(f"queries {pts.shape[1:]} and library {library.points.shape[1:]} "
                        "differ in steps or dimension")
    hist = _history(pts, obs)
    q = _unit(np.asarray(speech, dtype=float))  # (N, E)
    cos = q @ library.speech.T  # (N, M)
    gap = np.linalg.norm(hist[:, 0, None] - library.starts[None], axis=-1)  # (N, M)
    index = np.argmin((1.0 - cos) + start_weight * gap, axis=1)  # (N,)
    out = hist.copy()
    for i, (j, h) in enumerate(zip(index, obs, strict=True)):
        ref = library.points[j]
        out[i, h:] = ref[h:] - ref[h - 1] + hist[i, h - 1]
    return out, index


def tune(predict: Callable[[Any], np.ndarray], grid: Sequence[Any],
         score: Callable[[np.ndarray], float]) -> tuple[Any, dict[str, float]]:
    """The value of ``grid`` whose ``predict(value)`` has the lowest ``score`` (on val), with
    every value's score (for the record)."""
    if not grid:
        raise DataError("tune needs a non-empty grid")
    scores = {str(v): float(score(predict(v))) for v in grid}
    best = min(grid, key=lambda v: scores[str(v)])
    return best, scores


def planner_reference(samples: Sequence[Sample], gen: DemoGenerator, *, steps: int
                      ) -> tuple[np.ndarray, int]:
    """(trajectories (N, steps, d), plans that failed): the planner given each episode's gold
    formula, from its start, in its own workspace (the planning view of its referent where
    the referent's class has distractor copies, as the demonstrations are planned), smoothed
    onto the bounds. A failed plan stays at its start (it then fails its formula)."""
    out, failed = [], 0
    for s in samples:
        if s.trajectory is None:
            raise DataError(f"sample {s.uid!r} has no trajectory (no start to plan from)")
        start = np.asarray(s.trajectory.points, dtype=float)[0, :2]
        ws = s.workspace if s.workspace is not None else gen.workspace
        if s.referent and s.referent in ws.names:
            cls = region_class(ws.region(s.referent))
            if len(instances(ws, cls)) > 1:
                ws = planning_view(ws, cls, s.referent)
        t = task(s.task)
        text = t.template if s.formula == t.formula else str(s.formula)
        try:
            pts = gen.with_workspace(ws).plan_points(text, tuple(start))
        except (InfeasibleError, DataError) as exc:
            log.info("no reference plan for %s: %s", s.uid, str(exc).splitlines()[0])
            failed += 1
            pts = np.repeat(start[None], steps, axis=0)
        out.append(fit_trajectory(np.asarray(pts)[:, :2], steps)[0])
    return np.stack(out), failed
