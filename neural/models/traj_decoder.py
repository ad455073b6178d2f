"""Staged LTL → trajectory decoder and the autoregressive trajectory decoder shared with the GAN.

A trajectory is ``horizon`` (50) relative displacements in the scaled space of the batch dict's
``traj``; the first H (``observed``) are known, the decoder predicts the rest **one step at a
time**. The query of step t carries the step's learned position, the pooled condition and the
previous step: its scaled displacement and the position it reached (start + the displacements so
far, in workspace units). Masked (causal) self-attention runs over the steps, cross-attention
over the condition memory (the fusion states and, for the staged model, the LTL token states).
Training uses teacher forcing (step t reads the true steps < t, one pass), then
``rollout_passes`` more passes that read the previous pass's predictions instead (parallel
scheduled sampling: after k passes step t has been decoded from the truth before step t - k, so
the loss sees short free-running stretches; pure teacher forcing learns to copy the last
displacement and drifts once it reads its own outputs). Inference decodes step by step from the
observed history, feeding back its own displacements. Either way the output is
the whole trajectory with steps ``< H`` equal to the observed ones (step 0, no motion, pinned to
the scaled zero displacement), so ADE/FDE and the formal checks read all 50 steps.

What the head predicts at step t (``parametrization``; the output is always displacements):

- ``"displacement"``: the step's scaled displacement (the paper's relative motion, the default);
- ``"offset"``: the step's position relative to the start (scaled units), differenced against
  the previous position;
- ``"position"``: the step's absolute workspace position (scaled units, around the workspace
  centre), differenced likewise: the ablation kept from the earlier one-shot position heads.

With ``pointer`` the head's output is a residual on a pointer at the formula's regions: at each step
a soft attention ``α`` over a "free" option and the grounded region tokens (their fused
states, :class:`~ltlkit.neural.models.grounding.GroundingEncoder`). With ``"offset"`` the step's
position is ``start + Σ_r α_r · (centroid_r - start)`` plus the head's offset, so "be inside
region r at step t" is one attention weight near 1 (the centroids are exact), not a position
the head has to hit to the centimetre; with ``"displacement"`` the step moves ``g · Σ_r α_r ·
(centroid_r - position)`` (a gate ``g`` in (0, 1)) plus the head's displacement.

Loss (scaled units, on the predicted steps ``t >= H`` of ``traj_mask``): ``recon`` = MSE of the
positions (the cumulative sum of displacements, what ADE measures), ``endpoint`` = MSE of the
last real position (what FDE measures), ``velocity`` = MSE of the displacements, ``accel`` = MSE
of their first differences (smoothness); ``L = β·(recon + endpoint_weight·endpoint) +
γ·(velocity + accel)``.
"""
from __future__ import annotations

from collections.abc import Collection
from typing import Literal

import torch
from torch import Tensor, nn

from ltlkit.errors import ConfigError
from ltlkit.neural.models.config import CONTEXT_MODALITIES, StagedConfig, TrajectoryConfig
from ltlkit.neural.models.encoders import LTLEncoder, no_attention_dropout
from ltlkit.neural.models.fusion import (
    ContextEncoder,
    FusionTransformer,
    drop_inputs,
    observed_steps,
)
from ltlkit.neural.models.grounding import GroundingEncoder

__all__ = ["Parametrization", "StagedModel", "TrajectoryDecoder", "predicted_mask",
           "train_observed", "trajectory_loss", "weighted_loss"]

Parametrization = Literal["displacement", "offset", "position"]
# output gain of the head: scaled positions have a std of about 5 on the kitchen data, scaled
# displacements about 0.3, so a unit-scale head reaches either quickly
_GAIN = {"displacement": 1.0, "offset": 4.0, "position": 4.0}
_CENTRE = 0.5  # centre of the normalized workspace [0, 1]^d: absolute positions relative to it
# initial logits of the pointer's "free" option (against 0 for each region: an untrained
# pointer mostly leaves the step to the head) and of a displacement head's gate (an untrained
# pointer moves a step sigmoid(-4), 2%, of the way toward its regions: scaled steps are ~0.3
# of ~100 per workspace unit, not most of the way in one jump)
_FREE_BIAS = 2.0
_GATE_BIAS = -4.0


def predicted_mask(mask: Tensor | None, observed: Tensor, steps: int) -> Tensor:
    """(B, T) True at real steps ``t >= H``: the steps a decoder predicts (and is scored on)."""
    after = torch.arange(steps, device=observed.device)[None] >= observed[:, None]  # (B, T)
    return after if mask is None else after & mask.bool()


def train_observed(batch: dict[str, Tensor], cfg: TrajectoryConfig, training: bool) -> Tensor:
    """(B,) H per row; in training a row keeps only its start with chance ``history_dropout``."""
    obs = observed_steps(batch, cfg.observed, cfg.horizon)
    if training and cfg.history_dropout > 0:
        cut = torch.rand(obs.shape, device=obs.device) < cfg.history_dropout
        obs = torch.where(cut, torch.ones_like(obs), obs)
    return obs


class TrajectoryDecoder(nn.Module):
    """Causal transformer decoder over ``horizon`` steps of ``dim``-D displacements."""

    first_step: Tensor  # (dim,) buffer: the scaled displacement of step 0 (no motion)
    position_scale: Tensor  # (dim,) buffer: scaled units per workspace unit

    def __init__(self, d_model: int, n_heads: int, n_layers: int, ffn_mult: int, dropout: float,
                 horizon: int, dim: int = 2, first_step: tuple[float, ...] | None = None,
                 position_scale: tuple[float, ...] | None = None,
                 parametrization: Parametrization = "displacement",
                 rollout_passes: int = 0, pointer: bool = False) -> None:
        super().__init__()
        if parametrization not in _GAIN:
            raise ConfigError(f"parametrization must be one of {sorted(_GAIN)}, "
                              f"got {parametrization!r}")
        self.horizon = horizon
        self.dim = dim
        self.parametrization = parametrization
        self.rollout_passes = rollout_passes
        # scaled = first_step + raw * position_scale (the scaler is affine per axis): the scaled
        # zero displacement pins step 0; both map scaled displacements back to positions
        self.register_buffer("first_step", torch.tensor(first_step or (0.0,) * dim,
                                                        dtype=torch.float32))
        self.register_buffer("position_scale", torch.tensor(position_scale or (1.0,) * dim,
                                                            dtype=torch.float32))
        self.pos = nn.Parameter(torch.zeros(horizon, d_model))
        nn.init.normal_(self.pos, std=0.02)
        self.cond = nn.Linear(d_model, d_model)
        self.prev = nn.Linear(2 * dim, d_model)  # previous displacement and position reached
        layer = nn.TransformerDecoderLayer(d_model, n_heads, ffn_mult * d_model, dropout,
                                           activation="gelu", batch_first=True, norm_first=True)
        self.layers = no_attention_dropout(nn.TransformerDecoder(layer, n_layers,
                                                                 norm=nn.LayerNorm(d_model)))
        self.head = nn.Linear(d_model, dim)
        nn.init.zeros_(self.head.bias)
        nn.init.normal_(self.head.weight, std=0.01)
        self.pointer = pointer
        if pointer:  # attention of each step's state over the region tokens
            self.query = nn.Linear(d_model, d_model)
            self.key = nn.Linear(d_model, d_model)
            # the move's gate (displacement head) or the "free" option (offset, position)
            self.gate = nn.Linear(d_model, 1)
            nn.init.zeros_(self.gate.weight)
            nn.init.constant_(self.gate.bias, _GATE_BIAS if parametrization == "displacement"
                              else _FREE_BIAS)

    def point(self, h: Tensor, pos: Tensor, start: Tensor, regions: Tensor, keys: Tensor,
              present: Tensor) -> Tensor:
        """The pointer's part of the head's output (B, n, dim), scaled units.

        ``h`` (B, n, d) the steps' states, ``pos`` (B, n, dim) where each step starts and
        ``start`` (B, dim) (workspace units), ``regions`` (B, G, dim) the centroids, ``keys``
        (B, G, d) their tokens' fused states, ``present`` (B, G) True = a real region. A
        displacement head gets the move ``g · Σ_r α_r (centroid_r - pos)``, ``α`` the softmax
        of the step's attention over the present regions and ``g`` in (0, 1) a gate; an offset
        head ``Σ_r α_r (centroid_r - start)`` (the step's place), ``α`` the softmax over a
        "free" option (the start: the head adds its own offset) and the regions; a position
        head likewise ``Σ_r α_r (centroid_r - 0.5)``.
        """
        logits = self.query(h) @ self.key(keys).transpose(1, 2) / h.shape[-1] ** 0.5
        logits = logits.masked_fill(~present.unsqueeze(1), float("-inf"))  # (B, n, G)
        if self.parametrization == "displacement":  # no region: no move (all zero)
            alpha = torch.nan_to_num(logits.softmax(-1))  # (B, n, G)
            toward = regions.unsqueeze(1) - pos.unsqueeze(2)  # (B, n, G, dim)
            gate = torch.sigmoid(self.gate(h))  # (B, n, 1)
            return gate * (alpha.unsqueeze(-1) * toward).sum(2) * self.position_scale
        alpha = torch.cat([self.gate(h), logits], -1).softmax(-1)[..., 1:]  # (B, n, G)
        origin = start.unsqueeze(1) if self.parametrization == "offset" else _CENTRE
        return (alpha.unsqueeze(-1) * (regions - origin).unsqueeze(1)).sum(2) \
            * self.position_scale

    def positions(self, disp: Tensor, start: Tensor) -> Tensor:
        """Workspace points (B, t, dim) of scaled displacements (B, t, dim) from ``start``."""
        raw = (disp - self.first_step) / self.position_scale  # (B, t, dim) workspace units
        return start.unsqueeze(1) + raw.cumsum(1)

    def _layers(self, x: Tensor, caches: list[Tensor], memory: Tensor, memory_pad: Tensor
                ) -> tuple[Tensor, list[Tensor]]:
        """The decoder layers on new queries ``x`` (B, n, d) after ``t`` cached positions.

        ``caches[l]`` (B, t, d) holds layer l's normalized inputs of the earlier positions
        (its self-attention keys and values); returns (states (B, n, d), the caches with the
        new positions). One pass over all steps (teacher forcing) and one step at a time
        (inference) run the same arithmetic. (The pre-norm ``nn.TransformerDecoderLayer``
        written out, so that its submodules and weights are the layer's own.)
        """
        t, n = caches[0].shape[1], x.shape[1]
        future = (torch.arange(t + n, device=x.device)[None]
                  > t + torch.arange(n, device=x.device)[:, None])  # (n, t + n) True = later
        out = []
        for layer, cache in zip(self.layers.layers, caches, strict=True):
            a = layer.norm1(x)
            kv = torch.cat([cache, a], 1)  # (B, t + n, d)
            x = x + layer.dropout1(layer.self_attn(a, kv, kv, attn_mask=future,
                                                   need_weights=False)[0])
            x = x + layer.dropout2(layer.multihead_attn(
                layer.norm2(x), memory, memory, key_padding_mask=memory_pad,
                need_weights=False)[0])
            x = x + layer.dropout3(layer.linear2(layer.dropout(layer.activation(
                layer.linear1(layer.norm3(x))))))
            out.append(kv)
        assert self.layers.norm is not None
        return self.layers.norm(x), out

    def _run(self, prefix: Tensor, base: Tensor, start: Tensor, cond: Tensor, memory: Tensor,
             memory_pad: Tensor, caches: list[Tensor] | None = None,
             pointer: tuple[Tensor, Tensor, Tensor] | None = None
             ) -> tuple[Tensor, Tensor, list[Tensor]]:
        """Displacements (B, n, dim) of the n steps after ``prefix`` (B, n, dim), each from the
        steps before it (causal), continuing the positions in ``caches`` (default none).

        ``prefix`` holds steps t..t+n-1 (t = cached positions); ``base`` (B, dim) is the
        position after step t - 1 (the start when t = 0: step 0 is no motion). Returns the
        displacements, the position after the prefix (the next call's ``base``) and the caches.
        ``pointer``: (centroids, keys, present) for :meth:`point` (with ``self.pointer``).
        """
        b, n = prefix.shape[:2]
        if caches is None:
            caches = [prefix.new_zeros(b, 0, cond.shape[-1]) for _ in self.layers.layers]
        t = caches[0].shape[1]
        raw = (prefix - self.first_step) / self.position_scale  # (B, n, dim) workspace units
        pos = base.unsqueeze(1) + raw.cumsum(1)  # (B, n, dim): where each query's step ends
        q = self.prev(torch.cat([prefix, 2 * (pos - _CENTRE)], -1)) + self.pos[t + 1:t + n + 1]
        h, caches = self._layers(q + cond, caches, memory, memory_pad)  # (B, n, d)
        out = self.head(h) * _GAIN[self.parametrization]  # (B, n, dim)
        if self.pointer and pointer is not None:
            out = out + self.point(h, pos, start, *pointer)
        if self.parametrization != "displacement":  # a position, differenced
            origin = start.unsqueeze(1) if self.parametrization == "offset" else _CENTRE
            out = self.first_step + out - (pos - origin) * self.position_scale
        return out, pos[:, -1], caches

    def forward(self, pooled: Tensor, memory: Tensor, memory_pad: Tensor, *, start: Tensor,
                observed: Tensor, traj: Tensor | None = None, teacher_forcing: bool = False,
                pointer: tuple[Tensor, Tensor, Tensor] | None = None) -> Tensor:
        """Displacements (B, T, dim): steps ``< observed`` copied from ``traj``, the rest decoded.

        ``memory`` (B, M, d) with ``memory_pad`` (B, M) True = ignore; ``start`` (B, dim)
        workspace start points; ``observed`` (B,) H per row; ``traj`` (B, T, dim) scaled
        displacements (only steps < H are read, unless ``teacher_forcing``: then step t reads
        the true steps < t, all steps in one pass, followed by ``rollout_passes`` passes over
        the previous pass's output, the last one with gradients). ``pointer``: the regions
        (centroids (B, G, dim) in workspace units, keys (B, G, d), present (B, G)) the pointer
        head attends over (:meth:`point`; ignored without ``self.pointer``).
        """
        b, t_all = pooled.shape[0], self.horizon
        first = self.first_step.expand(b, 1, self.dim)  # (B, 1, dim)
        if traj is None:
            if teacher_forcing:
                raise ConfigError("teacher forcing needs the target trajectory")
            traj = first.expand(b, t_all, self.dim)
        keep = torch.arange(t_all, device=pooled.device)[None] < observed[:, None]  # (B, T)
        known = torch.cat([first, traj[:, 1:]], 1)  # (B, T, dim), step 0 = no motion
        cond = self.cond(pooled).unsqueeze(1)  # (B, 1, d)
        if teacher_forcing:
            inputs = known  # (B, T, dim): the truth, then each pass's own output
            for i in range(self.rollout_passes + 1):
                with torch.set_grad_enabled(torch.is_grad_enabled() and i == self.rollout_passes):
                    pred = self._run(inputs[:, :-1], start, start, cond, memory, memory_pad,
                                     pointer=pointer)[0]
                    inputs = torch.where(keep.unsqueeze(-1), known,
                                         torch.cat([first, pred], 1))  # (B, T, dim)
            return inputs
        steps = list(torch.where(keep.unsqueeze(-1), known, first).unbind(1))  # T x (B, dim)
        t0 = int(observed.min())  # steps 1..t0-1 are observed in every row: one pass
        base, caches = start, None
        if t0 > 1:
            _, base, caches = self._run(torch.stack(steps[:t0 - 1], 1), start, start, cond,
                                        memory, memory_pad, pointer=pointer)
        for t in range(t0, t_all):  # one step at a time, on the cached earlier steps
            out, base, caches = self._run(steps[t - 1].unsqueeze(1), base, start, cond, memory,
                                          memory_pad, caches, pointer)
            steps[t] = torch.where(keep[:, t, None], steps[t], out[:, 0])  # (B, dim)
        return torch.stack(steps, 1)  # (B, T, dim)


def trajectory_loss(pred: Tensor, target: Tensor, mask: Tensor | None = None,
                    observed: Tensor | None = None) -> dict[str, Tensor]:
    """``recon`` (positions), ``endpoint``, ``velocity`` (displacements) and ``accel`` MSE terms.

    ``pred``, ``target`` (B, T, d) scaled displacements; ``mask`` (B, T) True = real step;
    ``observed`` (B,) H per row: only steps ``t >= H`` are scored (default: all). ``endpoint``
    is taken at each row's last real step.
    """
    b, t = pred.shape[:2]
    real = (torch.ones(b, t, dtype=torch.bool, device=pred.device) if mask is None
            else mask.bool())
    scored = real if observed is None else predicted_mask(real, observed, t)  # (B, T)
    w = scored.to(pred.dtype)  # (B, T)
    pos_err = (pred.cumsum(1) - target.cumsum(1)).pow(2).mean(-1)  # (B, T)
    vel_err = (pred - target).pow(2).mean(-1)  # (B, T)
    acc_err = (pred.diff(dim=1) - target.diff(dim=1)).pow(2).mean(-1)  # (B, T - 1)
    w_acc = w[:, 1:] * real[:, :-1].to(pred.dtype)  # (B, T - 1): the later step scored
    last = t - 1 - real.flip(1).to(torch.int64).argmax(1)  # (B,) last real step
    has = scored.gather(1, last.unsqueeze(1)).squeeze(1).to(pred.dtype)  # (B,)
    end_err = pos_err.gather(1, last.unsqueeze(1)).squeeze(1)  # (B,)
    return {
        "recon": (pos_err * w).sum() / w.sum().clamp_min(1.0),
        "endpoint": (end_err * has).sum() / has.sum().clamp_min(1.0),
        "velocity": (vel_err * w).sum() / w.sum().clamp_min(1.0),
        "accel": (acc_err * w_acc).sum() / w_acc.sum().clamp_min(1.0),
    }


def weighted_loss(terms: dict[str, Tensor], cfg: TrajectoryConfig) -> dict[str, Tensor]:
    """Adds ``consistency`` and ``loss`` = β·(recon + endpoint_weight·endpoint) +
    γ·consistency to ``terms`` (the generator adds α·adv to ``loss``)."""
    terms["consistency"] = terms["velocity"] + terms["accel"]
    terms["loss"] = (cfg.beta * (terms["recon"] + cfg.endpoint_weight * terms["endpoint"])
                     + cfg.gamma * terms["consistency"])
    return terms


class StagedModel(nn.Module):
    """The staged pathway's second stage: LTL + context modalities → the 50-step trajectory.

    Fusion tokens: the pooled LTL encoding (``has_ltl``, default True), one per context
    modality of ``cfg.modalities`` and (``cfg.grounding``) one per region of the formula's
    propositions in the sample's layout; the decoder also cross-attends to the LTL token
    states.
    ``forward(batch, targets=None)`` returns (displacements (B, T, 2), losses or None): with
    ``targets`` (B, T, 2) teacher forcing and the losses, without them step-by-step decoding.
    ``drop_modalities`` removes modalities (``"ltl"`` or context names) for an ablation.
    """

    modality_names = ("ltl", *CONTEXT_MODALITIES)

    def __init__(self, cfg: StagedConfig, vocab_size: int, pad_id: int,
                 first_step: tuple[float, ...] | None = None,
                 position_scale: tuple[float, ...] | None = None) -> None:
        super().__init__()
        self.cfg = cfg
        d = cfg.d_model
        self.ltl = LTLEncoder(vocab_size, pad_id, cfg.max_ltl_len, d, cfg.n_heads,
                              cfg.ltl_layers, cfg.ffn_mult, cfg.dropout)
        self.context = ContextEncoder(cfg.modalities, cfg, d, cfg.n_heads, cfg.ffn_mult,
                                      cfg.dropout)
        self.grounding = GroundingEncoder(d) if cfg.grounding else None
        n_mod = 1 + len(cfg.modalities) + (GroundingEncoder.tokens if cfg.grounding else 0)
        self.fusion = FusionTransformer(n_mod, d, cfg.n_heads, cfg.fusion_layers, cfg.ffn_mult,
                                        cfg.dropout, cfg.modality_dropout)
        droppable = torch.arange(n_mod) > 0  # the context modalities, not the regions
        droppable[1 + len(cfg.modalities):] = False
        self.register_buffer("droppable", droppable, persistent=False)
        self.decoder = TrajectoryDecoder(d, cfg.n_heads, cfg.decoder_layers, cfg.ffn_mult,
                                         cfg.dropout, cfg.horizon, first_step=first_step,
                                         position_scale=position_scale,
                                         parametrization=cfg.parametrization,
                                         rollout_passes=cfg.rollout_passes,
                                         pointer=cfg.pointer)

    def condition(self, batch: dict[str, Tensor], observed: Tensor, traj: Tensor | None
                  ) -> tuple[Tensor, Tensor, Tensor]:
        """(pooled (B, d), memory (B, M, d), memory_pad (B, M)) from the batch."""
        states, pooled_ltl, keep_ltl = self.ltl(batch["ltl_ids"])  # (B, L, d), (B, d), (B, L)
        has_ltl = batch.get("has_ltl", torch.ones_like(keep_ltl[:, 0])).bool()  # (B,)
        ctx, ctx_present = self.context(batch, observed, traj)  # (B, m, d), (B, m)
        if self.grounding is not None:  # the formula's regions in this layout, (B, G, d)
            ctx, ctx_present = self.grounding.append(batch, ctx, ctx_present)
        tokens = torch.cat([pooled_ltl.unsqueeze(1), ctx], 1)  # (B, 1 + m, d)
        present = torch.cat([has_ltl.unsqueeze(1), ctx_present], 1)  # (B, 1 + m)
        pooled, fused, keep = self.fusion(tokens, present, self.droppable)
        memory = torch.cat([fused, states], dim=1)  # (B, 2 + m + L, d)
        return pooled, memory, ~torch.cat([keep, keep_ltl & has_ltl.unsqueeze(1)], dim=1)

    def forward(self, batch: dict[str, Tensor], targets: Tensor | None = None, *,
                drop_modalities: Collection[str] = ()
                ) -> tuple[Tensor, dict[str, Tensor] | None]:
        batch = drop_inputs(batch, drop_modalities, self.modality_names)
        observed = train_observed(batch, self.cfg, self.training)  # (B,)
        traj = targets if targets is not None else batch.get("traj")
        pooled, memory, pad = self.condition(batch, observed, traj)
        pointer = None
        if self.grounding is not None and self.cfg.pointer:  # the region tokens' fused states
            pointer = self.grounding.regions(batch, memory, ~pad, 2 + len(self.cfg.modalities))
        pred = self.decoder(pooled, memory, pad, start=batch["start"], observed=observed,
                            traj=traj, teacher_forcing=targets is not None,
                            pointer=pointer)  # (B, T, 2)
        if targets is None:
            return pred, None
        losses = trajectory_loss(pred, targets, batch.get("traj_mask"), observed)
        return pred, weighted_loss(losses, self.cfg)

    @torch.no_grad()
    def generate(self, batch: dict[str, Tensor], *, drop_modalities: Collection[str] = ()
                 ) -> Tensor:
        """Displacements (B, T, 2) decoded step by step from the observed history (eval mode)."""
        was = self.training
        self.eval()
        pred, _ = self.forward(batch, drop_modalities=drop_modalities)
        self.train(was)
        return pred
