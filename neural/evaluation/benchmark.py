"""Rows of the kitchen benchmark: scoring predictions on test episodes, and the baselines' rows.

A row scores trajectories ``(K, N, T, d)`` (K samples per episode) against the episodes'
demonstrations on the predicted steps ``t >= H`` only (:func:`episode_targets`):

- ``ade``, ``fde``: mean over steps, samples and episodes; ``ade_best``, ``fde_best``: best of the
  K samples per episode (``k`` says how many), then the mean;
- ``ade_referential``, ``fde_referential``: the same means on the episodes whose instruction is
  referential ("put it there", "the other bowl": ``sample.referential``), ``n_referential`` of
  them;
- ``sat``, ``sat_smoothed``: share of the whole trajectories (observed steps included) that
  satisfy their gold formula in their episode's own workspace, before and after the spec-free
  smoother projects them onto the bounds; ``bounds_violated``, ``bounds_violated_smoothed``:
  share exceeding the velocity / acceleration bounds (:mod:`.formal`).

:func:`baseline_rows` gives the rows of :mod:`.baselines` (choices made on val) and the planner
reference; :func:`episodes_id` names a set of test episodes, so that rows of different runs are
compared only on the same episodes.
"""
from __future__ import annotations

import hashlib
from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING, Any

import numpy as np

from ltlkit.errors import DataError
from ltlkit.neural.data.preprocess import fit_trajectory
from ltlkit.neural.evaluation import baselines
from ltlkit.neural.evaluation.formal import bounds_ok, satisfied
from ltlkit.neural.evaluation.metrics import ade, fde

if TYPE_CHECKING:  # pragma: no cover
    from ltlkit.neural.data.demonstrations import DemoGenerator
    from ltlkit.neural.data.sample import Sample
    from ltlkit.workspace import Workspace

__all__ = ["ROW_KEYS", "baseline_rows", "episode_targets", "episodes_id", "score"]

# the keys every trajectory row has (besides what its maker adds: pathway, run, dropped, ...)
ROW_KEYS = ("name", "split", "n", "k", "ade", "fde", "ade_best", "fde_best", "ade_referential",
            "fde_referential", "n_referential", "sat", "sat_smoothed", "bounds_violated",
            "bounds_violated_smoothed")


def episode_targets(samples: Sequence[Sample], steps: int
                    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(demonstrations (N, T, 2), scored (N, T) bool, observed (N,)) of the episodes: the
    trajectories fitted to ``steps`` as the loaders fit them, True at real steps ``t >= H``."""
    if not samples:
        raise DataError("no episodes to score (an empty split?)")
    gts, masks, obs = [], [], []
    for s in samples:
        if s.trajectory is None:
            raise DataError(f"sample {s.uid!r} has no trajectory to score against")
        pts, mask = fit_trajectory(np.asarray(s.trajectory.points, dtype=float)[:, :2], steps)
        h = min(s.observed, steps - 1)
        gts.append(pts)
        masks.append(mask & (np.arange(steps) >= h))
        obs.append(h)
    return np.stack(gts), np.stack(masks), np.array(obs, dtype=int)


def episodes_id(samples: Sequence[Sample]) -> str:
    """A short id of a set of episodes (their uids and layouts, in order)."""
    text = "\n".join(f"{s.uid} {s.layout_id} {s.split}" for s in samples)
    return hashlib.sha1(text.encode()).hexdigest()[:12]


def _workspaces(samples: Sequence[Sample], default: Workspace | None) -> list[Any]:
    out = [s.workspace if s.workspace is not None else default for s in samples]
    if any(w is None for w in out):
        raise DataError("an episode without a workspace, and no default workspace given")
    return out


def score(name: str, pred: np.ndarray, samples: Sequence[Sample], *, bounds: dict[str, Any],
          workspace: Workspace | None = None, smooth: bool = True, split: str = "test",
          **extra: Any) -> dict[str, Any]:
    """The row ``name`` (see the module docstring) of predictions ``pred`` (N, T, d) or
    (K, N, T, d) for ``samples``; ``bounds`` has ``dt``, ``vmax``, ``amax`` (``norm`` box);
    ``workspace`` is used for episodes without their own; ``extra`` is added to the row."""
    pts = np.asarray(pred, dtype=float)
    pts = pts[None] if pts.ndim == 3 else pts  # (K, N, T, d)
    gt, scored, _ = episode_targets(samples, pts.shape[2])
    k, n = pts.shape[:2]
    row: dict[str, Any] = {"name": name, "split": split, "n": n, "k": k,
                           "ade": ade(pts, gt, scored), "fde": fde(pts, gt, scored),
                           "ade_best": ade(pts, gt, scored, reduce="best"),
                           "fde_best": fde(pts, gt, scored, reduce="best")}
    ref = np.array([bool(s.referential) for s in samples])
    row["n_referential"] = int(ref.sum())
    row["ade_referential"] = ade(pts[:, ref], gt[ref], scored[ref]) if ref.any() else None
    row["fde_referential"] = fde(pts[:, ref], gt[ref], scored[ref]) if ref.any() else None
    flat = pts.reshape(-1, *pts.shape[2:])  # (K·N, T, d)
    spaces = _workspaces(samples, workspace) * k
    formulas = [s.formula for s in samples] * k
    b = {"dt": float(bounds["dt"]), "vmax": float(bounds["vmax"]), "amax": float(bounds["amax"])}
    row["sat"] = float(satisfied(flat, formulas, spaces).mean())
    row["bounds_violated"] = float(1.0 - bounds_ok(flat, **b).mean())
    row["sat_smoothed"] = row["bounds_violated_smoothed"] = None
    if smooth:
        from ltlkit.synthesis import Smoother

        smoothed = np.asarray(Smoother(flat.shape[1], **b).project(flat).points, dtype=float)
        row["sat_smoothed"] = float(satisfied(smoothed, formulas, spaces).mean())
        row["bounds_violated_smoothed"] = float(1.0 - bounds_ok(smoothed, **b).mean())
    row.update(extra)
    return row


def _val_ade(samples: Sequence[Sample], steps: int) -> Callable[[np.ndarray], float]:
    """The mean ADE on ``samples`` of a prediction (N, T, d): the score of a choice."""
    gt, scored, _ = episode_targets(samples, steps)
    return lambda pred: ade(pred, gt, scored)


def baseline_rows(train: Sequence[Sample], val: Sequence[Sample], test: Sequence[Sample], *,
                  steps: int, bounds: dict[str, Any], gen: DemoGenerator | None = None,
                  workspace: Workspace | None = None, smooth: bool = True
                  ) -> list[dict[str, Any]]:
    """``baseline:cv``, ``baseline:straight``, ``baseline:nearest`` and (with ``gen``, whose
    plans are cached) ``reference:planner`` on ``test``; each choice is made on ``val``."""
    rows = []
    val_pts, _, val_obs = episode_targets(val, steps)
    test_pts, _, test_obs = episode_targets(test, steps)
    val_score = _val_ade(val, steps)
    window, tried = baselines.tune(
        lambda w: baselines.constant_velocity(val_pts, val_obs, window=w), (1, 2, 3, 5, 9),
        val_score)
    rows.append(score("baseline:cv", baselines.constant_velocity(test_pts, test_obs,
                                                                 window=window), test,
                      bounds=bounds, workspace=workspace, smooth=smooth,
                      params={"window": window}, val_ade=tried,
                      note="mean of the last `window` observed displacements, held"))
    spaces = _workspaces(test, workspace)
    goals = np.stack([baselines.goal_point(s.formula, ws, test_pts[i, h - 1])
                      for i, (s, ws, h) in enumerate(zip(test, spaces, test_obs, strict=True))])
    rows.append(score("baseline:straight", baselines.straight_line(test_pts, test_obs, goals),
                      test, bounds=bounds, workspace=workspace, smooth=smooth,
                      note="last observed point -> centroid of the gold formula's goal region "
                           "(innermost F target; nearest instance), constant speed"))
    library = baselines.EpisodeLibrary.from_samples(train, steps)
    dim = library.speech.shape[1]
    val_speech = baselines.speech_matrix(val, dim)
    weight, tried = baselines.tune(
        lambda w: baselines.nearest_episode(library, val_speech, val_pts, val_obs,
                                            start_weight=w)[0],
        (0.0, 0.5, 1.0, 2.0, 5.0, 20.0), val_score)
    pred, _ = baselines.nearest_episode(library, baselines.speech_matrix(test, dim), test_pts,
                                        test_obs, start_weight=weight)
    rows.append(score("baseline:nearest", pred, test, bounds=bounds, workspace=workspace,
                      smooth=smooth, params={"start_weight": weight}, val_ade=tried,
                      note="nearest training episode by speech cosine + start distance, "
                           "shifted to the last observed point"))
    if gen is not None:
        plans, failed = baselines.planner_reference(test, gen, steps=steps)
        rows.append(score("reference:planner", plans, test, bounds=bounds, workspace=workspace,
                          smooth=smooth, failed=failed,
                          note="the planner given the gold formula (a reference, not a "
                               "learned model): plans from the start, all steps its own"))
    return rows
