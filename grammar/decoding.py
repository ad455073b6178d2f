"""Torch decoding helpers that apply a grammar mask before every softmax.

``model`` is any callable ``model(ids (B, t) long) -> logits (B, t, V)`` (or
``model(ids, context)`` when ``context`` is given: a tensor or tuple of tensors with leading
dimension B, repeated per beam by :func:`beam_search`). ``constraint`` is a
:class:`~ltlkit.grammar.constraint.GrammarConstraint` (or
:class:`~ltlkit.grammar.constraint.Unconstrained`, to see what the model emits unguided).
Every helper returns ids ``(B, L)`` long, ``<sos>`` first, ``<eos>`` then ``<pad>``, with
``L <= constraint.max_len``; decode rows with ``tokenizer.decode_batch``.

torch is imported inside the functions, so ``import ltlkit.grammar`` never imports it.

The grammar state (LALR stacks) stays on the host; the logits never leave the model's
device. Each step sends the rows' mask-row ids (B,) to the device, where the mask is one
gather from the constraint's cost table (copied there once, see
:meth:`~ltlkit.grammar.constraint.GrammarConstraint.cost_rows`), and brings the chosen ids
(B,) back to advance the stacks. Constraints without a cost table (``Unconstrained``, or
``reject`` filters decided on the host) copy their host mask over instead.
"""
from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from ltlkit.errors import ConfigError, MissingDependencyError

__all__ = ["LTLLogitsProcessor", "beam_search", "greedy_decode", "sample_decode"]


def _torch() -> Any:
    try:
        import torch
    except ImportError as err:  # pragma: no cover - torch is in the neural extra
        raise MissingDependencyError("torch", "neural") from err
    return torch


def _batch_of(context: Any, batch_size: int | None) -> int:
    if batch_size is not None:
        if isinstance(batch_size, bool) or not isinstance(batch_size, int) or batch_size < 1:
            raise ConfigError(f"batch_size must be a positive int, got {batch_size!r}")
        return batch_size
    if context is None:
        raise ConfigError("give batch_size, or a context whose first dimension is the batch")
    first = context[0] if isinstance(context, (tuple, list)) else context
    return int(first.shape[0])


def _expand(context: Any, k: int) -> Any:
    if context is None or k == 1:
        return context
    if isinstance(context, (tuple, list)):
        return type(context)(c.repeat_interleave(k, dim=0) for c in context)
    return context.repeat_interleave(k, dim=0)


def _last_logits(model: Callable, ids: Any, context: Any, vocab: int) -> Any:
    logits = model(ids) if context is None else model(ids, context)
    if logits.dim() != 3 or logits.shape[:2] != ids.shape or logits.shape[2] != vocab:
        raise ConfigError(f"model must return logits (B, t, V={vocab}) for ids {tuple(ids.shape)}"
                          f", got {tuple(logits.shape)}")
    return logits[:, -1, :].float()  # (B, V)


def _device(model: Any, device: Any) -> Any:
    torch = _torch()
    if device is not None:
        return torch.device(device)
    params = getattr(model, "parameters", None)
    if callable(params):
        for p in params():
            return p.device
    return torch.device("cpu")


class _DeviceMasks:
    """``constraint.mask(state)`` as a bool tensor (B, V) on ``device``: a gather from the
    cost table held there, or the host mask copied over where the constraint has none."""

    def __init__(self, constraint: Any, device: Any) -> None:
        self.constraint, self.device = constraint, device
        self._host: np.ndarray | None = None  # the cost table the device copy was made of
        self._table: Any = None  # (R + 1, V) int32 on device

    def __call__(self, state: Any) -> Any:
        torch = _torch()
        cost_rows = getattr(self.constraint, "cost_rows", None)
        got = cost_rows(state) if cost_rows is not None else None
        if got is None:
            return torch.from_numpy(self.constraint.mask(state)).to(self.device)
        rows, budget, costs = got
        if costs is not self._host:  # first step, or rows added by lazy evaluation
            self._host = costs
            self._table = torch.from_numpy(costs.astype(np.int32)).to(self.device)
        index = torch.from_numpy(rows).to(self.device, non_blocking=True)  # (B,)
        return self._table.index_select(0, index) <= budget  # (B, V)


def _run(model: Callable, constraint: Any, batch_size: int | None, context: Any, device: Any,
         choose: Callable[[Any], Any]) -> Any:
    """The shared left-to-right loop: ``choose(masked logits (B, V)) -> ids (B,)``."""
    torch = _torch()
    B = _batch_of(context, batch_size)
    dev = _device(model, device)
    tok = constraint.tokenizer
    state, masks = constraint.start(B), _DeviceMasks(constraint, dev)
    ids = torch.full((B, 1), tok.sos_id, dtype=torch.long, device=dev)  # (B, 1)
    with torch.no_grad():
        while not state.done.all() and ids.shape[1] < constraint.max_len:
            logits = _last_logits(model, ids, context, constraint.vocab_size)  # (B, V)
            allowed = masks(state)  # (B, V) on dev
            nxt = choose(logits.masked_fill(~allowed, float("-inf")))  # (B,)
            state = constraint.advance(state, nxt.cpu().numpy())  # the one copy back
            ids = torch.cat([ids, nxt[:, None]], dim=1)
    return ids


def greedy_decode(model: Callable, constraint: Any, batch_size: int | None = None, *,
                  context: Any = None, device: Any = None) -> Any:
    """Most likely allowed token at every step: ids (B, L)."""
    return _run(model, constraint, batch_size, context, device, lambda z: z.argmax(dim=-1))


def sample_decode(model: Callable, constraint: Any, batch_size: int | None = None, *,
                  temperature: float = 1.0, top_k: int | None = None, generator: Any = None,
                  context: Any = None, device: Any = None) -> Any:
    """Sample each token from softmax(masked logits / temperature), optionally among the
    ``top_k`` most likely allowed tokens only: ids (B, L)."""
    torch = _torch()
    if not temperature > 0:
        raise ConfigError(f"temperature must be > 0, got {temperature!r}")
    if top_k is not None and (isinstance(top_k, bool) or not isinstance(top_k, int)
                              or top_k < 1):
        raise ConfigError(f"top_k must be a positive int or None, got {top_k!r}")

    def choose(z: Any) -> Any:
        z = z / temperature
        if top_k is not None and top_k < z.shape[-1]:
            kth = z.topk(top_k, dim=-1).values[:, -1:]  # (B, 1)
            z = z.masked_fill(z < kth, float("-inf"))
        probs = torch.softmax(z, dim=-1)  # (B, V); masked tokens get probability 0
        return torch.multinomial(probs, 1, generator=generator)[:, 0]

    return _run(model, constraint, batch_size, context, device, choose)


def beam_search(model: Callable, constraint: Any, batch_size: int | None = None, *,
                beam_size: int = 4, length_penalty: float = 0.0, context: Any = None,
                device: Any = None, return_scores: bool = False) -> Any:
    """Beam search over allowed tokens: the best of ``beam_size`` beams per row, ids (B, L)
    (and, with ``return_scores``, their scores (B,): summed log-probabilities divided by
    ``length ** length_penalty``)."""
    torch = _torch()
    if isinstance(beam_size, bool) or not isinstance(beam_size, int) or beam_size < 1:
        raise ConfigError(f"beam_size must be a positive int, got {beam_size!r}")
    B, K = _batch_of(context, batch_size), beam_size
    dev, tok = _device(model, device), constraint.tokenizer
    ctx = _expand(context, K)
    state, masks = constraint.start(B * K), _DeviceMasks(constraint, dev)
    ids = torch.full((B * K, 1), tok.sos_id, dtype=torch.long, device=dev)  # (B*K, 1)
    scores = torch.full((B, K), float("-inf"), device=dev)
    scores[:, 0] = 0.0  # all beams start equal: expand only the first
    base = (torch.arange(B, device=dev) * K)[:, None]  # (B, 1)
    with torch.no_grad():
        while not state.done.all() and ids.shape[1] < constraint.max_len:
            logits = _last_logits(model, ids, ctx, constraint.vocab_size)  # (B*K, V)
            allowed = masks(state)  # (B*K, V) on dev
            logp = torch.log_softmax(logits.masked_fill(~allowed, float("-inf")), dim=-1)
            V = logp.shape[-1]
            cand = (scores.reshape(B * K, 1) + logp).reshape(B, K * V)  # (B, K*V)
            top, idx = cand.topk(K, dim=-1)  # (B, K)
            dead = torch.isinf(top)  # fewer than K allowed continuations: copy the best
            idx = torch.where(dead, idx[:, :1].expand(-1, K), idx)
            rows = (base + idx // V).reshape(-1)  # (B*K,)
            nxt = (idx % V).reshape(-1)
            back = torch.stack([rows, nxt]).cpu().numpy()  # (2, B*K): one copy back
            state = constraint.advance(state.select(back[0]), back[1])
            ids = torch.cat([ids[rows], nxt[:, None]], dim=1)
            scores = top
    lengths = (ids != tok.pad_id).sum(dim=1).reshape(B, K).float()
    final = scores / lengths.pow(length_penalty) if length_penalty else scores
    best = final.argmax(dim=1)  # (B,)
    out = ids.reshape(B, K, -1)[torch.arange(B, device=dev), best]  # (B, L)
    return (out, final[torch.arange(B, device=dev), best]) if return_scores else out


class LTLLogitsProcessor:
    """A ``transformers`` logits processor that lets a Hugging Face model generate only valid
    LTL (``model.generate(..., logits_processor=LogitsProcessorList([proc]))``).

    ``token_ids[i]`` is the model's token id for LTL token ``i`` (default: the same ids).
    The prompt stands for ``<sos>``: the LTL prefix of a row is ``<sos>`` followed by its
    tokens after the first ``prompt_length`` (default: the length at the first call). Pass
    ``pad_token_id=token_ids[pad_id]`` and ``eos_token_id=token_ids[eos_id]`` to ``generate``
    and ``max_new_tokens <= constraint.max_len - 1``. Use one processor per ``generate`` call.
    Rows are tracked incrementally, also across beam reordering (matched by prefix).
    """

    def __init__(self, constraint: Any, *, token_ids: Sequence[int] | None = None,
                 prompt_length: int | None = None) -> None:
        V = constraint.vocab_size
        ids = list(range(V)) if token_ids is None else [int(i) for i in token_ids]
        if len(ids) != V or len(set(ids)) != V:
            raise ConfigError(f"token_ids must give {V} distinct model ids, got {len(ids)}")
        self.constraint, self.token_ids, self.prompt_length = constraint, ids, prompt_length
        self._to_ltl = np.full(max(ids) + 1, -1, dtype=np.int64)  # model id -> LTL id
        self._to_ltl[ids] = np.arange(V)
        self._state: Any = None
        self._last: Any = None  # the rows' generated ids (B, n) at the last call, on device
        self._masks: _DeviceMasks | None = None
        self._cols: Any = None  # token_ids as a tensor on the scores' device

    def reset(self) -> None:
        """Forget the rows seen so far (before reusing the processor)."""
        self._state, self._last, self.prompt_length = None, None, None

    def _ltl(self, model_ids: np.ndarray) -> np.ndarray:
        """LTL ids of model ids (any shape)."""
        bad = (model_ids < 0) | (model_ids >= len(self._to_ltl))
        out = self._to_ltl[np.where(bad, 0, model_ids)]
        bad |= out < 0
        if bad.any():
            raise ConfigError(f"model token {int(model_ids[bad].flat[0])} has no LTL token; pass "
                              "token_ids and generate(pad_token_id=..., eos_token_id=...)")
        return out

    def _states(self, gen: Any) -> Any:
        """The constraint state of every generated row, ``gen`` (B, n) on device. Rows that
        kept their order since the last call (greedy, sampling) advance by the last column
        alone (B ids to the host); reordered rows (beam search) are matched by prefix; else
        the rows are replayed from ``<sos>``."""
        torch, c, last = _torch(), self.constraint, self._last
        B, n = gen.shape
        state = None
        if self._state is not None and last is not None and n >= 1 and last.shape[1] == n - 1:
            if last.shape[0] == B and torch.equal(gen[:, :-1], last):
                state = c.advance(self._state, self._ltl(gen[:, -1].cpu().numpy()))
            else:
                rows, prev = gen.cpu().numpy(), last.cpu().numpy()
                where = {tuple(r): b for b, r in enumerate(prev.tolist())}
                keys = [tuple(r) for r in rows[:, :-1].tolist()]
                if all(k in where for k in keys):
                    parents = self._state.select([where[k] for k in keys])
                    state = c.advance(parents, self._ltl(rows[:, -1]))
        if state is None:
            rows = self._ltl(gen.cpu().numpy())
            state = c.start(B)
            for j in range(n):
                state = c.advance(state, rows[:, j])
        self._state, self._last = state, gen.clone()
        return state

    def __call__(self, input_ids: Any, scores: Any) -> Any:
        """Mask ``scores`` (B, V_model) for ``input_ids`` (B, T): disallowed tokens -> -inf."""
        torch = _torch()
        if self.prompt_length is None:
            self.prompt_length = int(input_ids.shape[1])
        if self._masks is None or self._masks.device != scores.device:
            self._masks = _DeviceMasks(self.constraint, scores.device)
            self._cols = torch.tensor(self.token_ids, device=scores.device)
        gen = input_ids[:, self.prompt_length:].detach()  # (B, n), stays on device
        allowed = self._masks(self._states(gen))  # (B, V) on device
        cols = self._cols
        out = torch.full_like(scores, float("-inf"))
        out[:, cols] = scores[:, cols].masked_fill(~allowed, float("-inf"))
        return out
