"""The structured formula ranker: a lifted formula as (skeleton, slot order).

A lifted formula over ``p1..pn`` is a *skeleton* (the formula with its placeholders renamed
``{0} {1} ...`` by first appearance in the formula's text) and a *slot order* ``perm``
(``perm[j]`` is the placeholder index that fills slot ``{j}``)::

    F(p2 & F p1)  →  skeleton "F({0} & F {1})", perm (1, 0)

:class:`StructuredRanker` reads the frozen MiniLM's word-piece states of the lifted utterance
(the same input as :class:`~ltlkit.neural.translation.model.FormulaRanker`), classifies the
skeleton (among the training skeletons of the utterance's arity) and points each skeleton slot
at one placeholder of the utterance: a slot query per (skeleton, slot) against each
placeholder's contextual state (the mean over its word pieces), all ``n!`` slot orders scored
and normalised jointly. So it can answer with a permutation no training pair had ("visit P1
but only after P2 and P3" as ``F(p2 & F(p3 & F p1))`` from other orders of the same pattern),
which the inventory classifier cannot; every answer is a training skeleton instantiated over
the utterance's placeholders, so it parses (a valid formula).

The training target of a pair is every (skeleton, order) whose formula is equivalent to its
gold formula (string equality, else Spot equivalence, within the pair's pattern group), so
that a symmetric pattern ("F p1 & F p2") is not taught one arbitrary order.
"""
from __future__ import annotations

import functools
import itertools
import re
from collections.abc import Iterator, Sequence

import numpy as np
import torch
from torch import nn

from ltlkit.neural.translation.data import PLACEHOLDERS, SLOTS

__all__ = ["StructuredRanker", "instantiate", "perms", "placeholder_pieces", "skeleton",
           "skeleton_targets"]

LM_DIM = 384
_PH = re.compile(r"\bp(\d)\b")


def skeleton(formula: str) -> tuple[str, tuple[int, ...]]:
    """``(skeleton, perm)`` of a lifted formula text: ``"F(p2 & F p1)"`` →
    ``("F({0} & F {1})", (1, 0))``."""
    order: list[int] = []
    for m in _PH.findall(formula):
        if int(m) - 1 not in order:
            order.append(int(m) - 1)
    index = {i: j for j, i in enumerate(order)}
    text = _PH.sub(lambda m: f"{{{index[int(m.group(1)) - 1]}}}", formula)
    return text, tuple(order)


def arity(skel: str) -> int:
    """How many slots a skeleton has."""
    return len(set(re.findall(r"\{(\d)\}", skel)))


def instantiate(skel: str, perm: Sequence[int]) -> str:
    """The formula text of ``skel`` with slot ``{j}`` filled by placeholder ``perm[j]``."""
    return re.sub(r"\{(\d)\}", lambda m: PLACEHOLDERS[perm[int(m.group(1))]], skel)


@functools.lru_cache(maxsize=8)
def perms(n: int) -> tuple[tuple[int, ...], ...]:
    """All orders of ``n`` placeholders (``n!`` of them, in lexicographic order)."""
    return tuple(itertools.permutations(range(n)))


def skeleton_targets(gold: str, group: str, skeletons: Sequence[str],
                     groups: Sequence[set[str]], cache: dict[tuple[str, str], bool]
                     ) -> list[tuple[int, int]]:
    """The (skeleton index, perm index) pairs whose formula is equivalent to ``gold``:
    string equality first, then Spot equivalence among the skeletons seen with ``group``
    (``groups[k]``: the pattern groups skeleton ``k`` was seen with)."""
    from ltlkit.formula import parse

    g = str(parse(gold))
    n = len(set(_PH.findall(g)))
    own, own_perm = skeleton(g)
    out: list[tuple[int, int]] = []
    for k, s in enumerate(skeletons):
        if arity(s) != n or (group not in groups[k] and s != own):
            continue
        for pi, p in enumerate(perms(n)):
            f = instantiate(s, p)
            key = (f, g)
            if key not in cache:
                cache[key] = f == g or parse(f).equivalent(g, semantics="infinite")
            if cache[key]:
                out.append((k, pi))
    if not out and own in skeletons:  # equivalence failed (should not): the string itself
        out.append((list(skeletons).index(own), perms(n).index(own_perm)))
    return out


def placeholder_pieces(words: Sequence[str], tokenize: object) -> list[list[int]]:
    """For each placeholder ``P1..P5``, the word-piece positions (``[CLS]`` at 0) of its
    mentions in ``words`` (as :func:`~ltlkit.neural.translation.model.ranker_text` writes
    them); ``tokenize`` is the MiniLM tokenizer's ``tokenize``."""
    out: list[list[int]] = [[] for _ in SLOTS]
    pos = 1
    for w in words:
        n = len(tokenize(w.lower() if w in SLOTS else w))  # type: ignore[operator]
        if w in SLOTS:
            out[SLOTS.index(w)].extend(range(pos, pos + n))
        pos += n
    return out


class StructuredRanker(nn.Module):
    """Skeleton logits and slot-order scores from the frozen MiniLM's word-piece states.

    ``forward(states (B, S, LM_DIM), pad (B, S), pieces (B, 5, S) float weights)`` →
    ``(skeleton logits (B, K), pointer (B, K, 5, 5))`` where ``pointer[b, k, j, i]`` is the
    score of placeholder ``i`` filling slot ``j`` of skeleton ``k``."""

    def __init__(self, n_skeletons: int, d: int, heads: int, layers: int, dropout: float
                 ) -> None:
        super().__init__()
        self.proj = nn.Linear(LM_DIM, d)
        self.drop = nn.Dropout(dropout)
        layer = nn.TransformerEncoderLayer(d, heads, 2 * d, dropout, batch_first=True,
                                           norm_first=True)
        self.encoder = nn.TransformerEncoder(layer, layers, enable_nested_tensor=False)
        self.norm = nn.LayerNorm(d)
        self.out = nn.Linear(d, n_skeletons)
        self.queries = nn.Parameter(torch.randn(n_skeletons, len(SLOTS), d) * d ** -0.5)
        self.slot = nn.Parameter(torch.randn(len(SLOTS), d) * d ** -0.5)
        self.key = nn.Linear(2 * d, d)
        self.absent = nn.Parameter(torch.zeros(d))
        self.scale = d ** -0.5

    def forward(self, states: torch.Tensor, pad: torch.Tensor, pieces: torch.Tensor
                ) -> tuple[torch.Tensor, torch.Tensor]:
        h = self.encoder(self.drop(self.proj(states)), src_key_padding_mask=pad)
        h = self.norm(h).masked_fill(pad[..., None], 0.0)
        pooled = h.sum(dim=1) / (~pad).sum(dim=1, keepdim=True).clamp(min=1)
        count = pieces.sum(-1, keepdim=True)  # (B, 5, 1)
        ph = pieces @ h / count.clamp(min=1)  # (B, 5, d): mean state of each placeholder
        ph = torch.where(count > 0, ph, self.absent)
        keys = self.key(torch.cat([ph, pooled[:, None].expand_as(ph)], dim=-1))
        q = self.queries + self.slot  # (K, 5, d)
        pointer = torch.einsum("kjd,bid->bkji", q, keys) * self.scale
        return self.out(pooled), pointer


def joint_logprobs(skel_logits: torch.Tensor, pointer: torch.Tensor, n: int,
                   skel_ids: torch.Tensor) -> torch.Tensor:
    """``(B, K_n, n!)`` log-probabilities of (skeleton, order) over the skeletons
    ``skel_ids`` of arity ``n``: log p(skeleton) (softmax over those) + log p(order |
    skeleton) (softmax over the ``n!`` orders of the summed slot scores)."""
    P = torch.tensor(perms(n), dtype=torch.long)  # (n!, n)
    ptr = pointer[:, skel_ids][:, :, :n, :n]  # (B, K_n, n, n)
    j = torch.arange(n)
    scores = ptr[:, :, j[None, :], P].sum(-1)  # (B, K_n, n!)
    log_order = torch.log_softmax(scores, dim=-1)
    log_skel = torch.log_softmax(skel_logits[:, skel_ids], dim=-1)
    return log_skel[..., None] + log_order


def pieces_tensor(rows: Sequence[Sequence[Sequence[int]]], S: int) -> torch.Tensor:
    """``(B, 5, S)`` 0/1 weights of each placeholder's word pieces (positions past ``S``,
    cut off by the encoder, are dropped)."""
    out = torch.zeros((len(rows), len(SLOTS), S))
    for b, row in enumerate(rows):
        for i, pos in enumerate(row):
            keep = [p for p in pos if p < S]
            if keep:
                out[b, i, keep] = 1.0
    return out


def as_numpy(x: torch.Tensor) -> np.ndarray:
    return x.detach().cpu().numpy()


class StructuredTargets:
    """The skeleton inventory of a run (``skeletons``, and while training ``groups``: the
    pattern groups each skeleton was seen with) and each training pair's target cells."""

    def __init__(self, skeletons: Sequence[str], groups: Sequence[set[str]] | None = None
                 ) -> None:
        #: the distinct training skeletons (sorted)
        self.skeletons: tuple[str, ...] = tuple(skeletons)
        self.groups = list(groups) if groups is not None else [set() for _ in skeletons]
        self.arity = torch.tensor([arity(s) for s in self.skeletons], dtype=torch.long)
        self._cache: dict[tuple[str, str], bool] = {}
        self._targets: dict[tuple[str, str], list[tuple[int, int]]] = {}

    @classmethod
    def from_pairs(cls, formulas: Sequence[str], groups: Sequence[str]) -> StructuredTargets:
        """The skeletons of training formulas (with the pattern group of each pair)."""
        seen: dict[str, set[str]] = {}
        for f, g in zip(formulas, groups, strict=True):
            seen.setdefault(skeleton(f)[0], set()).add(g)
        names = sorted(seen)
        return cls(names, [seen[s] for s in names])

    def by_arity(self, n: int) -> torch.Tensor:
        return torch.nonzero(self.arity == n).flatten()

    def targets(self, formula: str, group: str) -> list[tuple[int, int]]:
        """(position among the arity's skeletons, perm index) cells equivalent to
        ``formula`` (memoized)."""
        key = (formula, group)
        if key not in self._targets:
            cells = skeleton_targets(formula, group, self.skeletons, self.groups, self._cache)
            n = arity(skeleton(formula)[0])
            local = {int(k): j for j, k in enumerate(self.by_arity(n))}
            self._targets[key] = [(local[k], p) for k, p in cells]
        return self._targets[key]

    def formula(self, n: int, cell: int) -> str:
        """The formula text of flat cell ``cell`` of the ``(K_n, n!)`` grid of arity ``n``."""
        ids = self.by_arity(n)
        k, p = divmod(cell, len(perms(n)))
        return instantiate(self.skeletons[int(ids[k])], perms(n)[p])


def _arity_groups(st: StructuredTargets, skel_logits: torch.Tensor, pointer: torch.Tensor,
                  n_props: Sequence[int]) -> Iterator[tuple[list[int], int, torch.Tensor]]:
    """Per arity ``n`` that has training skeletons: the batch rows of ``n`` placeholders and
    their joint log-probabilities ``(rows, skeletons * n!)`` over (skeleton, slot order)."""
    for n in sorted(set(n_props)):
        rows = [b for b, k in enumerate(n_props) if k == n]
        ids = st.by_arity(n)
        if len(ids):
            yield rows, n, joint_logprobs(skel_logits[rows], pointer[rows], n, ids).flatten(1)


def structured_loss(model: StructuredRanker, st: StructuredTargets, states: torch.Tensor,
                    pad: torch.Tensor, pieces: torch.Tensor, n_props: Sequence[int],
                    cells: Sequence[Sequence[tuple[int, int]]]) -> torch.Tensor:
    """Mean over the batch of −log Σ p(cell) over each row's target cells."""
    skel_logits, pointer = model(states, pad, pieces)
    losses = []
    for rows, n, logp in _arity_groups(st, skel_logits, pointer, n_props):
        mask = torch.zeros_like(logp, dtype=torch.bool)
        width = len(perms(n))
        for r, b in enumerate(rows):
            for k, p in cells[b]:
                mask[r, k * width + p] = True
        has = mask.any(-1)
        if has.any():
            ll = torch.logsumexp(logp.masked_fill(~mask, -1e9), dim=-1)
            losses.append(-ll[has])
    return torch.cat(losses).mean() if losses else skel_logits.sum() * 0.0


def structured_predict(model: StructuredRanker, st: StructuredTargets, states: torch.Tensor,
                       pad: torch.Tensor, pieces: torch.Tensor, n_props: Sequence[int],
                       keep: int = 4) -> list[list[tuple[str, float]]]:
    """For each row, the ``keep`` best formula texts with log-probabilities (a formula
    reached by several cells gets their summed probability); empty where no training
    skeleton has the row's arity."""
    with torch.no_grad():
        skel_logits, pointer = model(states, pad, pieces)
    out: list[list[tuple[str, float]]] = [[] for _ in n_props]
    for rows, n, logp in _arity_groups(st, skel_logits, pointer, n_props):
        top = torch.topk(logp, min(4 * keep, logp.shape[1]), dim=-1)
        for r, b in enumerate(rows):
            acc: dict[str, float] = {}
            for v, c in zip(top.values[r].tolist(), top.indices[r].tolist(), strict=True):
                f = st.formula(n, c)
                acc[f] = float(np.logaddexp(acc[f], v)) if f in acc else v
            out[b] = sorted(acc.items(), key=lambda t: -t[1])[:keep]
    return out
