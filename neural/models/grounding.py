"""Grounded proposition tokens: the formula's regions in the sample's layout, as fusion tokens.

:class:`GroundingEncoder` embeds each row of the batch's ``ground`` features (centroid minus
start, half-extents, polarity; :func:`~ltlkit.neural.data.grounding.grounding_features`) with a
small MLP and adds its proposition slot's embedding: one token (B, G, d) per region, present
where ``ground_mask`` is True. The generator and the staged decoder append them to their fusion
tokens (``TrajectoryConfig.grounding``), so the fused states (which the trajectory decoder
cross-attends to) say where the goals and the avoided regions are in this layout, not only
their names. :meth:`GroundingEncoder.regions` gives a pointer head
(``TrajectoryConfig.pointer``) the regions' centroids with their tokens' fused states.
"""
from __future__ import annotations

import torch
from torch import Tensor, nn

from ltlkit.neural.data.grounding import GROUND_FEATURES, GROUND_SLOTS, GROUND_TOKENS

__all__ = ["GroundingEncoder"]


class GroundingEncoder(nn.Module):
    """``ground`` (B, G, 5), ``ground_slot`` (B, G), ``ground_mask`` (B, G) → (tokens
    (B, G, d), present (B, G)); a batch without ``ground`` has no grounding (all absent)."""

    tokens = GROUND_TOKENS

    def __init__(self, d_model: int) -> None:
        super().__init__()
        self.d_model = d_model
        self.mlp = nn.Sequential(nn.Linear(GROUND_FEATURES, d_model), nn.GELU(),
                                 nn.Linear(d_model, d_model))
        self.slot = nn.Embedding(GROUND_SLOTS, d_model)

    def forward(self, batch: dict[str, Tensor]) -> tuple[Tensor, Tensor]:
        start = batch["start"]
        b = start.shape[0]
        if "ground" not in batch:
            return (start.new_zeros(b, self.tokens, self.d_model),
                    torch.zeros(b, self.tokens, dtype=torch.bool, device=start.device))
        feats = batch["ground"].to(start)  # (B, G, 5)
        slots = batch["ground_slot"].long().clamp(0, GROUND_SLOTS - 1)  # (B, G)
        present = batch["ground_mask"].bool()  # (B, G)
        return self.mlp(feats) + self.slot(slots), present

    def append(self, batch: dict[str, Tensor], tokens: Tensor, present: Tensor
               ) -> tuple[Tensor, Tensor]:
        """``tokens (B, m, d)``, ``present (B, m)`` with this batch's region tokens after them:
        (B, m + G, d), (B, m + G)."""
        ground, ground_present = self(batch)
        return torch.cat([tokens, ground], 1), torch.cat([present, ground_present], 1)

    def regions(self, batch: dict[str, Tensor], states: Tensor, keep: Tensor, first: int
                ) -> tuple[Tensor, Tensor, Tensor]:
        """What the decoder's pointer attends over: (centroids (B, G, 2) in workspace units,
        the region tokens' fused states (B, G, d), present (B, G)), the tokens being
        ``states[:, first:first + G]`` (``keep`` (B, M) True = a state attention saw)."""
        start = batch["start"]
        g = slice(first, first + self.tokens)
        if "ground" not in batch:
            centroids = start.new_zeros(start.shape[0], self.tokens, start.shape[-1])
        else:
            centroids = start.unsqueeze(1) + batch["ground"].to(start)[..., :start.shape[-1]]
        return centroids, states[:, g], keep[:, g]
