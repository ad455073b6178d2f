"""A synthetic model batch with the shapes and dtypes of ``loaders.collate`` (shared by
test_models.py and test_fusion.py; not a test module)."""
from __future__ import annotations

import torch

V, PAD = 12, 0  # vocabulary size and padding id of the synthetic LTL tokens


def make_batch(b: int = 6, seed: int = 0, *, scene: bool = False,
               observed: list[int] | None = None) -> dict:
    """A batch with the shapes and dtypes of ltlkit.neural.data.loaders.collate (optionally
    with the scene-episode keys: scene, has_scene, observed)."""
    g = torch.Generator().manual_seed(seed)
    frames = torch.randint(1, 31, (b, 1), generator=g)
    ids = torch.randint(3, V, (b, 10), generator=g)
    ids[:, 0], ids[:, -3:] = 1, PAD
    ids[:, -4] = 2
    batch = {
        "speech": torch.randn(b, 384, generator=g), "has_speech": torch.ones(b, dtype=torch.bool),
        "gesture": torch.randn(b, 30, 18, 3, generator=g),
        "gesture_mask": torch.arange(30)[None] < frames,
        "has_gesture": torch.tensor([True, False] * (b // 2)),
        "traj": 0.1 * torch.randn(b, 50, 2, generator=g),
        "traj_mask": torch.ones(b, 50, dtype=torch.bool),
        "start": torch.rand(b, 2, generator=g), "traj_abs": torch.rand(b, 50, 2, generator=g),
        "ltl_ids": ids, "task_id": torch.randint(0, 28, (b,), generator=g),
        "action_id": torch.randint(0, 4, (b,), generator=g),
        "object_id": torch.randint(0, 5, (b,), generator=g),
    }
    if scene:
        batch["scene"] = torch.rand(b, 3, 64, 64, generator=g)
        batch["has_scene"] = torch.ones(b, dtype=torch.bool)
    if observed is not None:
        batch["observed"] = torch.tensor(observed)
    return batch
