"""Torch ``Dataset`` over :class:`Sample` and the ``collate`` that gives the model batch dict.

Every batch is exactly::

    speech (B, E) float, has_speech (B,) bool,
    gesture (B, 30, 18, 3) float, gesture_mask (B, 30) bool (True = real frame), has_gesture (B,),
    traj (B, 50, 2) scaled relative displacements, traj_mask (B, 50) bool, start (B, 2),
    traj_abs (B, 50, 2) absolute normalized coordinates (ground truth for ADE/FDE),
    ltl_ids (B, L) long (<sos> ... <eos> <pad>...), task_id (B,) long, action_id, object_id (B,),
    scene (B, 3, 64, 64) float in [0, 1], has_scene (B,) bool, observed (B,) long,
    ground (B, 8, 5) float, ground_slot (B, 8) long, ground_mask (B, 8) bool

``ground*`` are the formula's propositions' regions in the sample's own layout (its
``workspace``, else the embedded kitchen) relative to the trajectory's start
(:func:`~ltlkit.neural.data.grounding.grounding_features`, the same function the trained
sampler calls on the user's workspace).

``traj`` and ``traj_abs`` hold all 50 steps; a model observes the history ``traj[:, :H]`` /
``traj_abs[:, :H]`` with ``H = observed`` (per sample, default 10) and predicts the rest.
Missing modalities are zeros with their ``has_*`` flag (or mask) False. Preprocessing
(:mod:`.preprocess`) happens once, when the dataset is made; the :class:`TrajectoryScaler` is
fitted on the dataset's own trajectories unless one is given (give the training set's scaler
to validation and test sets).
"""
from __future__ import annotations

import functools
from collections.abc import Sequence
from typing import Any

import numpy as np
import torch
from torch.utils.data import DataLoader, Dataset

from ltlkit.errors import DataError
from ltlkit.neural.data.grounding import grounding_features
from ltlkit.neural.data.preprocess import (
    GESTURE_FRAMES,
    TRAJ_STEPS,
    TrajectoryScaler,
    displacements,
    fit_trajectory,
    preprocess_gesture,
)
from ltlkit.neural.data.sample import N_JOINTS, Sample
from ltlkit.neural.data.tasks import ACTIONS, KITCHEN_APS, OBJECTS, TASK_LABELS

__all__ = ["BATCH_KEYS", "SCENE_SIZE", "SampleDataset", "collate", "make_loader", "scene_pixels"]

BATCH_KEYS = ("speech", "has_speech", "gesture", "gesture_mask", "has_gesture", "traj",
              "traj_mask", "start", "traj_abs", "ltl_ids", "task_id", "action_id", "object_id",
              "scene", "has_scene", "observed", "index", "ground", "ground_slot", "ground_mask")
SCENE_SIZE = 64  # scene images are (3, 64, 64) in a batch


def _default_tokenizer() -> Any:
    from ltlkit.grammar.tokenizer import LTLTokenizer

    return LTLTokenizer(KITCHEN_APS)


class SampleDataset(Dataset):
    """Preprocessed samples as tensors; use ``DataLoader(ds, collate_fn=ds.collate)``.

    ``tokenizer`` defaults to ``LTLTokenizer(KITCHEN_APS)``; ``speech_dim`` is taken from the
    samples' embeddings (or given, for samples without speech).
    """

    def __init__(self, samples: Sequence[Sample], *, tokenizer: Any = None,
                 scaler: TrajectoryScaler | None = None, speech_dim: int | None = None,
                 frames: int = GESTURE_FRAMES, steps: int = TRAJ_STEPS) -> None:
        if not samples:
            raise DataError("SampleDataset needs at least one sample")
        self.samples = list(samples)
        self.tokenizer = tokenizer if tokenizer is not None else _default_tokenizer()
        dims = {s.speech.shape[0] for s in self.samples if s.speech is not None}
        if len(dims) > 1 or (speech_dim is not None and dims and dims != {speech_dim}):
            raise DataError(f"speech embeddings of different sizes: {sorted(dims)} "
                            f"(speech_dim={speech_dim})")
        self.speech_dim = speech_dim if speech_dim is not None else (dims.pop() if dims else 384)
        self.frames, self.steps = frames, steps
        trajs = [self._traj(s) for s in self.samples]  # (abs (T, 2), mask (T,)) or None
        real = [t for t in trajs if t is not None]
        if scaler is None:
            if not real:
                raise DataError("no trajectories to fit a TrajectoryScaler on; pass scaler=")
            scaler = TrajectoryScaler.fit(np.stack([displacements(a) for a, _ in real]),
                                          np.stack([m for _, m in real]))
        self.scaler = scaler
        self.items = [self._item(s, t) for s, t in zip(self.samples, trajs, strict=True)]
        for i, item in enumerate(self.items):  # which sample a batch row is (spec losses)
            item["index"] = torch.tensor(i, dtype=torch.long)
        self.collate = functools.partial(collate, pad_id=int(self.tokenizer.pad_id))

    def __len__(self) -> int:
        return len(self.items)

    def __getitem__(self, i: int) -> dict[str, torch.Tensor]:
        return self.items[i]

    def _traj(self, s: Sample) -> tuple[np.ndarray, np.ndarray] | None:
        if s.trajectory is None:
            return None
        pts = np.asarray(s.trajectory.points, dtype=np.float64)[:, :2]
        return fit_trajectory(pts, self.steps)

    def _item(self, s: Sample, traj: tuple[np.ndarray, np.ndarray] | None
              ) -> dict[str, torch.Tensor]:
        speech = (np.zeros(self.speech_dim, np.float32) if s.speech is None
                  else s.speech.astype(np.float32))
        if s.gesture is None:
            gesture = np.zeros((self.frames, N_JOINTS, 3), np.float32)
            gmask = np.zeros(self.frames, dtype=bool)
        else:
            gesture, gmask = preprocess_gesture(s.gesture, frames=self.frames)
        if traj is None:
            abs_pts = np.zeros((self.steps, 2))
            tmask = np.zeros(self.steps, dtype=bool)
            scaled = np.zeros((self.steps, 2), np.float32)
        else:
            abs_pts, tmask = traj
            scaled = self.scaler.transform(displacements(abs_pts)) * tmask[:, None]
        ids = self.tokenizer.encode(s.formula)
        # kept as uint8 (3, 64, 64) per item; collate scales the batch to [0, 1]
        scene = (np.zeros((3, SCENE_SIZE, SCENE_SIZE), np.uint8) if s.scene is None
                 else scene_pixels(s.scene))
        feats, slots, gmask_ = grounding_features(s.formula, self._layout(s), abs_pts[0])
        return {
            "speech": torch.from_numpy(speech), "has_speech": torch.tensor(s.speech is not None),
            "gesture": torch.from_numpy(np.ascontiguousarray(gesture, dtype=np.float32)),
            "gesture_mask": torch.from_numpy(gmask),
            "has_gesture": torch.tensor(s.gesture is not None),
            "traj": torch.from_numpy(np.asarray(scaled, dtype=np.float32)),
            "traj_mask": torch.from_numpy(tmask),
            "start": torch.from_numpy(abs_pts[0].astype(np.float32)),
            "traj_abs": torch.from_numpy(abs_pts.astype(np.float32)),
            "ltl_ids": torch.tensor(list(ids), dtype=torch.long),
            "task_id": torch.tensor(TASK_LABELS.index(s.task), dtype=torch.long),
            "action_id": torch.tensor(ACTIONS.index(s.action), dtype=torch.long),
            "object_id": torch.tensor(OBJECTS.index(s.object), dtype=torch.long),
            "scene": torch.from_numpy(scene), "has_scene": torch.tensor(s.scene is not None),
            "observed": torch.tensor(min(s.observed, self.steps - 1), dtype=torch.long),
            "ground": torch.from_numpy(feats), "ground_slot": torch.from_numpy(slots),
            "ground_mask": torch.from_numpy(gmask_),
        }

    @staticmethod
    def _layout(s: Sample) -> Any:
        """The sample's workspace, or the embedded kitchen (itself cached) for one without."""
        from ltlkit.workspace import Workspace

        return s.workspace if s.workspace is not None else Workspace.kitchen()


def scene_pixels(scene: np.ndarray) -> np.ndarray:
    """A ``(S, S, 3)`` uint8 image as ``(3, 64, 64)`` uint8 (nearest-pixel resize when S is
    not 64); ``collate`` turns a batch of them into floats in [0, 1]."""
    img = np.asarray(scene)
    if img.ndim != 3 or img.shape[2] != 3:
        raise DataError(f"scene must be (S, S, 3), got {img.shape}")
    if img.shape[:2] != (SCENE_SIZE, SCENE_SIZE):
        rows = np.arange(SCENE_SIZE) * img.shape[0] // SCENE_SIZE
        cols = np.arange(SCENE_SIZE) * img.shape[1] // SCENE_SIZE
        img = img[rows][:, cols]
    return np.ascontiguousarray(img.transpose(2, 0, 1), dtype=np.uint8)


def collate(items: Sequence[dict[str, torch.Tensor]], *, pad_id: int = 0
            ) -> dict[str, torch.Tensor]:
    """Stack items into the batch dict; ``ltl_ids`` right-padded with ``pad_id`` to (B, L)."""
    if not items:
        raise DataError("collate: empty batch")
    batch = {k: torch.stack([it[k] for it in items]) for k in BATCH_KEYS if k != "ltl_ids"}
    batch["scene"] = batch["scene"].float() / 255.0  # (B, 3, 64, 64) in [0, 1]
    length = max(len(it["ltl_ids"]) for it in items)
    ids = torch.full((len(items), length), pad_id, dtype=torch.long)  # (B, L)
    for i, it in enumerate(items):
        ids[i, :len(it["ltl_ids"])] = it["ltl_ids"]
    batch["ltl_ids"] = ids
    return {k: batch[k] for k in BATCH_KEYS}


def make_loader(dataset: SampleDataset, *, batch_size: int = 32, shuffle: bool = False,
                seed: int = 0) -> DataLoader:
    """A DataLoader with the dataset's collate (shuffling reproducible from ``seed``)."""
    gen = torch.Generator().manual_seed(seed)
    return DataLoader(dataset, batch_size=batch_size, shuffle=shuffle, generator=gen,
                      collate_fn=dataset.collate)
