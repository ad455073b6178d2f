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

__all__ = ["GroundingEncoder", "reach_loss"]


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


def reach_loss(points: Tensor, batch: dict[str, Tensor], scale: Tensor,
               margin: float = 0.01) -> Tensor:
    """``L_reach`` (scalar): how far rollouts ``points`` (B, T, 2, workspace units) stay from
    their formula's goals, in order, how deep they enter its avoided regions and how far they
    leave the normalized workspace [0, 1]^2 (every layout's bounds).

    The regions are the batch's grounded rows (``ground``: centroid - start, half-extents,
    polarity; ``ground_slot``, ``ground_mask``): a row with equal half-extents as the disc of
    that radius (a disc's box; inside a square box too), any other as its box (a polygon's
    bounding box). The goals are the un-negated propositions (polarity +1) in slot order,
    which is first-occurrence order: the kitchen templates' ``F(g1 & F(g2 & ...))`` chain.
    Per row: ``Σ_k min_{t >= t_{k-1}} dist²(x_t, goal_k)``, ``t_{k-1}`` the (detached) step
    of the previous goal's closest approach and ``dist`` the distance to the nearest region of
    the goal shrunk by ``margin`` (so a point just inside the border still pulls inwards);
    plus ``Σ_a max_t depth²(x_t, a)`` for each avoided (polarity -1) region, ``depth`` how far
    inside it the point is, and ``max_t`` of the squared distance outside the workspace.
    Distances are taken in scaled units (``scale`` (2,) per axis, the decoder's
    ``position_scale``), so the loss weighs like the position MSE. A batch without ``ground``
    gives 0 for the regions.
    """
    out = ((points - points.clamp(0.0, 1.0)) * scale).pow(2).sum(-1).amax(1)  # (B,)
    if "ground" not in batch:
        return out.mean()
    b, t = points.shape[:2]
    ground = batch["ground"].to(points)  # (B, G, 5)
    present = batch["ground_mask"].bool()  # (B, G)
    slot = batch["ground_slot"].long()  # (B, G)
    centre = batch["start"].to(points)[:, None] + ground[..., :2]  # (B, G, 2)
    half, pol = ground[..., 2:4], ground[..., 4]  # (B, G, 2), (B, G)
    disc = (half[..., 0] - half[..., 1]).abs() < 1e-6  # (B, G)
    rel = (points[:, :, None] - centre[:, None]) * scale  # (B, T, G, 2) scaled units
    half_s = half * scale  # (B, G, 2)
    m_s = margin * scale.mean()
    radius = torch.sqrt(rel.pow(2).sum(-1) + 1e-12)  # (B, T, G)
    box_gap = (rel.abs() - (half_s - m_s).clamp_min(0.0)[:, None]).clamp_min(0.0)
    dist2 = torch.where(disc[:, None], (radius - (half_s[..., 0] - m_s).clamp_min(0.0)[:, None]
                                        ).clamp_min(0.0).pow(2),
                        box_gap.pow(2).sum(-1))  # (B, T, G): squared distance, shrunk region
    depth = torch.where(disc[:, None], half_s[..., 0][:, None] - radius,
                        (half_s[:, None] - rel.abs()).amin(-1)).clamp_min(0.0)  # (B, T, G)
    steps = torch.arange(t, device=points.device)[None]  # (1, T)
    after = torch.zeros(b, dtype=torch.long, device=points.device)  # (B,) t_{k-1}
    for s in range(GROUND_SLOTS):
        goal = present & (slot == s) & (pol > 0)  # (B, G): this slot's regions, if a goal
        is_goal = goal.any(-1)  # (B,)
        if not bool(is_goal.any()):
            continue
        d2 = dist2.masked_fill(~goal[:, None], float("inf")).amin(-1)  # (B, T)
        d2 = d2.masked_fill(steps < after[:, None], float("inf"))
        best, when = d2.min(1)  # (B,)
        out = out + torch.where(is_goal, best, torch.zeros_like(best))
        after = torch.where(is_goal, when, after).detach()
    avoid = present & (pol < 0)  # (B, G)
    deepest = depth.masked_fill(~avoid[:, None], 0.0).amax(1)  # (B, G)
    return (out + deepest.pow(2).sum(-1)).mean()
