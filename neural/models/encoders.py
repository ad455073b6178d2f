"""Modality encoders: each maps one input of the batch dict into the shared latent size ``d``.

- speech: a frozen sentence embedding (B, E) → linear → (B, d)
- gesture: keypoint frames (B, F, J, C) → linear per frame → transformer temporal encoder with a
  key-padding mask over padded frames → masked mean → (B, d)
- trajectory history: the start point and optional relative displacements → linear → (B, d)
- LTL tokens: learned embeddings + learned positions (+ optional transformer) → masked mean

A missing modality is not zero-filled silently: every encoder's output goes to the fusion
together with a ``present`` flag, and the fusion masks absent tokens out of attention and pooling.
"""
from __future__ import annotations

import torch
from torch import Tensor, nn

from ltlkit.errors import DataError

__all__ = [
    "GestureEncoder",
    "HistoryEncoder",
    "LTLEncoder",
    "SpeechEncoder",
    "causal_mask",
    "drop_rows",
    "encoder_stack",
    "masked_mean",
]


def masked_mean(x: Tensor, keep: Tensor) -> Tensor:
    """Mean of ``x`` (B, N, d) over positions where ``keep`` (B, N) is True → (B, d).

    Rows with nothing kept give zeros (callers mark such rows absent).
    """
    w = keep.to(x.dtype).unsqueeze(-1)  # (B, N, 1)
    return (x * w).sum(1) / w.sum(1).clamp_min(1.0)  # (B, d)


def causal_mask(t: int, device: torch.device | None = None) -> Tensor:
    """(t, t) bool mask, True above the diagonal = a position may not attend to the future."""
    return torch.triu(torch.ones(t, t, dtype=torch.bool, device=device), diagonal=1)


def encoder_stack(d_model: int, n_heads: int, n_layers: int, ffn_mult: int,
                  dropout: float) -> nn.TransformerEncoder:
    """Pre-norm transformer encoder of ``n_layers`` layers (batch first)."""
    layer = nn.TransformerEncoderLayer(d_model, n_heads, ffn_mult * d_model, dropout,
                                       activation="gelu", batch_first=True, norm_first=True)
    return nn.TransformerEncoder(layer, n_layers, norm=nn.LayerNorm(d_model),
                                 enable_nested_tensor=False)


def drop_rows(present: Tensor, p: float, training: bool) -> Tensor:
    """Training-time masking of a modality: each row's flag is cleared with chance ``p``."""
    if not training or p <= 0:
        return present
    return present & (torch.rand(present.shape, device=present.device) >= p)


def _safe_padding(keep: Tensor) -> Tensor:
    """Key-padding mask (True = ignore) that leaves position 0 visible in all-empty rows.

    Attention over only masked keys gives NaN; such rows are flagged absent by the caller.
    """
    pad = ~keep  # (B, N)
    empty = pad.all(1)  # (B,)
    if bool(empty.any()):
        pad = pad.clone()
        pad[empty, 0] = False
    return pad


class SpeechEncoder(nn.Module):
    """Frozen sentence embedding (B, E) → (B, d): one linear layer and a layer norm."""

    def __init__(self, speech_dim: int, d_model: int) -> None:
        super().__init__()
        self.proj = nn.Linear(speech_dim, d_model)
        self.norm = nn.LayerNorm(d_model)

    def forward(self, speech: Tensor) -> Tensor:
        return self.norm(self.proj(speech))  # (B, d)


class GestureEncoder(nn.Module):
    """Keypoint frames (B, F, J, C) with a frame mask (B, F) → (B, d).

    Each frame is flattened and projected, learned frame positions are added, a transformer
    encoder attends over real frames only (key-padding mask) and a masked mean pools them.
    """

    def __init__(self, frames: int, joints: int, channels: int, d_model: int, n_heads: int,
                 n_layers: int, ffn_mult: int, dropout: float) -> None:
        super().__init__()
        self.frames = frames
        self.proj = nn.Linear(joints * channels, d_model)
        self.pos = nn.Parameter(torch.zeros(frames, d_model))
        nn.init.normal_(self.pos, std=0.02)
        self.encoder = encoder_stack(d_model, n_heads, n_layers, ffn_mult, dropout)

    def forward(self, gesture: Tensor, frame_mask: Tensor) -> Tensor:
        b, f = gesture.shape[:2]
        if f > self.frames:
            raise DataError(f"gesture has {f} frames; the encoder was built for {self.frames}")
        x = self.proj(gesture.reshape(b, f, -1)) + self.pos[:f]  # (B, F, d)
        x = self.encoder(x, src_key_padding_mask=_safe_padding(frame_mask))  # (B, F, d)
        return masked_mean(x, frame_mask)  # (B, d)


class HistoryEncoder(nn.Module):
    """Trajectory history → (B, d): the start point (B, 2) and, if ``steps`` > 0, the last
    ``steps`` relative displacements (B, steps, 2), flattened through one linear layer."""

    def __init__(self, d_model: int, dim: int = 2, steps: int = 0) -> None:
        super().__init__()
        self.steps = steps
        self.proj = nn.Linear(dim * (1 + steps), d_model)
        self.norm = nn.LayerNorm(d_model)

    def forward(self, start: Tensor, history: Tensor | None = None) -> Tensor:
        parts = [start]  # (B, dim)
        if self.steps:
            if history is None or history.shape[1] != self.steps:
                raise DataError(f"history encoder expects {self.steps} displacement steps")
            parts.append(history.flatten(1))  # (B, steps * dim)
        return self.norm(self.proj(torch.cat(parts, dim=-1)))  # (B, d)


class LTLEncoder(nn.Module):
    """LTL token ids (B, L) → token states (B, L, d) and a pooled vector (B, d).

    Learned token and position embeddings, then ``n_layers`` transformer layers (0 = embeddings
    only), pooled by a masked mean over non-padding tokens.
    """

    def __init__(self, vocab_size: int, pad_id: int, max_len: int, d_model: int, n_heads: int,
                 n_layers: int, ffn_mult: int, dropout: float) -> None:
        super().__init__()
        self.pad_id = pad_id
        self.max_len = max_len
        self.tok = nn.Embedding(vocab_size, d_model, padding_idx=pad_id)
        self.pos = nn.Embedding(max_len, d_model)
        self.encoder = (encoder_stack(d_model, n_heads, n_layers, ffn_mult, dropout)
                        if n_layers else None)

    def forward(self, ids: Tensor) -> tuple[Tensor, Tensor, Tensor]:
        """Returns (states (B, L, d), pooled (B, d), keep (B, L) bool = real tokens)."""
        ids = ids[:, : self.max_len]  # (B, L)
        keep = ids != self.pad_id  # (B, L)
        pos = torch.arange(ids.shape[1], device=ids.device)
        x = self.tok(ids) + self.pos(pos)  # (B, L, d)
        if self.encoder is not None:
            x = self.encoder(x, src_key_padding_mask=_safe_padding(keep))  # (B, L, d)
        return x, masked_mean(x, keep), keep
