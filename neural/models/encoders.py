"""Modality encoders: each maps one input of the batch dict into the shared latent size ``d``.

- speech: a frozen sentence embedding (B, E) → linear → (B, d)
- gesture: keypoint frames (B, F, J, C) → linear per frame → transformer temporal encoder with a
  key-padding mask over padded frames → masked mean → (B, d)
- scene: a top-down image (B, 3, S, S) in [0, 1] → small CNN trained from scratch (no
  pretrained weights can be had offline), with coordinate channels so that *where* things are
  survives the convolutions → (B, d)
- trajectory history: the last H observed relative displacements (B, H, 2) with their mask and
  the start point → MLP → (B, d)
- LTL tokens: learned embeddings + learned positions (+ optional transformer) → masked mean

A missing modality is not zero-filled silently: every encoder's output goes to the fusion
together with a ``present`` flag, and the fusion masks absent tokens out of attention and pooling.
"""
from __future__ import annotations

from typing import TypeVar

import torch
from torch import Tensor, nn

from ltlkit.errors import DataError

__all__ = [
    "GestureEncoder",
    "HistoryEncoder",
    "LTLEncoder",
    "SceneEncoder",
    "SpeechEncoder",
    "causal_mask",
    "encoder_stack",
    "history_window",
    "masked_mean",
    "no_attention_dropout",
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
    """Pre-norm transformer encoder of ``n_layers`` layers (batch first); ``dropout`` on the
    residual and feed-forward branches (see :func:`no_attention_dropout`)."""
    layer = nn.TransformerEncoderLayer(d_model, n_heads, ffn_mult * d_model, dropout,
                                       activation="gelu", batch_first=True, norm_first=True)
    return no_attention_dropout(nn.TransformerEncoder(layer, n_layers,
                                                      norm=nn.LayerNorm(d_model),
                                                      enable_nested_tensor=False))


_Stack = TypeVar("_Stack", bound=nn.Module)


def no_attention_dropout(stack: _Stack) -> _Stack:
    """``stack`` with dropout off on its attention weights (kept on the residual branches).

    Dropping attention weights draws a Bernoulli mask per weight: about a quarter of the CPU
    time of a generator training step, and it forces the slow attention kernel.
    """
    for module in stack.modules():
        if isinstance(module, nn.MultiheadAttention):
            module.dropout = 0.0
    return stack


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


class SceneEncoder(nn.Module):
    """Top-down scene image (B, 3, S, S) in [0, 1] → (B, d), a CNN trained from scratch.

    Two coordinate channels (x, y in [0, 1]) are appended to the image (CoordConv) and four
    stride-2 convolutions halve the resolution each. Two readouts keep *where* things are:
    ``keypoints`` spatial soft-argmaxes at 1/4 resolution (the expected x, y of learned
    feature maps, as in deep spatial autoencoders) and a 4×4 average-pooled grid of the last
    features (any S works); one linear layer maps both to ``d``.
    """

    def __init__(self, d_model: int, channels: int = 16, in_channels: int = 3,
                 keypoints: int = 8) -> None:
        super().__init__()
        c = channels
        self.early = nn.Sequential(nn.Conv2d(in_channels + 2, c, 5, stride=2, padding=2),
                                   nn.GELU(), nn.Conv2d(c, 2 * c, 3, stride=2, padding=1),
                                   nn.GELU())
        self.maps = nn.Conv2d(2 * c, keypoints, 1)  # one attention map per keypoint
        self.late = nn.Sequential(nn.Conv2d(2 * c, 2 * c, 3, stride=2, padding=1), nn.GELU(),
                                  nn.Conv2d(2 * c, 2 * c, 3, stride=2, padding=1), nn.GELU(),
                                  nn.AdaptiveAvgPool2d(4))
        self.proj = nn.Linear(2 * c * 16 + 2 * keypoints, d_model)
        self.norm = nn.LayerNorm(d_model)

    @staticmethod
    def _grid(b: int, h: int, w: int, like: Tensor) -> Tensor:
        ys = torch.linspace(0, 1, h, device=like.device, dtype=like.dtype)
        xs = torch.linspace(0, 1, w, device=like.device, dtype=like.dtype)
        return torch.stack(torch.meshgrid(xs, ys, indexing="xy")).expand(b, 2, h, w)

    def forward(self, scene: Tensor) -> Tensor:
        b, _, h, w = scene.shape
        x = self.early(torch.cat([scene, self._grid(b, h, w, scene)], 1))  # (B, 2c, S/4, S/4)
        att = self.maps(x).flatten(2).softmax(-1)  # (B, K, S/4 · S/4)
        grid = self._grid(b, x.shape[2], x.shape[3], x).flatten(2)  # (B, 2, S/4 · S/4)
        keys = torch.einsum("bkn,bcn->bkc", att, grid).flatten(1)  # (B, 2K): expected x, y
        pooled = self.late(x).flatten(1)  # (B, 2c · 16)
        return self.norm(self.proj(torch.cat([pooled, keys], 1)))  # (B, d)


def history_window(traj: Tensor | None, observed: Tensor, steps: int
                   ) -> tuple[Tensor, Tensor]:
    """The last ``steps`` observed displacements, right-aligned: (B, steps, dim) and a mask.

    ``traj`` (B, T, dim) scaled displacements (None: nothing observed but the start);
    ``observed`` (B,) the H of each row: steps ``1 .. H - 1`` are observed displacements (step 0
    is the start, no motion). Window slot ``k`` holds step ``H - steps + k``; slots before step 1
    are masked (False) and zero.
    """
    b, dev = observed.shape[0], observed.device
    if traj is None:
        return (torch.zeros(b, steps, 2, device=dev),
                torch.zeros(b, steps, dtype=torch.bool, device=dev))
    idx = observed[:, None] - steps + torch.arange(steps, device=traj.device)  # (B, steps)
    valid = idx >= 1  # (B, steps)
    gathered = traj.gather(1, idx.clamp_min(0)[..., None].expand(-1, -1, traj.shape[-1]))
    return gathered * valid[..., None].to(traj.dtype), valid  # (B, steps, dim), (B, steps)


class HistoryEncoder(nn.Module):
    """Observed trajectory history → (B, d): the last ``steps`` relative displacements with
    their mask (B, steps, dim), (B, steps) and the start point (B, dim), through a 2-layer MLP.

    The mask is an input channel: a short history (few observed steps) is told apart from a
    history of standing still.
    """

    def __init__(self, d_model: int, steps: int, dim: int = 2) -> None:
        super().__init__()
        self.steps = steps
        self.mlp = nn.Sequential(nn.Linear(steps * (dim + 1) + dim, d_model), nn.GELU(),
                                 nn.Linear(d_model, d_model))
        self.norm = nn.LayerNorm(d_model)

    def forward(self, disp: Tensor, valid: Tensor, start: Tensor) -> Tensor:
        if disp.shape[1] != self.steps:
            raise DataError(f"history encoder expects {self.steps} steps, got {disp.shape[1]}")
        mask = valid.to(disp.dtype).unsqueeze(-1)  # (B, steps, 1)
        x = torch.cat([(disp * mask).flatten(1), mask.flatten(1), start], dim=-1)
        return self.norm(self.mlp(x))  # (B, d)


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
