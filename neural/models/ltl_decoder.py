"""Instruction → LTL: modality encoders, fusion transformer, autoregressive LTL decoder.

Speech (a frozen sentence embedding), gesture keypoints, the scene image and (optionally) the
trajectory history are encoded into one latent size and fused by a masked 2-layer transformer
(:mod:`.fusion`; a modality whose ``has_*`` flag is False is masked out). An autoregressive
transformer decoder with learned positions and causal self-attention cross-attends to the fused
modality states and is conditioned on the pooled embedding. ``forward(batch, targets)`` uses
teacher forcing and returns the token cross-entropy; inference
(:meth:`InstructionToLTL.step_fn`) goes through the grammar constraint of
:mod:`ltlkit.grammar.decoding`, so every output parses.

:func:`rerank_templates` combines the decoder with the zero-shot intent classifier
(:mod:`.intent`): the grammar-constrained output and every task template are scored by the
decoder's log-likelihood plus the classifier's log-prior (a product of experts; the classifier
is uniform over formulas outside the task library), and the best candidate is returned.
"""
from __future__ import annotations

import functools
import logging
from collections.abc import Callable, Collection
from typing import Any

import numpy as np
import torch
import torch.nn.functional as F
from torch import Tensor, nn

from ltlkit.errors import DataError
from ltlkit.neural.models.config import CONTEXT_MODALITIES, LTLConfig
from ltlkit.neural.models.encoders import causal_mask, no_attention_dropout
from ltlkit.neural.models.fusion import (
    ContextEncoder,
    FusionTransformer,
    drop_inputs,
    observed_steps,
)

__all__ = ["InstructionToLTL", "rerank_templates"]

log = logging.getLogger(__name__)


class InstructionToLTL(nn.Module):
    """Multimodal encoder + fusion + LTL token decoder (minGPT-style ``forward``)."""

    def __init__(self, cfg: LTLConfig, vocab_size: int, pad_id: int) -> None:
        super().__init__()
        self.cfg = cfg
        self.vocab_size = vocab_size
        self.pad_id = pad_id
        d = cfg.d_model
        self.context = ContextEncoder(cfg.modalities, cfg, d, cfg.n_heads, cfg.ffn_mult,
                                      cfg.dropout)
        self.fusion = FusionTransformer(len(cfg.modalities), d, cfg.n_heads, cfg.fusion_layers,
                                        cfg.ffn_mult, cfg.dropout, cfg.modality_dropout)
        self.tok = nn.Embedding(vocab_size, d, padding_idx=pad_id)
        self.pos = nn.Embedding(cfg.max_len, d)
        self.cond = nn.Linear(d, d)
        layer = nn.TransformerDecoderLayer(d, cfg.n_heads, cfg.ffn_mult * d, cfg.dropout,
                                           activation="gelu", batch_first=True, norm_first=True)
        self.decoder = no_attention_dropout(nn.TransformerDecoder(layer, cfg.decoder_layers,
                                                                  norm=nn.LayerNorm(d)))
        self.head = nn.Linear(d, vocab_size)

    def encode(self, batch: dict[str, Tensor]) -> tuple[Tensor, Tensor, Tensor]:
        """(pooled (B, d), memory (B, M + 1, d), memory_pad (B, M + 1) True = absent).

        Ablations: pass ``drop_inputs(batch, names)`` (:func:`decode_ltl` takes the names).
        """
        observed = observed_steps(batch, self.cfg.observed)  # (B,) for the history modality
        tokens, present = self.context(batch, observed)  # (B, M, d), (B, M)
        pooled, states, keep = self.fusion(tokens, present)
        return pooled, states, ~keep

    def logits(self, ids: Tensor, pooled: Tensor, memory: Tensor, memory_pad: Tensor) -> Tensor:
        """Next-token logits (B, t, V) for the prefix ``ids`` (B, t)."""
        t = ids.shape[1]
        if t > self.cfg.max_len:
            raise DataError(f"LTL prefix of {t} tokens exceeds max_len {self.cfg.max_len}")
        pos = torch.arange(t, device=ids.device)
        x = self.tok(ids) + self.pos(pos) + self.cond(pooled).unsqueeze(1)  # (B, t, d)
        h = self.decoder(x, memory, tgt_mask=causal_mask(t, ids.device),
                         tgt_key_padding_mask=ids == self.pad_id,
                         memory_key_padding_mask=memory_pad)  # (B, t, d)
        return self.head(h)  # (B, t, V)

    def forward(self, batch: dict[str, Tensor], targets: Tensor | None = None
                ) -> tuple[Tensor, Tensor | None]:
        """Teacher-forced logits (B, L - 1, V) and, with ``targets`` (B, L) ids, the loss.

        ``targets`` is ``batch["ltl_ids"]`` (``<sos> ... <eos> <pad>...``): the decoder reads
        ``targets[:, :-1]`` and predicts ``targets[:, 1:]``; padding is ignored in the loss.
        """
        ids = targets if targets is not None else batch["ltl_ids"]
        ids = ids[:, : self.cfg.max_len]
        pooled, memory, pad = self.encode(batch)
        logits = self.logits(ids[:, :-1], pooled, memory, pad)  # (B, L - 1, V)
        if targets is None:
            return logits, None
        loss = F.cross_entropy(logits.reshape(-1, self.vocab_size), ids[:, 1:].reshape(-1),
                               ignore_index=self.pad_id, label_smoothing=self.cfg.label_smoothing)
        return logits, loss

    def step_fn(self, batch: dict[str, Tensor]) -> Callable[[Tensor], Tensor]:
        """``model(ids (B', t)) -> logits (B', t, V)`` for the grammar-constrained decoders.

        The batch is encoded once; a prefix batch ``B'`` that is a multiple of ``B`` (beams laid
        out sample-major, as ``repeat_interleave`` gives) reuses the encoding per sample.
        """
        pooled, memory, pad = self.encode(batch)
        b = pooled.shape[0]

        def model(ids: Tensor) -> Tensor:
            k = ids.shape[0] // b
            if k * b != ids.shape[0]:
                raise DataError(f"prefix batch {ids.shape[0]} is not a multiple of {b}")
            if k == 1:
                return self.logits(ids, pooled, memory, pad)
            return self.logits(ids, pooled.repeat_interleave(k, 0),
                               memory.repeat_interleave(k, 0), pad.repeat_interleave(k, 0))

        return model

    def sequence_logprobs(self, batch: dict[str, Tensor], candidates: Tensor, *,
                          per_sample: bool = False) -> Tensor:
        """Log-likelihood (B, N) of each candidate (N, L) ``<sos> ... <eos> <pad>...`` for every
        sample (teacher forcing, padding ignored); with ``per_sample`` candidates is (B, L), one
        per sample, and the result (B,)."""
        pooled, memory, pad = self.encode(batch)
        b, n = pooled.shape[0], candidates.shape[0]
        if per_sample:
            ids = candidates  # (B, L)
        else:
            ids = candidates.repeat(b, 1)  # (B * N, L), sample-major
            pooled, memory, pad = (pooled.repeat_interleave(n, 0),
                                   memory.repeat_interleave(n, 0), pad.repeat_interleave(n, 0))
        logits = self.logits(ids[:, :-1], pooled, memory, pad)  # (B * N, L - 1, V)
        logp = torch.log_softmax(logits, -1).gather(-1, ids[:, 1:, None])[..., 0]
        total = (logp * (ids[:, 1:] != self.pad_id)).sum(1)  # (B * N,)
        return total if per_sample else total.reshape(b, n)


@functools.cache
def _zero_shot() -> Any:
    from ltlkit.neural.intent import IntentClassifier

    return IntentClassifier()


def _template_ids(tokenizer: Any) -> list[list[int]] | None:
    from ltlkit.errors import LtlkitError
    from ltlkit.neural.data.tasks import TASKS

    try:
        return [list(tokenizer.encode(t.formula)) for t in TASKS]
    except LtlkitError:  # a vocabulary without the kitchen's propositions
        return None


def rerank_templates(model: InstructionToLTL, batch: dict[str, Tensor], tokenizer: Any,
                     decoded: list[list[int]], *, temperature: float = 0.05) -> list[list[int]]:
    """Choose, per sample, among its grammar-constrained output ``decoded`` and the 28 task
    templates by ``log p_decoder + log p_zero-shot`` (prior ``softmax(cosine / temperature)``
    from the speech embedding; uniform for a formula outside the library or without speech).

    Every candidate is a valid formula; returns token ids ``<sos> ... <eos>`` per sample.
    """
    templates = _template_ids(tokenizer)
    speech = batch["speech"].cpu().numpy()  # (B, E)
    if templates is None or speech.shape[1] != _zero_shot().embedding_dim:
        log.warning("rerank: no kitchen templates or another embedding size; output kept")
        return decoded
    k = len(templates)
    with torch.no_grad():
        ll = model.sequence_logprobs(batch, _pad(templates, tokenizer.pad_id)).cpu().numpy()
        own = model.sequence_logprobs(batch, _pad(decoded, tokenizer.pad_id),
                                      per_sample=True).cpu().numpy()  # (B,)
    prior = _zero_shot().log_prior(speech, temperature)  # (B, K)
    uniform = -float(np.log(k))
    prior[~batch["has_speech"].cpu().numpy().astype(bool)] = uniform
    out = []
    for i, ids in enumerate(decoded):
        scores = ll[i] + prior[i]  # (K,)
        best = int(np.argmax(scores))
        keep = ids not in templates and own[i] + uniform > scores[best]
        out.append(list(ids) if keep else list(templates[best]))
    return out


def _pad(rows: list[list[int]], pad_id: int) -> Tensor:
    ids = torch.full((len(rows), max(len(r) for r in rows)), pad_id, dtype=torch.long)  # (N, L)
    for i, r in enumerate(rows):
        ids[i, :len(r)] = torch.tensor(r, dtype=torch.long)
    return ids


def decode_ltl(model: InstructionToLTL, batch: dict[str, Tensor], tokenizer: Any, *,
               drop_modalities: Collection[str] = ()) -> list[list[int]]:
    """Grammar-constrained decoding of a batch: token ids ``<sos> ... <eos>`` per sample.

    ``drop_modalities`` (context names, e.g. ``("gesture", "scene")`` for speech only) masks
    those modalities for this call: an ablation at test time (the re-ranking's zero-shot prior
    is uniform when speech is dropped).

    :func:`ltlkit.grammar.decoding.greedy_decode` (or ``beam_search`` when ``cfg.decode`` is
    "beam") masks every token the :class:`GrammarConstraint` forbids before choosing, so each
    row is a formula that parses, within ``cfg.max_len`` tokens; "rerank" then lets
    :func:`rerank_templates` replace it by a task template.
    """
    from ltlkit.grammar.constraint import GrammarConstraint
    from ltlkit.grammar.decoding import beam_search, greedy_decode

    batch = drop_inputs(batch, drop_modalities, CONTEXT_MODALITIES)
    was = model.training
    model.eval()
    cfg = model.cfg
    constraint = GrammarConstraint(tokenizer, cfg.max_len)
    b = int(batch["speech"].shape[0])
    with torch.no_grad():
        fn = model.step_fn(batch)
        if cfg.decode == "beam":
            ids = beam_search(fn, constraint, batch_size=b, beam_size=cfg.beam_size)
        else:
            ids = greedy_decode(fn, constraint, batch_size=b)  # (B, L)
    rows = [[int(t) for t in row if t != tokenizer.pad_id] for row in ids]
    if cfg.decode == "rerank":  # the output or a task template, with the zero-shot prior
        rows = rerank_templates(model, batch, tokenizer, rows,
                                temperature=cfg.prior_temperature)
    model.train(was)
    return rows
