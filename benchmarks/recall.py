"""What the kitchen split's test set shares with training: ADE/FDE of recall baselines.

Builds the dataset of the README's kitchen table (version 1, ``DatasetConfig(version=1)``:
the fixed kitchen; the ``TrainConfig`` defaults: 1,500 samples, data seed 0, split by speaker)
and scores, on the test split, two baselines that learn
nothing but look the answer up in training, in the table's metric (normalized coordinates,
mean over steps and conditions, 50 steps):

- ``task mean``: the mean training demonstration of the same task and start cluster, as
  displacements from its start, shifted to the test start;
- ``task mean, end kept``: the same mean in absolute coordinates, with the offset to the test
  start faded out linearly over the steps (so it ends where the training demonstrations end);
- ``nearest``: the training demonstration of the same task whose start is nearest, shifted;
- ``straight line``: from the test start straight to the task's training endpoint.

It also reports how close each test endpoint lies to a training endpoint of the same task.
Every episode uses the one embedded kitchen layout, so the endpoints are set by the task and
training shows them all: ADE/FDE on this split measure recall, not generalization to new
layouts. No baseline file in ../shared/baselines is involved. Last line: JSON.

    python benchmarks/recall.py [--n 1500] [--seed 0]
"""
from __future__ import annotations

import argparse
import json
import time
from collections import defaultdict

import numpy as np

from ltlkit.neural.data.demonstrations import START_CLUSTERS
from ltlkit.neural.data.kitchen import DatasetConfig, KitchenDataset
from ltlkit.neural.data.preprocess import fit_trajectory
from ltlkit.neural.evaluation.metrics import ade, fde
from ltlkit.neural.models.config import TrainConfig

STEPS = 50
CLUSTERS = np.asarray(START_CLUSTERS)  # (C, 2)


def _cluster(start: np.ndarray) -> int:
    return int(np.argmin(np.linalg.norm(CLUSTERS - start, axis=1)))


def _arrays(samples: list) -> tuple[list[str], np.ndarray, np.ndarray]:
    """Task labels, points (N, T, 2) fitted to STEPS, masks (N, T)."""
    fitted = [fit_trajectory(s.trajectory.points, STEPS) for s in samples]
    return ([s.task for s in samples], np.stack([p for p, _ in fitted]),
            np.stack([m for _, m in fitted]))


def run(n: int, seed: int) -> dict:
    t = TrainConfig()
    cfg = DatasetConfig(participants=t.participants, fractions=(  # the table's v1 dataset
        1 - t.val_fraction - t.test_fraction, t.val_fraction, t.test_fraction), version=1)
    t0 = time.perf_counter()
    data = KitchenDataset.build(n, seed, config=cfg)
    build_s = time.perf_counter() - t0
    train_tasks, train_pts, _ = _arrays(data.split("train"))
    test_tasks, test_pts, test_mask = _arrays(data.split("test"))
    rel = train_pts - train_pts[:, :1]  # (N, T, 2) displacements from the start
    groups: dict[tuple[str, int], list[int]] = defaultdict(list)
    by_task: dict[str, list[int]] = defaultdict(list)
    for i, (task, pts) in enumerate(zip(train_tasks, train_pts, strict=True)):
        groups[(task, _cluster(pts[0]))].append(i)
        by_task[task].append(i)
    fade = np.linspace(1.0, 0.0, STEPS)[:, None]  # (T, 1): 1 at the start, 0 at the end
    preds: dict[str, list[np.ndarray]] = defaultdict(list)
    end_gap = []
    for task, pts in zip(test_tasks, test_pts, strict=True):
        start = pts[0]
        same = groups.get((task, _cluster(start))) or by_task[task]
        preds["task mean"].append(start + rel[same].mean(axis=0))
        mean_abs = train_pts[same].mean(axis=0)  # (T, 2)
        preds["task mean, end kept"].append(mean_abs + fade * (start - mean_abs[0]))
        ids = np.asarray(by_task[task])
        nearest = ids[np.argmin(np.linalg.norm(train_pts[ids, 0] - start, axis=1))]
        preds["nearest"].append(start + rel[nearest])
        end = train_pts[ids, -1].mean(axis=0)
        preds["straight line"].append(start + (1 - fade) * (end - start))
        end_gap.append(np.linalg.norm(train_pts[ids, -1] - pts[-1], axis=1).min())
    gap = np.asarray(end_gap)
    rows = {name: np.stack(p) for name, p in preds.items()}
    scores = {name: {"ade": ade(p, test_pts, test_mask), "fde": fde(p, test_pts, test_mask)}
              for name, p in rows.items()}
    sizes = {s: len(data.split(s)) for s in ("train", "val", "test")}
    print(f"kitchen dataset: {n} samples, seed {seed}, split {sizes} (built in {build_s:.0f} s); "
          f"one layout for every episode")
    print(f"{'baseline (test split)':<24} {'ADE':>8} {'FDE':>8}")
    for name, sc in scores.items():
        print(f"{name:<24} {sc['ade']:8.4f} {sc['fde']:8.4f}")
    print(f"test endpoints within 0.01 of a training endpoint of the same task: "
          f"{(gap <= 0.01).mean():.1%}; within 0.02: {(gap <= 0.02).mean():.1%}; "
          f"median gap {np.median(gap):.4f}, max {gap.max():.4f}")
    return {"benchmark": "recall", "n": n, "seed": seed, "splits": sizes,
            "baselines": scores, "endpoint_gap_median": float(np.median(gap)),
            "endpoint_gap_max": float(gap.max()),
            "endpoints_within_0.01": float((gap <= 0.01).mean()),
            "endpoints_within_0.02": float((gap <= 0.02).mean())}


if __name__ == "__main__":
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--n", type=int, default=TrainConfig().n_samples)
    p.add_argument("--seed", type=int, default=TrainConfig().data_seed)
    a = p.parse_args()
    print(json.dumps(run(a.n, a.seed)))
