"""Staged LTL → trajectory decoder and the trajectory decoder core shared with the GAN.

The decoder emits ``horizon`` (50) relative displacements in the scaled space of the batch dict's
``traj``. Queries are learned step positions plus the pooled condition; masked (causal)
self-attention runs over the steps and cross-attention over the condition memory (fusion tokens
and, for the staged model, the LTL token states). With ``autoregressive=True`` each query also
gets the previous displacement: teacher forcing in training, step-by-step decoding at inference.

What the output head predicts (``parametrization``; the model's output is always displacements):

- ``"displacement"``: each step's scaled displacement directly (the paper's output);
- ``"offset"``: each step's position relative to the start (scaled units), differenced;
- ``"position"``: each step's absolute workspace position (scaled units), differenced against
  the start. Endpoints of the kitchen demonstrations depend on the task only, so this is the
  easiest target; positions are not the cumulative sum of 50 predictions, so per-step errors do
  not accumulate into the final displacement error.

In every case step 0 is "no motion" (``d[0] = 0``): pinned to the scaled zero displacement.

Loss (all in scaled units, masked by ``traj_mask``): ``recon`` = MSE of the positions (the
cumulative sum of displacements, what ADE measures), ``endpoint`` = MSE of the last real
position (what FDE measures), ``velocity`` = MSE of the displacements, ``accel`` = MSE of their
first differences (smoothness). Any per-dimension affine scaling of the displacements keeps these
proportional to the errors in workspace units.
"""
from __future__ import annotations

from typing import Literal

import torch
from torch import Tensor, nn

from ltlkit.errors import ConfigError
from ltlkit.neural.models.config import StagedConfig
from ltlkit.neural.models.encoders import (
    HistoryEncoder,
    LTLEncoder,
    SpeechEncoder,
    causal_mask,
    drop_rows,
)
from ltlkit.neural.models.fusion import FusionTransformer

__all__ = ["Parametrization", "StagedModel", "TrajectoryDecoder", "trajectory_loss"]

Parametrization = Literal["displacement", "offset", "position"]
# output gain of the head: scaled positions have a std of about 5 on the kitchen data, scaled
# displacements about 0.3, so a unit-scale head reaches either quickly
_GAIN = {"displacement": 1.0, "offset": 4.0, "position": 4.0}
_CENTRE = 0.5  # centre of the normalized workspace [0, 1]^d: absolute positions relative to it


class TrajectoryDecoder(nn.Module):
    """Causal transformer decoder over ``horizon`` steps of ``dim``-D displacements."""

    first_step: Tensor  # (dim,) buffer: the scaled displacement of step 0
    position_scale: Tensor  # (dim,) buffer: absolute positions -> the head's space

    def __init__(self, d_model: int, n_heads: int, n_layers: int, ffn_mult: int, dropout: float,
                 horizon: int, dim: int = 2, autoregressive: bool = False,
                 first_step: tuple[float, ...] | None = None,
                 position_scale: tuple[float, ...] | None = None,
                 parametrization: Parametrization = "displacement") -> None:
        super().__init__()
        if parametrization not in _GAIN:
            raise ConfigError(f"parametrization must be one of {sorted(_GAIN)}, "
                              f"got {parametrization!r}")
        self.horizon = horizon
        self.dim = dim
        self.autoregressive = autoregressive
        self.parametrization = parametrization
        # the scaled value of a zero displacement: step 0 is always "no motion" (d[0] = 0), so it
        # is pinned rather than predicted (zeros for models built without a scaler)
        self.register_buffer("first_step", torch.tensor(first_step or (0.0,) * dim,
                                                        dtype=torch.float32))
        # scaled units per workspace unit (scaler.transform(1) - transform(0)), per axis: maps
        # the start point into the scaled position space of "position"
        self.register_buffer("position_scale", torch.tensor(position_scale or (1.0,) * dim,
                                                            dtype=torch.float32))
        self.pos = nn.Parameter(torch.zeros(horizon, d_model))
        nn.init.normal_(self.pos, std=0.02)
        self.cond = nn.Linear(d_model, d_model)
        self.prev = nn.Linear(dim, d_model) if autoregressive else None
        layer = nn.TransformerDecoderLayer(d_model, n_heads, ffn_mult * d_model, dropout,
                                           activation="gelu", batch_first=True, norm_first=True)
        self.layers = nn.TransformerDecoder(layer, n_layers, norm=nn.LayerNorm(d_model))
        self.head = nn.Linear(d_model, dim)
        nn.init.zeros_(self.head.bias)
        nn.init.normal_(self.head.weight, std=0.01)

    def _origin(self, b: int, start: Tensor | None, like: Tensor) -> Tensor:
        """Position 0 in the head's space (B, dim): the start for "position", else 0."""
        if self.parametrization != "position":
            return like.new_zeros(b, self.dim)
        if start is None:
            raise ConfigError("the 'position' parametrization needs the start point")
        return (start - _CENTRE) * self.position_scale  # (B, dim)

    def _displacements(self, out: Tensor, origin: Tensor) -> Tensor:
        """Head outputs (B, t, dim) → scaled displacements (B, t, dim); step 0 pinned."""
        first = self.first_step.expand(out.shape[0], 1, self.dim)  # (B, 1, dim)
        if self.parametrization == "displacement":
            return torch.cat([first, out[:, 1:]], dim=1)
        pos = torch.cat([origin.unsqueeze(1), out[:, 1:]], dim=1)  # (B, t, dim), pos[0] = origin
        return torch.cat([first, first + pos.diff(dim=1)], dim=1)

    def _run(self, queries: Tensor, memory: Tensor, memory_pad: Tensor) -> Tensor:
        t = queries.shape[1]
        h = self.layers(queries, memory, tgt_mask=causal_mask(t, queries.device),
                        memory_key_padding_mask=memory_pad)  # (B, t, d)
        return self.head(h) * _GAIN[self.parametrization]  # (B, t, dim)

    def forward(self, pooled: Tensor, memory: Tensor, memory_pad: Tensor,
                targets: Tensor | None = None, start: Tensor | None = None) -> Tensor:
        """Displacements (B, T, dim) from the condition; ``targets`` (B, T, dim) = teacher forcing.

        ``memory`` (B, M, d); ``memory_pad`` (B, M) True = ignore (key-padding convention);
        ``start`` (B, dim) workspace start points (needed by the "position" parametrization).
        """
        b = pooled.shape[0]
        origin = self._origin(b, start, pooled)  # (B, dim)
        q = self.pos.unsqueeze(0) + self.cond(pooled).unsqueeze(1)  # (B, T, d)
        if not self.autoregressive:
            return self._displacements(self._run(q, memory, memory_pad), origin)
        assert self.prev is not None
        if targets is not None:  # teacher forcing: step t sees the true step t - 1
            shifted = torch.cat([targets.new_zeros(b, 1, self.dim), targets[:, :-1]], dim=1)
            return self._displacements(self._run(q + self.prev(shifted), memory, memory_pad),
                                       origin)
        out = pooled.new_zeros(b, 0, self.dim)  # (B, 0, dim) head outputs so far
        for t in range(self.horizon):
            disp = self._displacements(out, origin) if t else out  # (B, t, dim)
            shifted = torch.cat([pooled.new_zeros(b, 1, self.dim), disp], dim=1)  # (B, t + 1, dim)
            step = self._run(q[:, : t + 1] + self.prev(shifted), memory, memory_pad)[:, -1:]
            out = torch.cat([out, step], dim=1)  # (B, t + 1, dim)
        return self._displacements(out, origin)


def trajectory_loss(pred: Tensor, target: Tensor, mask: Tensor | None = None) -> dict[str, Tensor]:
    """``recon`` (positions), ``endpoint``, ``velocity`` (displacements) and ``accel`` MSE terms.

    ``pred``, ``target`` (B, T, d) scaled displacements; ``mask`` (B, T) True = real step
    (``endpoint`` is taken at each row's last real step).
    """
    if mask is None:
        mask = torch.ones(pred.shape[:2], dtype=torch.bool, device=pred.device)
    w = mask.to(pred.dtype)  # (B, T)
    pos_err = (pred.cumsum(1) - target.cumsum(1)).pow(2).mean(-1)  # (B, T)
    vel_err = (pred - target).pow(2).mean(-1)  # (B, T)
    acc_err = (pred.diff(dim=1) - target.diff(dim=1)).pow(2).mean(-1)  # (B, T - 1)
    w_acc = w[:, 1:] * w[:, :-1]  # (B, T - 1)
    t = mask.shape[1]
    last = t - 1 - mask.flip(1).to(torch.int64).argmax(1)  # (B,) last real step
    has = mask.any(1).to(pred.dtype)  # (B,)
    end_err = pos_err.gather(1, last.unsqueeze(1)).squeeze(1)  # (B,)
    return {
        "recon": (pos_err * w).sum() / w.sum().clamp_min(1.0),
        "endpoint": (end_err * has).sum() / has.sum().clamp_min(1.0),
        "velocity": (vel_err * w).sum() / w.sum().clamp_min(1.0),
        "accel": (acc_err * w_acc).sum() / w_acc.sum().clamp_min(1.0),
    }


class StagedModel(nn.Module):
    """The staged pathway's second stage: LTL (+ speech, start) → 50 displacements.

    ``forward(batch, targets=None)`` returns (displacements (B, T, 2), losses or None); the
    losses dict has ``loss`` = recon + endpoint_weight·endpoint + velocity_weight·velocity +
    accel_weight·accel.
    """

    def __init__(self, cfg: StagedConfig, vocab_size: int, pad_id: int,
                 first_step: tuple[float, ...] | None = None,
                 position_scale: tuple[float, ...] | None = None) -> None:
        super().__init__()
        self.cfg = cfg
        d = cfg.d_model
        self.ltl = LTLEncoder(vocab_size, pad_id, cfg.max_ltl_len, d, cfg.n_heads,
                              cfg.ltl_layers, cfg.ffn_mult, cfg.dropout)
        self.speech = SpeechEncoder(cfg.speech_dim, d) if cfg.use_speech else None
        self.start = HistoryEncoder(d)
        n_mod = 3 if cfg.use_speech else 2
        self.fusion = FusionTransformer(n_mod, d, cfg.n_heads, cfg.fusion_layers, cfg.ffn_mult,
                                        cfg.dropout)
        self.decoder = TrajectoryDecoder(d, cfg.n_heads, cfg.decoder_layers, cfg.ffn_mult,
                                         cfg.dropout, cfg.horizon,
                                         autoregressive=cfg.autoregressive,
                                         first_step=first_step, position_scale=position_scale,
                                         parametrization=cfg.parametrization)

    def condition(self, batch: dict[str, Tensor]) -> tuple[Tensor, Tensor, Tensor]:
        """(pooled (B, d), memory (B, M, d), memory_pad (B, M)) from the batch."""
        states, pooled_ltl, keep_ltl = self.ltl(batch["ltl_ids"])  # (B, L, d), (B, d), (B, L)
        tokens = [pooled_ltl, self.start(batch["start"])]
        present = [torch.ones_like(keep_ltl[:, 0]), torch.ones_like(keep_ltl[:, 0])]
        if self.speech is not None:
            tokens.append(self.speech(batch["speech"]))
            present.append(drop_rows(batch["has_speech"].bool(), self.cfg.speech_dropout,
                                     self.training))
        pooled, fused, keep = self.fusion(torch.stack(tokens, 1), torch.stack(present, 1))
        memory = torch.cat([fused, states], dim=1)  # (B, M + 1 + L, d)
        return pooled, memory, ~torch.cat([keep, keep_ltl], dim=1)

    def forward(self, batch: dict[str, Tensor], targets: Tensor | None = None
                ) -> tuple[Tensor, dict[str, Tensor] | None]:
        pooled, memory, pad = self.condition(batch)
        pred = self.decoder(pooled, memory, pad, targets=targets,
                            start=batch["start"])  # (B, T, 2)
        if targets is None:
            return pred, None
        c = self.cfg
        losses = trajectory_loss(pred, targets, batch.get("traj_mask"))
        losses["loss"] = (losses["recon"] + c.endpoint_weight * losses["endpoint"]
                          + c.velocity_weight * losses["velocity"]
                          + c.accel_weight * losses["accel"])
        return pred, losses

    @torch.no_grad()
    def generate(self, batch: dict[str, Tensor]) -> Tensor:
        """Displacements (B, T, 2) decoded without teacher forcing (eval mode)."""
        was = self.training
        self.eval()
        pred, _ = self.forward(batch)
        self.train(was)
        return pred
