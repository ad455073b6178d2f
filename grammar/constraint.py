"""Grammar-constrained decoding: which LTL tokens may come next.

``GrammarConstraint(tokenizer, max_len)`` steps the LALR(1) table of ``ltl.lark`` (read from
Lark, see :mod:`ltlkit.grammar._lalr`) along each prefix and masks every token that would
leave the prefix impossible to complete into a formula within ``max_len`` tokens. ``max_len``
counts the whole sequence, ``<sos>`` and ``<eos>`` included, so a decoded row always fits a
``(B, max_len)`` tensor.

>>> from ltlkit.grammar import LTLTokenizer
>>> c = GrammarConstraint(LTLTokenizer(["a", "b"]), max_len=8)
>>> s = c.start(2)
>>> s = c.advance(s, [c.tokenizer.token_to_id["G"], c.tokenizer.token_to_id["a"]])
>>> [c.tokenizer.vocab[i] for i in c.mask(s)[0].nonzero()[0]][:4]   # after "G": operands
['!', 'X', 'F', 'G']

Two forms: ``mask(ids)`` for ``(B, t)`` prefixes starting with ``<sos>`` (replays them), and
the incremental ``state = start(B)``, ``mask(state)``, ``state = advance(state, next_ids)``
whose cost per step does not grow with the prefix (amortized: LALR reductions pop what
earlier steps pushed). Masks are memoized per parser-stack signature and gathered for the
whole batch with numpy.
"""
from __future__ import annotations

import functools
import logging
import os
import sys
from collections.abc import Sequence
from typing import Any, Literal

import numpy as np

from ltlkit.errors import ConfigError, FormulaError, FormulaSyntaxError
from ltlkit.formula import parse
from ltlkit.grammar import _mask_cache, _stepping
from ltlkit.grammar._closure import close
from ltlkit.grammar._lalr import INF, LalrTables, SignatureTable
from ltlkit.grammar._state import DecodeState, Unconstrained, _as_numpy, _History
from ltlkit.grammar.tokenizer import LTLTokenizer

__all__ = ["DecodeState", "GrammarConstraint", "Unconstrained"]

log = logging.getLogger(__name__)

Reject = Literal["unsatisfiable", "valid"]
Engine = Literal["auto", "numpy", "compiled"]


@functools.cache
def _tables() -> LalrTables:
    from ltlkit.grammar.parser import lalr_parser

    return LalrTables.from_lark(lalr_parser())


#: engine="auto" loads the compiled kernels after this many sequence-tokens (open rows per
#: step, summed over the process's constraints), half as many when numba is already imported;
#: before, the numpy path. The break-even measured by benchmarks/masks.py: loading the kernels
#: costs 1.2 s (numba's import 0.55 s, its on-disk cache 0.65 s) and saves about 1.1 us per
#: sequence-token, so about a million sequence-tokens pay it back
AUTO_COMPILED_TOKENS = 1_000_000
_auto_tokens = 0


def _numba_available() -> bool:
    """True when numba can be imported (without importing it)."""
    return "numba" in sys.modules or _numba_installed()


@functools.cache
def _numba_installed() -> bool:
    import importlib.util

    return importlib.util.find_spec("numba") is not None


_TABLES: dict[tuple[frozenset, int], SignatureTable] = {}


def _signatures(available: frozenset, cap: int, *, fresh: bool = False,
                disk: Any = None) -> SignatureTable:
    """The signature table shared by constraints with the same terminals and length cap:
    the one in this process, else ``disk()`` (the disk cache's, or None), else a new one."""
    key = (available, cap)
    if fresh or key not in _TABLES:
        table = disk() if disk is not None else None
        _TABLES[key] = table or SignatureTable(_tables(), set(available), cap)
    return _TABLES[key]


class GrammarConstraint:
    """Boolean masks ``(B, V)`` of the tokens that keep each prefix completable to a valid
    formula of at most ``max_len`` tokens (``<sos>`` and ``<eos>`` included).

    ``<eos>`` is allowed exactly when the prefix is a complete formula; after ``<eos>`` only
    ``<pad>``. ``aps`` restricts the propositions to a subset of the tokenizer's. ``reject``
    adds semantic filters at ``<eos>``: ``"unsatisfiable"`` (Spot finds the formula equivalent
    to false) and/or ``"valid"`` (equivalent to true), under ``semantics``. The filters are
    soft at the budget's edge: when a rejected formula has no alternative left within
    ``max_len`` its ``<eos>`` stays allowed, so decoding always ends with a valid formula.
    ``cache_size`` bounds the memoized parser stacks; past it, :meth:`start` clears them.
    ``precompute`` (default) evaluates every reachable stack signature at construction
    (:meth:`precompute`), so decoding only looks masks up; :attr:`misses` counts the
    signatures evaluated lazily since. With ``cache_dir`` (default ``$LTLKIT_CACHE_DIR/masks``
    when that variable is set, else none) the precomputed table is read from and written to
    an on-disk cache keyed by the grammar, the vocabulary and ``max_len``
    (:mod:`ltlkit.grammar._mask_cache`), so the build is paid once per machine.
    ``engine`` picks how :meth:`mask` and :meth:`advance` run on a :class:`DecodeState`:
    ``"compiled"`` (numba kernels over the same tables, :mod:`ltlkit.grammar._mask_numba`;
    identical masks and states), ``"numpy"``, or ``"auto"`` (numpy for the first
    :data:`AUTO_COMPILED_TOKENS` sequence-tokens of a process, the measured break-even of
    loading numba; half as many when numba is already imported; compiled after). A
    signature the table lacks or an illegal token sends that step to the numpy path, which
    evaluates it or raises.
    """

    def __init__(self, tokenizer: LTLTokenizer, max_len: int, *,
                 aps: Sequence[str] | None = None, reject: Sequence[Reject] = (),
                 semantics: Literal["finite", "infinite"] = "finite",
                 cache_size: int = 1_000_000, precompute: bool = True,
                 cache_dir: str | os.PathLike[str] | None = None,
                 engine: Engine = "auto") -> None:
        if not isinstance(tokenizer, LTLTokenizer):
            raise ConfigError(f"tokenizer must be an LTLTokenizer, got {type(tokenizer).__name__}")
        if isinstance(max_len, bool) or not isinstance(max_len, int) or max_len < 3:
            raise ConfigError(f"max_len must be an int >= 3 (<sos>, one token, <eos>), got "
                              f"{max_len!r}")
        bad = [r for r in reject if r not in ("unsatisfiable", "valid")]
        if bad or isinstance(reject, str):
            raise ConfigError(f"reject takes 'unsatisfiable' and/or 'valid', got {reject!r}")
        if semantics not in ("finite", "infinite"):
            raise ConfigError(f"semantics must be 'finite' or 'infinite', got {semantics!r}")
        if engine not in ("auto", "numpy", "compiled"):
            raise ConfigError(f"engine must be 'auto', 'numpy' or 'compiled', got {engine!r}")
        self.engine = engine
        self._kernels: Any = None  # the compiled module, loaded on first use
        self.tokenizer, self.max_len = tokenizer, max_len
        self.reject, self.semantics = tuple(reject), semantics
        self.cache_size = int(cache_size)
        self.aps = tuple(tokenizer.aps if aps is None else aps)
        unknown = sorted(set(self.aps) - set(tokenizer.aps))
        if unknown:
            raise ConfigError(f"aps not in the tokenizer's vocabulary: {', '.join(unknown)}")
        V = tokenizer.vocab_size
        self._allowed = np.zeros(V, dtype=bool)  # (V,) tokens this constraint may emit
        for i, term in enumerate(tokenizer.terminals):
            if term is not None:
                self._allowed[i] = True
        ap_ids = tokenizer.ap_ids
        for ap in set(tokenizer.aps) - set(self.aps):
            self._allowed[ap_ids[ap]] = False
        self._available = {tokenizer.terminals[i] for i in np.flatnonzero(self._allowed)}
        self._verdicts: dict[str, bool] = {}
        self._precompute, self._closed_rows = bool(precompute), 0
        self._cache_dir = cache_dir
        self._reset(fresh=False)
        shortest = int(self._store.completions()[self._store.root_row])
        if shortest + 2 > max_len:
            raise ConfigError(f"max_len={max_len} is too short: the shortest formula needs "
                              f"{shortest} tokens plus <sos> and <eos>")
        if self._precompute:
            self.precompute()

    def precompute(self) -> bool:
        """Evaluate every stack signature a decode within ``max_len`` can reach (breadth
        first over (stack, token) transitions; shared by constraints with the same terminals
        and ``max_len``, so done once per process). True when the closure completed; False
        when it stopped at its size limit and the rest stays lazy."""
        store = self._store
        if store.closed is None:
            store.closed = close(store, store.start_state, self.max_len)
            self._to_disk(replace=True)
        elif store.tables is not None:
            self._to_disk(replace=False)  # closed in this process: write it if missing
        self._closed_rows = store.n_rows
        self._sync()
        return store.closed

    def _disk_key(self) -> tuple[Any, str, frozenset[str], tuple[str, ...]] | None:
        from ltlkit.grammar.parser import grammar_text

        folder = _mask_cache.cache_folder(self._cache_dir)
        if folder is None:
            return None
        vocab = tuple(self.tokenizer.vocab[i] for i in np.flatnonzero(self._allowed))
        return folder, grammar_text(), frozenset(self._available), vocab

    def _from_disk(self) -> SignatureTable | None:
        """The closed table in the disk cache, if one is there and sound (see
        :mod:`ltlkit.grammar._mask_cache`); a hit imports nothing and runs no Lark."""
        key = self._disk_key()
        if key is None:
            return None
        folder, grammar, available, vocab = key
        return _mask_cache.cached_table(folder, grammar, available, self.max_len, vocab,
                                        _tables)

    def _to_disk(self, *, replace: bool) -> None:
        """Save a completed closure to the disk cache (when one is configured; an existing
        file is replaced only with ``replace``, after a closure that a damaged file caused)."""
        key = self._disk_key()
        if key is None or not self._store.closed:
            return
        folder, grammar, available, vocab = key
        path = _mask_cache.cache_path(folder, grammar, available, self.max_len, vocab)
        if not replace and path.is_file():
            return
        try:
            _mask_cache.save(path, self._store, grammar, available, self.max_len, vocab)
        except OSError as exc:
            log.warning("mask cache %s: cannot write (%s)", path, exc)

    @property
    def misses(self) -> int:
        """Stack signatures evaluated lazily during decoding (not precomputed), counted on
        the signature table this constraint shares."""
        return self._store.misses

    def _reset(self, *, fresh: bool) -> None:
        key = (frozenset(self._available), self.max_len)
        self._store = _signatures(*key, fresh=fresh,
                                  disk=self._from_disk if self._precompute else None)
        terminals = self._store.terminals
        missing = sorted(self._available - set(terminals))
        if missing:
            raise ConfigError(f"tokenizer terminals not in ltl.lark: {', '.join(missing)}")
        tix = {t: i for i, t in enumerate(terminals)}
        self._tok_term = np.array([tix.get(t, len(tix)) if self._allowed[i] else len(tix)
                                   for i, t in enumerate(self.tokenizer.terminals)],
                                  dtype=np.int64)  # (V,) terminal column, len(tix) = never
        self._rows = 0  # mask rows of the store that the tables below cover
        self._need: np.ndarray | None = None  # (R, V) int64 for the kernels: see _tok_need
        self._accept = np.zeros(0, dtype=bool)  # (R,)
        self._costs = self._cost_table(np.zeros((0, len(terminals)), dtype=np.int64),
                                       self._accept)  # (R + 1, V)

    def _sync(self) -> None:
        """Extend the mask tables to the rows the store has evaluated so far."""
        store, have = self._store, self._rows
        if store.n_rows == have:
            return
        new, accept = store.rows_from(have)  # (r, n_terms), (r,)
        costs = self._cost_table(new, accept)
        if have:
            costs = np.concatenate([self._costs[:have], costs])
            accept = np.concatenate([self._accept, accept])
        self._costs, self._accept, self._rows = costs, accept, store.n_rows

    @property
    def _tok_need(self) -> np.ndarray:
        """(R, V) int64: the formula tokens each token needs after it in mask row ``r``
        (``INF`` for tokens this constraint never emits), as the compiled kernels read it;
        computed on their first use and again when rows were added."""
        if self._need is None or self._need.shape[0] != self._rows:
            new, _ = self._store.rows_from(0)
            need = np.take(new[:self._rows], self._tok_term, axis=1, mode="clip")
            need = need.astype(np.int64)
            need[:, self._tok_term == self._store.n_terms] = INF
            self._need = need
        return self._need

    def _cost_table(self, need: np.ndarray, accept: np.ndarray) -> np.ndarray:
        """(R + 1, V) from mask rows ``need`` (R, n_terms) and ``accept`` (R,): the formula
        tokens each token needs after it in mask row ``r`` (``<eos>`` 0 where the row
        accepts), and a last row for finished rows (``rows`` -1) where only ``<pad>`` costs
        0: a token is allowed when its cost <= the budget left. Costs past every budget
        (and of tokens this constraint never emits) are stored as ``max_len``, in the
        narrowest integer type (the mask is a gather of B rows of it)."""
        tok, R = self.tokenizer, need.shape[0]
        never = self.max_len  # more than any budget (<= max_len - 2): a narrow dtype holds it
        dtype = np.int8 if never < 127 else np.int16 if never < 32767 else np.int64
        costs = np.empty((R + 1, tok.vocab_size), dtype=dtype)
        gathered = np.take(need, self._tok_term, axis=1, mode="clip")  # (R, V)
        np.minimum(gathered, np.asarray(never, dtype=np.promote_types(dtype, need.dtype)),
                   out=costs[:R], casting="unsafe")
        costs[:R, self._tok_term == self._store.n_terms] = never
        costs[R] = never
        costs[:R, tok.eos_id] = np.where(accept, 0, never)
        costs[R, tok.pad_id] = 0
        return costs

    @property
    def vocab_size(self) -> int:
        """V."""
        return self.tokenizer.vocab_size

    def shortest_completion(self, state: DecodeState) -> np.ndarray:
        """(B,) fewest formula tokens each row still needs before ``<eos>`` (0 when done)."""
        self._check(state)
        comp = self._store.completions()
        return np.where(state.done, 0, comp[np.maximum(state.rows, 0)])

    # -- incremental form --------------------------------------------------------------------
    def start(self, batch_size: int) -> DecodeState:
        """B rows holding just ``<sos>``."""
        if isinstance(batch_size, bool) or not isinstance(batch_size, int) or batch_size < 1:
            raise ConfigError(f"batch_size must be a positive int, got {batch_size!r}")
        if self._store.n_rows > self.cache_size:
            log.info("constraint cache past %d signatures: cleared", self.cache_size)
            self._reset(fresh=True)
            if self._precompute and self.cache_size >= self._closed_rows:  # else: clear again
                self.precompute()
        table, sos, B = self._store, self.tokenizer.sos_id, batch_size
        pad = table.depth  # columns below the bottom: the sentinel state, summary 0
        states = np.full((B, pad + self.max_len + 1), table.bottom, dtype=np.int64)  # (B, C)
        sids, ctx = np.zeros_like(states), np.zeros_like(states)  # below the start: all 0
        states[:, pad], sids[:, pad] = table.start_state, table.root_sid
        history = _History(None, np.full(B, sos, dtype=np.int64), None)
        return DecodeState(states, sids, ctx, np.full(B, pad, dtype=np.int64),
                           np.full(B, table.root_row, dtype=np.int64),
                           np.zeros(B, dtype=bool), 1, history, table)

    def _check(self, state: DecodeState) -> None:
        if not isinstance(state, DecodeState):
            raise ConfigError(f"expected a DecodeState from start(), got {type(state).__name__}")
        if state.table is not self._store:
            raise ConfigError("this state comes from another constraint or predates a cache "
                              "reset; start() a new one")

    def mask(self, x: Any) -> Any:
        """Allowed next tokens: (B, V) bool.

        ``x`` is a :class:`DecodeState` (numpy result) or ids (B, t) starting with ``<sos>``
        (numpy, list or torch; a torch tensor gives a torch tensor on its device).
        """
        if isinstance(x, DecodeState):
            return self._mask(x)
        ids = _as_numpy(x, 2, "ids")
        state = self.start(ids.shape[0])
        if ids.shape[1] == 0 or (ids[:, 0] != self.tokenizer.sos_id).any():
            raise FormulaError("every row of ids must start with <sos>")
        for j in range(1, ids.shape[1]):
            state = self.advance(state, ids[:, j])
        out = self._mask(state)
        if hasattr(x, "detach"):
            import torch

            return torch.from_numpy(out).to(x.device)
        return out

    def _compiled(self, tokens: int = 0) -> Any:
        """The compiled kernels module, or None for the numpy path. ``auto`` counts the
        sequence-tokens (open rows per step) stepped in this process and loads the kernels
        (numba's import and cache, about a second) past :data:`AUTO_COMPILED_TOKENS` (half
        that when numba is imported anyway), so a job too small to pay it back never does."""
        global _auto_tokens
        if self._kernels is None:
            if self.engine == "auto":  # numba's availability is probed only when it is due
                _auto_tokens += tokens
                needed = AUTO_COMPILED_TOKENS // (2 if "numba" in sys.modules else 1)
                if _auto_tokens < needed:
                    return None
            if self.engine == "numpy" or not _numba_available():
                if self.engine == "compiled":
                    raise ConfigError("engine='compiled' needs numba, which is not installed")
                self._kernels = False
            if self._kernels is None:
                from ltlkit.grammar import _mask_numba

                self._kernels = _mask_numba
        return self._kernels or None

    def _mask(self, state: DecodeState) -> np.ndarray:
        self._check(state)
        self._sync()
        tok = self.tokenizer
        remaining = self.max_len - 1 - state.length  # formula tokens left before <eos>
        kernels = self._compiled(state.batch_size - int(np.count_nonzero(state.done)))
        if kernels is not None:
            out = np.empty((state.batch_size, tok.vocab_size), dtype=bool)
            kernels.mask(state.rows, state.done, self._tok_need, self._accept, remaining,
                         state.length < self.max_len, tok.eos_id, tok.pad_id, out)
            if self.reject:
                self._filter(state, out)
            return out
        # (B, V); rows -1: the last row (``take`` gathers rows faster than indexing)
        out = self._costs.take(state.rows, axis=0) <= max(remaining, 0)
        if remaining < 0:  # past max_len: nothing but <pad> after <eos>
            out[~state.done] = False
        if self.reject:
            self._filter(state, out)
        return out

    def cost_rows(self, state: DecodeState) -> tuple[np.ndarray, int, np.ndarray] | None:
        """``(rows (B,), budget, costs (R + 1, V))`` with ``mask(state) == costs[rows] <=
        budget`` exactly, for computing masks where the logits are (the torch helpers keep
        ``costs`` on the device and send only ``rows``); None where the mask needs the host
        (``reject`` filters, or past ``max_len``). ``costs`` is replaced, never changed in
        place, when lazily evaluated signatures add rows."""
        self._check(state)
        self._sync()
        budget = self.max_len - 1 - state.length
        if self.reject or budget < 0:
            return None
        return state.rows % len(self._costs), budget, self._costs

    def _filter(self, state: DecodeState, out: np.ndarray) -> None:
        """Semantic filters at <eos> (in place), soft where nothing else is left."""
        eos = self.tokenizer.eos_id
        for b in np.flatnonzero(out[:, eos] & ~state.done):
            text = self.tokenizer.decode_text(state.ids(b))
            ok = self._verdicts.get(text)
            if ok is None:
                ok = self._judge(text)
                if len(self._verdicts) > 100_000:
                    self._verdicts.clear()
                self._verdicts[text] = ok
            if not ok and out[b].sum() > 1:
                out[b, eos] = False

    def _judge(self, text: str) -> bool:
        f = parse(text)
        if "unsatisfiable" in self.reject and f.equivalent("false", semantics=self.semantics):
            return False
        return not ("valid" in self.reject and f.equivalent("true", semantics=self.semantics))

    def advance(self, state: DecodeState, next_ids: Any) -> DecodeState:
        """``state`` with ``next_ids`` (B,) appended; raises FormulaSyntaxError for a token
        the mask forbids (``<pad>`` is the only token after ``<eos>``)."""
        self._check(state)
        self._sync()
        nxt = _as_numpy(next_ids, 1, "next_ids")
        B, tok = state.batch_size, self.tokenizer
        if nxt.shape[0] != B:
            raise ConfigError(f"next_ids has {nxt.shape[0]} entries for {B} rows")
        kernels = self._compiled()
        if kernels is not None:
            done_state = self._advance_compiled(kernels, state, nxt)
            if done_state is not None:
                return done_state
        try:
            if nxt.min(initial=0) < 0:  # a negative id would wrap around in the gather
                cost = None
            else:
                cost = self._costs[state.rows, nxt]  # (B,); an id too large fails here
        except IndexError:
            cost = None
        if cost is None:
            raise FormulaError(f"token ids must lie in [0, {tok.vocab_size}), got {nxt}")
        done = state.done
        # <eos> is legal wherever the row accepts (its cost is 0), other tokens within budget
        budget = max(self.max_len - 1 - state.length, 0)
        if cost.max(initial=0) > budget:
            self._illegal(state, nxt, int(np.flatnonzero(cost > budget)[0]))
        is_eos = nxt == tok.eos_id
        new_done = done | is_eos
        states, sids, top = state.states.copy(), state.sids.copy(), state.top.copy()
        ctx, new_rows = state.ctx.copy(), np.full(B, -1, dtype=np.int64)  # -1: finished
        step = np.flatnonzero(~new_done)
        if len(step):
            top[step], new_rows[step] = _stepping.step(self._store, states, sids, ctx, step,
                                                       top[step], self._tok_term[nxt[step]])
        return DecodeState(states, sids, ctx, top, new_rows, new_done, state.length + 1,
                           _History(state.history, nxt, None), state.table)

    def _advance_compiled(self, kernels: Any, state: DecodeState,
                          nxt: np.ndarray) -> DecodeState | None:
        """:meth:`advance` by the compiled kernel; None when it stopped (an illegal token, a
        signature not in the table), leaving the step to the numpy path."""
        store, tok = self._store, self.tokenizer
        keys, vals, _, shift = store.sorted_keys()
        states, sids, top = state.states.copy(), state.sids.copy(), state.top.copy()
        ctx, rows, done = state.ctx.copy(), state.rows.copy(), state.done.copy()
        nxt = np.ascontiguousarray(nxt)
        code = kernels.advance(states, sids, ctx, top, rows, done, nxt,
                               self.max_len - 1 - state.length, self._tok_term, self._tok_need,
                               self._accept, store.chain_state_flat, store.chain_code_flat,
                               store.goto_flat, store.rule_size, store.rule_origin,
                               store.ctx_mask, shift, shift // store.depth, keys, vals,
                               store.chain_state.shape[1], store.chain_state.shape[2],
                               store.goto.shape[1], tok.eos_id, tok.pad_id, tok.vocab_size)
        if code != -1:
            return None
        return DecodeState(states, sids, ctx, top, rows, done, state.length + 1,
                           _History(state.history, nxt, None), state.table)

    def _illegal(self, state: DecodeState, nxt: np.ndarray, b: int) -> None:
        tok = self.tokenizer
        text = " ".join(tok.vocab[i] for i in state.ids(b)[1:] if i != tok.pad_id)
        word = tok.vocab[int(nxt[b])]
        if state.length + 1 > self.max_len and not state.done[b]:
            why = f"the sequence would exceed max_len={self.max_len}"
        elif state.done[b]:
            why = "only <pad> may follow <eos>"
        elif int(nxt[b]) == tok.eos_id:
            why = "the formula is not complete"
        elif not self._allowed[int(nxt[b])]:
            why = "the token is not in this constraint's vocabulary"
        else:
            why = (f"no formula of at most {self.max_len} tokens continues that way"
                   if self._grammar_accepts(state.ids(b)[1:], tok.terminals[int(nxt[b])])
                   else "the grammar does not allow it")
        raise FormulaSyntaxError(f"row {b}: token {word!r} not allowed after {text!r}: {why}",
                                 text=text + " " + word, column=len(text) + 2)


    def _grammar_accepts(self, ids: list[int], terminal: str | None) -> bool:
        """Lark's own answer (error messages only): may ``terminal`` follow ``ids``?"""
        from lark.lexer import Token

        from ltlkit.grammar.parser import lalr_parser

        ip = lalr_parser().parse_interactive("")
        for i in ids:
            ip.feed_token(Token(self.tokenizer.terminals[i], self.tokenizer.vocab[i]))
        return terminal in ip.accepts()
