"""Decoding state shared by the constraint and the decoding helpers, and the grammar-free
``Unconstrained`` mask (private module; the public names are re-exported by
:mod:`ltlkit.grammar.constraint`)."""
from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from ltlkit.errors import ConfigError

if TYPE_CHECKING:  # pragma: no cover
    from ltlkit.grammar.tokenizer import LTLTokenizer

__all__ = ["DecodeState", "Unconstrained"]


class _History:
    """Tokens of a batch, one level per step: ``tokens`` (B,) appended, or ``origin`` (B,)
    the rows of the previous level in a new order. O(1) Python objects per step."""

    __slots__ = ("origin", "prev", "tokens")

    def __init__(self, prev: _History | None, tokens: np.ndarray | None,
                 origin: np.ndarray | None) -> None:
        self.prev, self.tokens, self.origin = prev, tokens, origin

    def row(self, b: int) -> list[int]:
        out: list[int] = []
        level: _History | None = self
        while level is not None:
            if level.tokens is not None:
                out.append(int(level.tokens[b]))
            if level.origin is not None:
                b = int(level.origin[b])
            level = level.prev
        return out[::-1]


def _as_numpy(x: Any, ndim: int, what: str) -> np.ndarray:
    if hasattr(x, "detach"):  # torch tensor (torch is never imported here)
        x = x.detach().cpu().numpy()
    arr = np.asarray(x, dtype=np.int64)
    if arr.ndim != ndim:
        raise ConfigError(f"{what} must be {ndim}-D, got shape {arr.shape}")
    return arr


@dataclass(frozen=True)
class DecodeState:
    """Where each of B decoding rows stands; treat as opaque and immutable.

    ``states`` and ``sids`` (B, C): each row's LALR stack (states, and summary ids of the
    positions), ``ctx`` (B, C) the summary ids of the positions below each position packed
    into one integer (its signature's context, as the signature keys pack it), ``top`` (B,)
    the column of the top, ``rows`` (B,) the mask row of the top (-1 once a row emitted
    ``<eos>``), ``done`` (B,) bool, ``length`` tokens so far (``<sos>`` included);
    ``history`` reads rows back (:meth:`ids`); ``table`` the signature table the rows refer
    to.
    """

    states: np.ndarray
    sids: np.ndarray
    ctx: np.ndarray
    top: np.ndarray
    rows: np.ndarray
    done: np.ndarray
    length: int
    history: _History
    table: object

    @property
    def batch_size(self) -> int:
        """B."""
        return int(self.rows.shape[0])

    def select(self, index: Any) -> DecodeState:
        """The rows ``index`` (B',) in that order (beam search reorders with this)."""
        idx = _as_numpy(index, 1, "index")
        return DecodeState(self.states[idx], self.sids[idx], self.ctx[idx], self.top[idx],
                           self.rows[idx], self.done[idx], self.length,
                           _History(self.history, None, idx), self.table)

    def ids(self, b: int) -> list[int]:
        """Row ``b`` so far, ``<sos>`` first."""
        return self.history.row(b)


class Unconstrained:
    """The same interface with no grammar: any formula token, ``<eos>`` after at least one
    token, ``<eos>`` forced at ``max_len``. For showing what a model emits unguided."""

    def __init__(self, tokenizer: LTLTokenizer, max_len: int) -> None:
        if not isinstance(max_len, int) or max_len < 3:
            raise ConfigError(f"max_len must be an int >= 3, got {max_len!r}")
        self.tokenizer, self.max_len = tokenizer, max_len
        self._free = np.array([t is not None for t in tokenizer.terminals])  # (V,)

    @property
    def vocab_size(self) -> int:
        """V."""
        return self.tokenizer.vocab_size

    def start(self, batch_size: int) -> DecodeState:
        """B rows holding just ``<sos>``."""
        history = _History(None, np.full(batch_size, self.tokenizer.sos_id, dtype=np.int64), None)
        zeros = np.zeros(batch_size, dtype=np.int64)
        return DecodeState(zeros[:, None], zeros[:, None], zeros[:, None], zeros, zeros,
                           np.zeros(batch_size, dtype=bool), 1, history, None)

    def mask(self, state: DecodeState) -> np.ndarray:
        """(B, V) bool: formula tokens and <eos> while room is left, <pad> after <eos>."""
        tok = self.tokenizer
        out = np.tile(self._free, (state.batch_size, 1))  # (B, V)
        if state.length >= self.max_len - 1:
            out[:] = False
        out[:, tok.eos_id] = state.length > 1
        out[state.done] = False
        out[state.done, tok.pad_id] = True
        return out

    def advance(self, state: DecodeState, next_ids: Any) -> DecodeState:
        """``state`` with ``next_ids`` (B,) appended."""
        nxt = _as_numpy(next_ids, 1, "next_ids")
        done = state.done | (nxt == self.tokenizer.eos_id)
        return DecodeState(state.states, state.sids, state.ctx, state.top, state.rows, done,
                           state.length + 1, _History(state.history, nxt, None), None)
