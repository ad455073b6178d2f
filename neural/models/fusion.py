"""Fusion transformer: modality tokens (B, M, d) with a presence mask → one embedding (B, d).

The paper's fusion is a 2-layer transformer encoder with layer norm and dropout, mean pooled.
Here absent modalities are masked (attention key padding and pooling), a learned type embedding
tells the layers which modality each token is, and a learned ``[fuse]`` token that is always
present keeps rows with every modality missing well defined. During training
``modality_dropout`` hides present modalities at random (never the last one left), so the model
learns to cope with missing inputs.
"""
from __future__ import annotations

import torch
from torch import Tensor, nn

from ltlkit.errors import DataError
from ltlkit.neural.models.encoders import encoder_stack, masked_mean

__all__ = ["FusionTransformer"]


class FusionTransformer(nn.Module):
    """Masked transformer fusion over ``n_modalities`` tokens plus one always-present token."""

    def __init__(self, n_modalities: int, d_model: int, n_heads: int, n_layers: int = 2,
                 ffn_mult: int = 2, dropout: float = 0.1, modality_dropout: float = 0.0) -> None:
        super().__init__()
        self.n_modalities = n_modalities
        self.modality_dropout = modality_dropout
        self.type_emb = nn.Parameter(torch.zeros(n_modalities + 1, d_model))
        nn.init.normal_(self.type_emb, std=0.02)
        self.encoder = encoder_stack(d_model, n_heads, n_layers, ffn_mult, dropout)
        self.drop = nn.Dropout(dropout)

    def drop_modalities(self, present: Tensor) -> Tensor:
        """Training-time masking of present modalities, keeping at least one per row."""
        if not self.training or self.modality_dropout <= 0:
            return present
        drop = torch.rand(present.shape, device=present.device) < self.modality_dropout
        kept = present & ~drop  # (B, M)
        lost_all = present.any(1) & ~kept.any(1)  # (B,)
        return torch.where(lost_all.unsqueeze(1), present, kept)

    def forward(self, tokens: Tensor, present: Tensor) -> tuple[Tensor, Tensor, Tensor]:
        """Fuse ``tokens`` (B, M, d) where ``present`` (B, M) is True.

        Returns (pooled (B, d), states (B, M + 1, d), keep (B, M + 1) bool); the first state is
        the ``[fuse]`` token. Absent modalities never reach attention or the mean.
        """
        b, m, _ = tokens.shape
        if m != self.n_modalities:
            raise DataError(f"fusion built for {self.n_modalities} modalities, got {m}")
        present = self.drop_modalities(present.bool())  # (B, M)
        fuse = tokens.new_zeros(b, 1, tokens.shape[-1])  # (B, 1, d)
        x = torch.cat([fuse, tokens], dim=1) + self.type_emb  # (B, M + 1, d)
        keep = torch.cat([present.new_ones(b, 1), present], dim=1)  # (B, M + 1)
        x = self.encoder(self.drop(x), src_key_padding_mask=~keep)  # (B, M + 1, d)
        return masked_mean(x, keep), x, keep
