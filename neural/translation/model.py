"""The two small models of :func:`ltlkit.translate`, trained from scratch.

- :class:`LiftedSeq2Seq`: a transformer encoder-decoder from lifted words (placeholders
  ``P1..``) to LTL tokens over ``p1..`` (:class:`~ltlkit.grammar.LTLTokenizer`); decoded by
  :func:`constrained_beams` through a :class:`~ltlkit.grammar.GrammarConstraint`, so every
  output is a formula of the grammar over the placeholders the utterance has.
- :class:`FormulaRanker`: reads the frozen bundled MiniLM's word-piece states of the lifted
  utterance (:func:`ranker_inputs`) and scores each formula of the training inventory (a
  classifier over the run's distinct lifted formulas), trained from scratch on top of it; with
  ``rank_structured`` the :class:`~ltlkit.neural.translation.structured.StructuredRanker`
  instead (a skeleton and a slot order: it can answer a placeholder order no pair had);
- :class:`SpanTagger`: a BiGRU over word and character-n-gram embeddings that tags the words
  of an utterance ``B``/``I``/``O`` (begin/inside/outside a referring expression).

:class:`Vocab` maps words to ids (``<pad>`` 0, ``<unk>`` 1).
"""
from __future__ import annotations

import functools
import zlib
from collections.abc import Iterable, Sequence
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np
import torch
from torch import nn

from ltlkit.errors import CheckpointError, ConfigError
from ltlkit.neural.translation.data import SLOTS

__all__ = [
    "LM_DIM",
    "TAGS",
    "FormulaRanker",
    "LiftedSeq2Seq",
    "ModelConfig",
    "SpanTagger",
    "Vocab",
    "constrained_beams",
    "ngram_ids",
    "ranker_inputs",
    "ranker_text",
    "sequence_logprobs",
]

TAGS = ("O", "B", "I")
LM_DIM = 384  # width of the bundled MiniLM's hidden states
N_BUCKETS = 4096  # hashed character n-grams


class Vocab:
    """Words → ids; ``<pad>`` 0, ``<unk>`` 1, then ``words`` in the order given."""

    def __init__(self, words: Iterable[str]) -> None:
        self.words: tuple[str, ...] = ("<pad>", "<unk>", *dict.fromkeys(words))
        self.index = {w: i for i, w in enumerate(self.words)}

    def __len__(self) -> int:
        return len(self.words)

    def ids(self, words: Sequence[str]) -> list[int]:
        return [self.index.get(w, 1) for w in words]

    def to_list(self) -> list[str]:
        return list(self.words[2:])


@dataclass(frozen=True)
class ModelConfig:
    """Sizes of both models (a run's ``config.json`` stores them)."""

    d_model: int = 64  # seq2seq width
    heads: int = 4  # attention heads
    enc_layers: int = 2  # encoder layers
    dec_layers: int = 2  # decoder layers
    ff: int = 128  # feed-forward width
    dropout: float = 0.1  # dropout in both models
    max_src: int = 64  # longest lifted utterance (words) read; longer ones are cut
    max_tgt: int = 112  # longest formula (tokens, <sos>/<eos> included): Lang2LTL's is 105
    tag_dim: int = 48  # tagger embedding width
    tag_hidden: int = 48  # tagger GRU width per direction
    rank_dim: int = 96  # formula ranker width (0: no ranker)
    rank_layers: int = 1  # formula ranker encoder layers over the MiniLM states
    #: the ranker scores (skeleton, slot order) pairs (:mod:`.structured`), so it can answer
    #: with a placeholder order no training pair had; False: a classifier over the training
    #: formulas (what a run saved without this field has). With ``ranker_fit_val`` it beat
    #: the classifier on 5-fold train+val, 2 fold seeds (benchmarks/translate_kfold.py), but
    #: lost 3.7-7.3 points on the kitchen's held-out phrasings, so it is opt-in (README)
    rank_structured: bool = False

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    @classmethod
    def from_dict(cls, doc: dict[str, Any]) -> ModelConfig:
        known = set(cls.__dataclass_fields__)
        unknown = sorted(set(doc) - known)
        if unknown:
            raise CheckpointError(f"translator config: unknown field {unknown[0]!r}")
        doc = {"rank_structured": False, **doc}  # runs from before the field: the classifier
        return cls(**doc)


class LiftedSeq2Seq(nn.Module):
    """Lifted words → LTL token logits. ``forward(src (B, S), tgt (B, T)) -> (B, T, V)``."""

    def __init__(self, src_vocab: int, tgt_vocab: int, cfg: ModelConfig) -> None:
        super().__init__()
        self.cfg = cfg
        d = cfg.d_model
        self.src_emb = nn.Embedding(src_vocab, d, padding_idx=0)
        self.tgt_emb = nn.Embedding(tgt_vocab, d, padding_idx=0)
        self.src_pos = nn.Embedding(cfg.max_src, d)
        self.tgt_pos = nn.Embedding(cfg.max_tgt, d)
        enc = nn.TransformerEncoderLayer(d, cfg.heads, cfg.ff, cfg.dropout, batch_first=True,
                                         norm_first=True)
        dec = nn.TransformerDecoderLayer(d, cfg.heads, cfg.ff, cfg.dropout, batch_first=True,
                                         norm_first=True)
        self.encoder = nn.TransformerEncoder(enc, cfg.enc_layers, enable_nested_tensor=False)
        self.decoder = nn.TransformerDecoder(dec, cfg.dec_layers)
        self.norm = nn.LayerNorm(d)
        self.out = nn.Linear(d, tgt_vocab)

    def encode(self, src: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Memory ``(B, S, d)`` and its padding mask ``(B, S)`` (True = pad)."""
        src = src[:, : self.cfg.max_src]
        pos = torch.arange(src.shape[1], device=src.device)
        pad = src == 0
        x = self.src_emb(src) + self.src_pos(pos)[None]
        return self.encoder(x, src_key_padding_mask=pad), pad

    def decode(self, tgt: torch.Tensor, context: tuple[torch.Tensor, torch.Tensor]) -> torch.Tensor:
        """Logits ``(B, T, V)`` of the next token after each prefix of ``tgt`` (B, T)."""
        memory, pad = context
        T = tgt.shape[1]
        pos = torch.arange(T, device=tgt.device)
        causal = torch.triu(torch.full((T, T), float("-inf"), device=tgt.device), diagonal=1)
        y = self.tgt_emb(tgt) + self.tgt_pos(pos)[None]
        h = self.decoder(y, memory, tgt_mask=causal, memory_key_padding_mask=pad)
        return self.out(self.norm(h))

    def forward(self, src: torch.Tensor, tgt: torch.Tensor) -> torch.Tensor:
        return self.decode(tgt, self.encode(src))


class FormulaRanker(nn.Module):
    """Scores of the ``n_formulas`` inventory formulas: ``forward(states (B, S, LM_DIM),
    pad (B, S)) -> (B, n_formulas)`` logits, from the frozen MiniLM's word-piece states of
    the lifted utterance (``pad`` True at padding)."""

    def __init__(self, n_formulas: int, cfg: ModelConfig) -> None:
        super().__init__()
        d = cfg.rank_dim
        self.proj = nn.Linear(LM_DIM, d)
        self.drop = nn.Dropout(cfg.dropout)
        layer = nn.TransformerEncoderLayer(d, cfg.heads, 2 * d, cfg.dropout, batch_first=True,
                                           norm_first=True)
        self.encoder = nn.TransformerEncoder(layer, cfg.rank_layers, enable_nested_tensor=False)
        self.norm = nn.LayerNorm(d)
        self.out = nn.Linear(d, n_formulas)

    def forward(self, states: torch.Tensor, pad: torch.Tensor) -> torch.Tensor:
        h = self.encoder(self.drop(self.proj(states)), src_key_padding_mask=pad)
        h = self.norm(h).masked_fill(pad[..., None], 0.0)
        pooled = h.sum(dim=1) / (~pad).sum(dim=1, keepdim=True).clamp(min=1)
        return self.out(pooled)


def ranker_text(words: Sequence[str]) -> str:
    """The text the sentence encoder reads for a lifted word list: placeholders ``P1..`` as
    ``p1..`` (MiniLM lower-cases; a letter such as ``a`` would read as an article)."""
    return " ".join(w.lower() if w in SLOTS else w for w in words)


def ranker_inputs(states: Sequence[np.ndarray]) -> tuple[torch.Tensor, torch.Tensor]:
    """Padded MiniLM states ``(B, S, LM_DIM)`` and the padding mask ``(B, S)``."""
    S = max(1, max((len(x) for x in states), default=1))
    x = torch.zeros((len(states), S, LM_DIM))
    pad = torch.ones((len(states), S), dtype=torch.bool)
    for i, st in enumerate(states):
        x[i, : len(st)] = torch.as_tensor(np.asarray(st, dtype=np.float32))
        pad[i, : len(st)] = False
    return x, pad


@functools.lru_cache(maxsize=65536)
def _ngrams(word: str) -> tuple[int, ...]:
    return tuple(ngram_ids(word))


def ngram_ids(word: str, n_min: int = 2, n_max: int = 4) -> list[int]:
    """Hashed character n-grams of ``<word>`` (crc32, :data:`N_BUCKETS` buckets)."""
    w = f"<{word}>"
    grams = [w[i:i + n] for n in range(n_min, n_max + 1) for i in range(len(w) - n + 1)]
    return [zlib.crc32(g.encode()) % N_BUCKETS for g in grams] or [0]


class SpanTagger(nn.Module):
    """BIO tags of words: ``forward(word_ids (B, L), gram_ids, gram_offsets, lengths)``.

    ``gram_ids``/``gram_offsets`` are the flat n-gram ids of all B*L word slots and where
    each slot's begin (an :class:`~torch.nn.EmbeddingBag` input); returns logits (B, L, 3).
    """

    def __init__(self, vocab: int, cfg: ModelConfig) -> None:
        super().__init__()
        self.words = nn.Embedding(vocab, cfg.tag_dim, padding_idx=0)
        self.grams = nn.EmbeddingBag(N_BUCKETS, cfg.tag_dim, mode="mean")
        self.drop = nn.Dropout(cfg.dropout)
        self.gru = nn.GRU(2 * cfg.tag_dim, cfg.tag_hidden, batch_first=True, bidirectional=True)
        self.out = nn.Linear(2 * cfg.tag_hidden, len(TAGS))

    def forward(self, word_ids: torch.Tensor, gram_ids: torch.Tensor,
                gram_offsets: torch.Tensor) -> torch.Tensor:
        B, L = word_ids.shape
        g = self.grams(gram_ids, gram_offsets).reshape(B, L, -1)
        x = self.drop(torch.cat([self.words(word_ids), g], dim=-1))
        h, _ = self.gru(x)
        return self.out(self.drop(h))


def tagger_inputs(batch: Sequence[Sequence[str]], vocab: Vocab,
                  unknown: Sequence[Sequence[int]] | None = None) -> tuple[torch.Tensor, ...]:
    """Padded word ids (B, L) and the EmbeddingBag inputs of a batch of word lists;
    ``unknown[b]``: positions of row b read as ``<unk>`` (their character n-grams kept)."""
    L = max(1, max((len(w) for w in batch), default=1))
    ids = torch.zeros((len(batch), L), dtype=torch.long)
    grams: list[int] = []
    offsets: list[int] = []
    for b, words in enumerate(batch):
        row = vocab.ids(words)
        for j in (unknown[b] if unknown is not None else ()):
            row[j] = 1
        ids[b, : len(row)] = torch.tensor(row, dtype=torch.long)
        for j in range(L):
            offsets.append(len(grams))
            grams.extend(_ngrams(words[j]) if j < len(words) else (0,))
    return ids, torch.tensor(grams, dtype=torch.long), torch.tensor(offsets, dtype=torch.long)


def constrained_beams(model: LiftedSeq2Seq, src: torch.Tensor, constraint: Any, *,
                      beam_size: int = 4) -> tuple[np.ndarray, np.ndarray]:
    """Beam search through ``constraint`` (a GrammarConstraint): ids ``(B, K, L)`` of all K
    beams, best first, and their summed log-probabilities ``(B, K)``.

    Only tokens the constraint allows are ever chosen, so every finished beam is a formula of
    the grammar. The search stops early once each row's best finished beam that uses every
    allowed proposition outscores all its unfinished beams (they can only lose probability);
    beams still unfinished then, or left with no allowed continuation, have score ``-inf``.
    """
    tok = constraint.tokenizer
    B, K = src.shape[0], beam_size
    with torch.no_grad():
        memory, pad = model.encode(src)
        memory = memory.repeat_interleave(K, dim=0)
        pad = pad.repeat_interleave(K, dim=0)
        state = constraint.start(B * K)
        ids = torch.full((B * K, 1), tok.sos_id, dtype=torch.long)
        scores = torch.full((B, K), float("-inf"))
        scores[:, 0] = 0.0
        base = (torch.arange(B) * K)[:, None]
        need = torch.tensor([tok.ap_ids[a] for a in constraint.aps], dtype=torch.long)
        while not state.done.all() and ids.shape[1] < constraint.max_len:
            finished = torch.from_numpy(np.asarray(state.done))
            covers = (ids[:, :, None] == need[None, None]).any(dim=1).all(dim=1)  # (B*K,)
            done = (finished & covers).reshape(B, K)
            if done.any(dim=1).all():
                # unfinished beams only lose probability: once every row's best finished
                # beam scores at least as high as its unfinished ones, the top-1 is decided
                best_done = scores.masked_fill(~done, float("-inf")).max(dim=1).values
                open_ = ~finished.reshape(B, K)
                best_open = scores.masked_fill(~open_, float("-inf")).max(dim=1).values
                if bool((best_done >= best_open).all()):
                    scores = scores.masked_fill(open_, float("-inf"))
                    break
            logits = model.decode(ids, (memory, pad))[:, -1, :].float()  # (B*K, V)
            allowed = torch.from_numpy(constraint.mask(state))
            logp = torch.log_softmax(logits.masked_fill(~allowed, float("-inf")), dim=-1)
            V = logp.shape[-1]
            cand = (scores.reshape(B * K, 1) + logp).reshape(B, K * V)
            top, idx = cand.topk(K, dim=-1)
            dead = torch.isinf(top)
            idx = torch.where(dead, idx[:, :1].expand(-1, K), idx)
            rows = (base + idx // V).reshape(-1)
            nxt = (idx % V).reshape(-1)
            state = constraint.advance(state.select(rows.numpy()), nxt.numpy())
            ids = torch.cat([ids[rows], nxt[:, None]], dim=1)
            scores = top
    return ids.reshape(B, K, -1).numpy(), scores.numpy()


def sequence_logprobs(model: LiftedSeq2Seq, src: torch.Tensor, rows: Sequence[int],
                      targets: Sequence[Sequence[int]], *, chunk: int = 2048) -> np.ndarray:
    """Summed log-probabilities (teacher forced) of token sequences ``targets`` (each
    ``<sos> ... <eos>``) given the source row ``rows[i]`` of ``src`` (B, S): one float per
    target. The source rows are encoded once; targets are scored ``chunk`` at a time."""
    if len(rows) != len(targets):
        raise ConfigError(f"sequence_logprobs: {len(rows)} rows for {len(targets)} targets")
    out = np.empty(len(targets), dtype=np.float64)
    if not len(targets):
        return out
    with torch.no_grad():
        memory, pad = model.encode(src)
        for a in range(0, len(targets), chunk):
            part = targets[a:a + chunk]
            T = min(max(len(t) for t in part), model.cfg.max_tgt)
            tgt = torch.zeros((len(part), T), dtype=torch.long)
            for i, t in enumerate(part):
                t = list(t)[:T]
                tgt[i, : len(t)] = torch.tensor(t, dtype=torch.long)
            idx = torch.as_tensor(rows[a:a + chunk], dtype=torch.long)
            logits = model.decode(tgt[:, :-1], (memory[idx], pad[idx])).float()
            gold = tgt[:, 1:]
            logp = torch.log_softmax(logits, dim=-1).gather(-1, gold[..., None])[..., 0]
            out[a:a + len(part)] = (logp * (gold != 0)).sum(dim=1).double().numpy()
    return out
