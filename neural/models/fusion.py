"""Fusion transformer over the modality tokens, the context encoders and test-time ablation.

The paper's fusion is a 2-layer transformer encoder with layer norm and dropout, mean pooled.
Here absent modalities are masked (attention key padding and pooling: never zeros-as-input), a
learned type embedding tells the layers which modality each token is, and a learned ``[fuse]``
token that is always present keeps rows with every modality missing well defined. During
training ``modality_dropout`` hides present modalities at random (never the last one left), so
the model learns to cope with missing inputs and test-time ablations stay in distribution.

:class:`ContextEncoder` turns a batch into one token per context modality (speech, gesture,
scene, history) with its presence flag, read from the batch's ``has_*`` keys: ``has_speech``,
``has_gesture`` (and a real frame in ``gesture_mask``), ``has_scene`` and the optional
``has_history`` (default True); a batch without a modality's keys (today's batches have no
``scene``) has none of it.
:func:`drop_inputs` removes modalities at test time by clearing those flags (the history also
sets ``observed`` to 1: only the start is known), and :func:`observed_steps` reads H.
"""
from __future__ import annotations

from collections.abc import Collection
from typing import Any

import torch
from torch import Tensor, nn

from ltlkit.errors import ConfigError, DataError
from ltlkit.neural.models.encoders import (
    GestureEncoder,
    HistoryEncoder,
    SceneEncoder,
    SpeechEncoder,
    encoder_stack,
    history_window,
    masked_mean,
)

__all__ = ["ContextEncoder", "FusionTransformer", "drop_inputs", "observed_steps"]

# modality name -> the batch flag that drop_inputs clears ("ltl" and "intent" are read by the
# staged model and the generator, "has_history" by the ContextEncoder; all default to True)
# the batch keys of each context modality (the last one its flag)
_KEYS = {"speech": ("speech", "has_speech"), "gesture": ("gesture", "gesture_mask", "has_gesture"),
         "scene": ("scene", "has_scene")}
_FLAGS = {"speech": "has_speech", "gesture": "has_gesture", "scene": "has_scene",
          "history": "has_history", "ltl": "has_ltl", "intent": "has_intent"}


def drop_inputs(batch: dict[str, Tensor], drop: Collection[str],
                allowed: Collection[str] = tuple(_FLAGS)) -> dict[str, Tensor]:
    """A shallow copy of ``batch`` with the modalities in ``drop`` marked absent.

    ``"history"`` also sets ``observed`` to 1 (only the start point known), so neither the
    history token nor the decoder reads any observed displacement. Unknown names (outside
    ``allowed``) raise ConfigError.
    """
    drop = set(drop)
    if not drop:
        return batch
    bad = sorted(drop - set(allowed))
    if bad:
        raise ConfigError(f"cannot drop modality {', '.join(map(repr, bad))}; this model "
                          f"reads {', '.join(allowed)}")
    b = batch["start"].shape[0]
    out = dict(batch)
    for name in drop:
        out[_FLAGS[name]] = torch.zeros(b, dtype=torch.bool, device=batch["start"].device)
    if "history" in drop:
        out["observed"] = torch.ones(b, dtype=torch.long, device=batch["start"].device)
    return out


def observed_steps(batch: dict[str, Tensor], default: int, horizon: int | None = None
                   ) -> Tensor:
    """(B,) long: H per row, from ``batch["observed"]`` or ``default`` (1 without a ``traj``).

    DataError when an H is below 1 or (with ``horizon``) leaves no step to predict.
    """
    start = batch["start"]
    if "observed" in batch:
        obs = batch["observed"].to(device=start.device, dtype=torch.long)
    else:
        h = default if "traj" in batch else 1
        obs = torch.full((start.shape[0],), h, dtype=torch.long, device=start.device)
    if bool((obs < 1).any()) or (horizon is not None and bool((obs >= horizon).any())):
        raise DataError(f"observed steps must be in [1, {horizon}), got "
                        f"{sorted(set(obs.tolist()))}")
    return obs


class ContextEncoder(nn.Module):
    """One token (B, d) per context modality in ``names`` and its presence flag (B,)."""

    def __init__(self, names: Collection[str], cfg: Any, d_model: int, n_heads: int,
                 ffn_mult: int, dropout: float) -> None:
        super().__init__()
        self.names = tuple(names)
        self.d_model = d_model
        self.encoders = nn.ModuleDict()
        if "speech" in self.names:
            self.encoders["speech"] = SpeechEncoder(cfg.speech_dim, d_model)
        if "gesture" in self.names:
            self.encoders["gesture"] = GestureEncoder(
                cfg.gesture_frames, cfg.gesture_joints, cfg.gesture_channels, d_model, n_heads,
                cfg.gesture_layers, ffn_mult, dropout)
        if "scene" in self.names:
            self.encoders["scene"] = SceneEncoder(d_model, cfg.scene_channels)
        if "history" in self.names:
            self.encoders["history"] = HistoryEncoder(d_model, cfg.observed)

    def forward(self, batch: dict[str, Tensor], observed: Tensor, traj: Tensor | None = None
                ) -> tuple[Tensor, Tensor]:
        """(tokens (B, M, d), present (B, M)) in the order of ``names``.

        ``observed`` (B,) is H per row; ``traj`` (B, T, 2) the scaled displacements whose
        first H steps the history encoder reads (default ``batch["traj"]``).
        """
        start = batch["start"]
        b = start.shape[0]
        ones = torch.ones(b, dtype=torch.bool, device=start.device)
        tokens, present = [], []
        for name in self.names:
            enc = self.encoders[name]
            if name == "history":
                traj = traj if traj is not None else batch.get("traj")
                disp, valid = history_window(traj, observed, enc.steps)  # (B, W, 2), (B, W)
                tokens.append(enc(disp, valid, start))
                present.append(batch.get("has_history", ones).bool())
                continue
            keys = _KEYS[name]
            if not all(k in batch for k in keys):  # a batch without the modality: absent
                tokens.append(start.new_zeros(b, self.d_model))
                present.append(~ones)
                continue
            pres = batch[keys[-1]].bool()  # (B,) the has_* flag
            if name == "gesture":
                mask = batch["gesture_mask"].bool()  # (B, F)
                pres = pres & mask.any(1)
                tok = enc(batch["gesture"], mask)
            else:  # the scene CNN runs only when some row has a scene
                tok = enc(batch[name]) if name == "speech" or bool(pres.any()) \
                    else start.new_zeros(b, self.d_model)
            tokens.append(tok)
            present.append(pres)
        if not tokens:
            return start.new_zeros(b, 0, self.d_model), ones[:, None][:, :0]
        return torch.stack(tokens, 1), torch.stack(present, 1)  # (B, M, d), (B, M)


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

    def dropout_mask(self, present: Tensor, droppable: Tensor | None = None) -> Tensor:
        """Training-time masking of present modalities (those ``droppable`` (M,) allows),
        keeping at least one per row."""
        if not self.training or self.modality_dropout <= 0:
            return present
        drop = torch.rand(present.shape, device=present.device) < self.modality_dropout
        if droppable is not None:
            drop &= droppable.to(present.device)
        kept = present & ~drop  # (B, M)
        lost_all = present.any(1) & ~kept.any(1)  # (B,)
        return torch.where(lost_all.unsqueeze(1), present, kept)

    def forward(self, tokens: Tensor, present: Tensor, droppable: Tensor | None = None
                ) -> tuple[Tensor, Tensor, Tensor]:
        """Fuse ``tokens`` (B, M, d) where ``present`` (B, M) is True.

        Returns (pooled (B, d), states (B, M + 1, d), keep (B, M + 1) bool); the first state is
        the ``[fuse]`` token. Absent modalities never reach attention or the mean (their
        tokens are also zeroed, so even a NaN there cannot leak through a zero weight).
        """
        b, m, _ = tokens.shape
        if m != self.n_modalities:
            raise DataError(f"fusion built for {self.n_modalities} modalities, got {m}")
        present = self.dropout_mask(present.bool(), droppable)  # (B, M)
        tokens = torch.where(present.unsqueeze(-1), tokens, torch.zeros_like(tokens))
        fuse = tokens.new_zeros(b, 1, tokens.shape[-1])  # (B, 1, d)
        x = torch.cat([fuse, tokens], dim=1) + self.type_emb  # (B, M + 1, d)
        keep = torch.cat([present.new_ones(b, 1), present], dim=1)  # (B, M + 1)
        x = self.encoder(self.drop(x), src_key_padding_mask=~keep)  # (B, M + 1, d)
        return masked_mean(x, keep), x, keep
