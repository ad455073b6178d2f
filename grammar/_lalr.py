"""LALR(1) tables read from a Lark parser, and per-signature mask rows over them.

Private helper of :mod:`ltlkit.grammar.constraint`. Lark's own analysis is re-run on the
grammar (same tables, same conflict resolution) to recover the LR(0) kernels that the shortest
completion needs. A stack position is summarized by a small :class:`Summary` of what it tells
the positions above it; masks are memoized per (state, summaries below) signature, and stacks
are stepped in batches with dense numpy tables (unit-reduction chains folded in).
"""
from __future__ import annotations

import logging
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from lark import Lark
from lark.parsers.lalr_analysis import LALR_Analyzer, Shift

from ltlkit.errors import ConfigError, InternalError

log = logging.getLogger(__name__)

INF = 1 << 30  # "no completion": larger than any length budget
END = "$END"


@dataclass(frozen=True)
class KernelItem:
    """``origin -> alpha . rest`` with ``len(alpha) == dot``; ``root`` for the augmented rule."""

    origin: str
    dot: int
    rest: tuple[str, ...]
    root: bool


@dataclass(frozen=True)
class LalrTables:
    """The parse table of one Lark LALR parser, states numbered 0..n-1.

    ``actions[s][terminal]`` is ``(True, target_state)`` for a shift and ``(False, rule)`` for
    a reduce, with ``rules[rule] == (origin, length)``; ``goto[s][nonterminal]`` the state after
    a reduction to ``nonterminal``; ``kernel[s]`` the kernel LR(0) items of state ``s``.
    """

    terminals: tuple[str, ...]
    actions: tuple[dict[str, tuple[bool, int]], ...]
    goto: tuple[dict[str, int], ...]
    rules: tuple[tuple[str, int], ...]
    expansions: dict[str, tuple[tuple[str, ...], ...]]
    kernel: tuple[tuple[KernelItem, ...], ...]
    start_state: int
    end_state: int
    start: str

    @classmethod
    def from_lark(cls, parser: Lark, start: str | None = None) -> LalrTables:
        """Re-run Lark's own LALR analysis on ``parser``'s grammar (same tables, same
        conflict resolution) and keep what decoding needs, including the LR(0) kernels."""
        conf = parser.parser.parser_conf
        start = start or conf.start[0]
        analyzer = LALR_Analyzer(conf, debug=True)  # debug keeps item sets as state keys
        analyzer.compute_lalr()
        table = analyzer.parse_table
        by_closure = {its.closure: its for its in analyzer.lr0_itemsets}
        # Lark numbers states in set-iteration order, which changes with the string hash
        # seed: number them by their kernels instead, so every process (and the disk cache
        # of the mask table) sees the same state and rule ids
        order = sorted(table.states,
                       key=lambda c: sorted(repr(rp) for rp in by_closure[c].kernel))
        index = {closure: i for i, closure in enumerate(order)}
        rule_ids: dict[object, int] = {}
        rules: list[tuple[str, int]] = []
        actions: list[dict[str, tuple[bool, int]]] = []
        goto: list[dict[str, int]] = []
        for closure in order:
            act: dict[str, tuple[bool, int]] = {}
            gto: dict[str, int] = {}
            for sym, (kind, arg) in sorted(table.states[closure].items(),
                                           key=lambda item: str(item[0])):
                sym = str(sym)
                if kind is Shift:
                    if sym.isupper():
                        act[sym] = (True, index[arg])
                    else:
                        gto[sym] = index[arg]
                else:
                    if arg not in rule_ids:
                        rule_ids[arg] = len(rules)
                        rules.append((str(arg.origin.name), len(arg.expansion)))
                    act[sym] = (False, rule_ids[arg])
            actions.append(act)
            goto.append(gto)
        kernel = tuple(
            tuple(KernelItem(str(rp.rule.origin.name), rp.index,
                             tuple(str(s.name) for s in rp.rule.expansion[rp.index:]),
                             rp.rule.origin.name.startswith("$root_"))
                  for rp in sorted(by_closure[c].kernel, key=repr))
            for c in order)
        expansions: dict[str, list[tuple[str, ...]]] = {}
        for rule in conf.rules:
            expansions.setdefault(str(rule.origin.name), []).append(
                tuple(str(s.name) for s in rule.expansion))
        terminals = sorted({s for a in actions for s in a if s != END})
        return cls(terminals=tuple(terminals), actions=tuple(actions), goto=tuple(goto),
                   rules=tuple(rules),
                   expansions={k: tuple(v) for k, v in expansions.items()},
                   kernel=kernel, start_state=index[table.start_states[start]],
                   end_state=index[table.end_states[start]], start=start)

    def min_lengths(self, available: set[str]) -> dict[str, int]:
        """Shortest terminal yield of every symbol using only ``available`` terminals
        (others cost :data:`INF`); ``$END`` costs 0."""
        best: dict[str, int] = {t: (1 if t in available else INF) for t in self.terminals}
        best[END] = 0
        for origin in self.expansions:
            best[origin] = INF
        changed = True
        while changed:
            changed = False
            for origin, exps in self.expansions.items():
                for exp in exps:
                    cost = min(sum(best.get(s, INF) for s in exp), INF)
                    if cost < best[origin]:
                        best[origin] = cost
                        changed = True
        return best


class _LazyRows(list):
    """``table[u]`` as a nested list, converted from the array on first access."""

    def __init__(self, table: np.ndarray, n: int) -> None:
        super().__init__([None] * n)
        self._table = table

    def __getitem__(self, u):  # type: ignore[override]
        row = list.__getitem__(self, u)
        if row is None:
            row = self._table[u].tolist()
            list.__setitem__(self, u, row)
        return row


class Summary:
    """What the stack up to one node tells the nodes above it, for every nonterminal ``A`` the
    node's state has a goto on (the stack with ``A`` reduced and pushed on top of it):

    ``hc[A]`` its shortest completion, ``gn[A]`` its completion cost after each terminal
    (``1 + shortest completion`` once shifted, the cap if not shiftable) and ``ge[A]``
    whether ``$END`` is accepted there.
    """

    __slots__ = ("ge", "gn", "hc")

    def __init__(self, hc: dict[str, int], gn: dict[str, tuple[int, ...]],
                 ge: dict[str, bool]) -> None:
        self.hc, self.gn, self.ge = hc, gn, ge

    def key(self) -> tuple:
        return (tuple(sorted(self.hc.items())), tuple(sorted(self.gn.items())),
                tuple(sorted(self.ge.items())))


class SignatureTable:
    """Mask rows memoized per *stack signature*, and numpy tables to step stacks in batches.

    A stack position's signature is its LALR state plus the :class:`Summary` ids of the
    positions below it, as many as that state can consult (``reach``, at most the longest
    rule): everything a mask or a shortest completion there depends on, since deeper positions
    matter only through those summaries. :meth:`lookup` maps signatures to ``(summary id,
    row)``; row ``r`` has ``need_rows[r]`` (completion cost per terminal, as in
    :attr:`Summary.gn`), ``accept_rows[r]`` ($END accepted) and ``completion_rows[r]``.
    Costs saturate at ``cap`` (a length no budget allows), which keeps summaries few.

    Stepping tables (``S`` states, state ``S`` = below the bottom): ``chain_state`` and
    ``chain_code`` ``(S+1, S, T)`` give, for the state below the top, the top state and a
    terminal, the top after all unit reductions and its action (``>= 0`` shift to that state,
    ``-1`` error, ``<= -2`` reduce by rule ``-2 - code``, of length >= 2); ``goto`` ``(S+1, N)``,
    ``rule_origin`` and ``rule_size`` ``(R,)`` complete them. Pairs no stack can hold (the top
    not a shift or goto of the state below) read ``(0, -1)``.

    A table read from the disk cache (:meth:`restored`) holds only what decoding reads (the
    stepping tables, the sorted keys, the mask rows as arrays); the LALR tables, summaries and
    the signature dict that evaluating a new signature needs are filled in by its ``hydrate``
    callable on the first miss, so a cache hit never runs Lark.
    """

    def __init__(self, tables: LalrTables, available: set[str], cap: int = INF) -> None:
        self.tables, self.cap = tables, cap
        self.terminals, self.start_state = tables.terminals, tables.start_state
        self.available = frozenset(available)
        self._hydrate: Callable[[SignatureTable], None] | None = None
        self._row_arrays: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None
        self._lists: tuple[list, list, list, list, list] | None = None
        self._small: tuple[list, list, list] | None = None
        self._probe: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray] | None = None
        self.chain: dict[int, tuple[list[int], list[int]]] = {}
        self.n_terms = len(tables.terminals)
        self._tix = {t: i for i, t in enumerate(tables.terminals)}
        ml = tables.min_lengths(available)
        self.depth = max([k for _, k in tables.rules] + [1])
        if any(k == 0 for _, k in tables.rules):
            raise ConfigError("grammars with empty rules are not supported")
        self._shifts: list[list[tuple[int, int]]] = []
        self._reduces: list[list[tuple[int, str, int]]] = []
        self._end: list[tuple[str, int] | None] = []
        self._kernel: list[list[tuple[str, int, int, bool]]] = []
        for u, act in enumerate(tables.actions):
            self._shifts.append([(self._tix[t], a) for t, (sh, a) in act.items()
                                 if sh and t in available])
            self._reduces.append([(self._tix[t],) + tables.rules[a] for t, (sh, a) in act.items()
                                  if not sh and t in available])
            end = act.get(END)
            self._end.append(tables.rules[end[1]] if end and not end[0] else None)
            self._kernel.append([(it.origin, it.dot, c, it.root) for it in tables.kernel[u]
                                 if (c := min(sum(ml.get(x, INF) for x in it.rest), cap)) < cap])
        self._gotos = [self._order_gotos(u) for u in range(len(tables.actions))]
        self.reach = np.array([self._reach_of(u) for u in range(len(tables.actions))] + [0])
        self._sums: list[Summary] = [Summary({}, {}, {})]  # id 0: below the bottom of the stack
        self._sum_ids: dict[tuple, int] = {self._sums[0].key(): 0}
        self._sig: dict[tuple, tuple[int, int]] = {}  # signature -> (summary id, row)
        self.need_rows: list[tuple[int, ...]] = []
        self.accept_rows: list[bool] = []
        self.completion_rows: list[int] = []
        self._dense: tuple[np.ndarray, np.ndarray] | None = None  # the chain tables, dense
        self._build_stepping()
        self._bits = (62 - int(np.ceil(np.log2(len(tables.actions) + 2)))) // self.depth
        powers = np.array([1 << self._bits * (self.depth - 1 - j) for j in range(self.depth)])
        within = np.arange(self.depth)[None, :] < self.reach[:, None]  # (S+1, depth)
        self._weights = np.where(within, powers[None, :], 0).astype(np.int64)
        self.ctx_mask = self._weights.sum(axis=1) * ((1 << self._bits) - 1)  # (S+1,)
        self._keys = np.zeros(0, dtype=np.int64)  # sorted signature keys
        self._vals = np.zeros((0, 2), dtype=np.int64)  # (summary id, row) per key
        self._pending: list[tuple[int, tuple[int, int]]] = []  # evaluated, not yet in _keys
        self.misses = 0  # signatures :meth:`lookup` had to evaluate (not precomputed)
        self.closed: bool | None = None  # None: not precomputed; else whether it completed
        self.bottom = len(tables.actions)
        self.root_sid, self.root_row = self.signature(tables.start_state, (0,) * self.depth)

    def _build_stepping(self) -> None:
        tables = self.tables
        S, T = len(tables.actions), self.n_terms
        nts = sorted({o for o, _ in tables.rules} | {a for g in tables.goto for a in g})
        nix = {a: i for i, a in enumerate(nts)}
        self.goto = np.full((S + 1, len(nts)), -1, dtype=np.int64)
        for u, g in enumerate(tables.goto):
            for a, target in g.items():
                self.goto[u, nix[a]] = target
        self.rule_origin = np.array([nix[o] for o, _ in tables.rules], dtype=np.int64)
        self.rule_size = np.array([k for _, k in tables.rules], dtype=np.int64)
        act = np.full((S + 1, T), -1, dtype=np.int64)
        for u, acts in enumerate(tables.actions):
            for t, (sh, arg) in acts.items():
                if t != END:
                    act[u, self._tix[t]] = arg if sh else -2 - arg
        below = np.broadcast_to(np.arange(S + 1)[:, None, None], (S + 1, S, T))
        top = np.broadcast_to(np.arange(S)[None, :, None], (S + 1, S, T)).copy()
        term = np.broadcast_to(np.arange(T)[None, None, :], (S + 1, S, T))
        code = act[top, term]
        for _ in range(len(nts) + 1):  # unit chains are acyclic: at most one step per symbol
            rule = np.where(code <= -2, -2 - code, 0)
            unit = (code <= -2) & (self.rule_size[rule] == 1) & (below < S)
            if not unit.any():
                break
            nxt = self.goto[below[unit], self.rule_origin[rule[unit]]]
            top[unit] = np.maximum(nxt, 0)
            code[unit] = np.where(nxt >= 0, act[top[unit], term[unit]], -1)
        # a stack holds a state over another only where a shift or a goto leads there (and
        # the start state over the bottom): the other pairs are never stepped and read as
        # errors, (0, -1), so the disk cache stores the ~8 % of rows a decode can meet
        adjacent = np.zeros((S + 1, S), dtype=bool)
        adjacent[S, tables.start_state] = True
        for u, acts in enumerate(tables.actions):
            for sh, arg in acts.values():
                if sh:
                    adjacent[u, arg] = True
        for u, g in enumerate(tables.goto):
            for target in g.values():
                adjacent[u, target] = True
        top[~adjacent], code[~adjacent] = 0, -1
        self._dense = (top, code)
        rows_state, rows_code = top.reshape(-1, T), code.reshape(-1, T)
        pairs = np.flatnonzero((rows_state != 0).any(axis=1) | (rows_code != -1).any(axis=1))
        self._set_chain_rows(pairs, rows_state[pairs], rows_code[pairs], S)
        self.goto_flat = self.goto.reshape(-1)

    def _set_chain_rows(self, pairs: np.ndarray, rows_state: np.ndarray,
                        rows_code: np.ndarray, n_states: int) -> None:
        """The chain tables by rows: pair ``below * S + top`` reads row ``pair_row[pair]`` of
        ``chain_rows_state`` / ``chain_rows_code`` (K + 1, T), the last row ``(0, -1)`` for
        every pair not stored (what the numpy path steps: no dense table to allocate)."""
        K, T = len(pairs), rows_state.shape[1]
        self.n_states = n_states
        self.chain_pairs = pairs
        self.pair_row = np.full((n_states + 1) * n_states, K, dtype=np.int64)
        self.pair_row[pairs] = np.arange(K)
        self.chain_rows_state = np.concatenate([rows_state, np.zeros((1, T), rows_state.dtype)])
        self.chain_rows_code = np.concatenate([rows_code, np.full((1, T), -1, rows_code.dtype)])
        self.chain_rows_state_flat = self.chain_rows_state.reshape(-1)
        self.chain_rows_code_flat = self.chain_rows_code.reshape(-1)

    def _chain_dense(self) -> tuple[np.ndarray, np.ndarray]:
        if self._dense is None:  # a table from the disk cache: gathered on first use
            shape = (self.n_states + 1, self.n_states, self.n_terms)
            self._dense = (self.chain_rows_state[self.pair_row].reshape(shape),
                           self.chain_rows_code[self.pair_row].reshape(shape))
        return self._dense

    @property
    def chain_state(self) -> np.ndarray:
        """(S+1, S, T) the top after unit reductions (see the class docstring)."""
        return self._chain_dense()[0]

    @property
    def chain_code(self) -> np.ndarray:
        """(S+1, S, T) its action (see the class docstring)."""
        return self._chain_dense()[1]

    @property
    def chain_state_flat(self) -> np.ndarray:
        """:attr:`chain_state` flat (the compiled kernels read it)."""
        return self._chain_dense()[0].reshape(-1)

    @property
    def chain_code_flat(self) -> np.ndarray:
        """:attr:`chain_code` flat."""
        return self._chain_dense()[1].reshape(-1)

    @classmethod
    def restored(cls, arrays: dict[str, np.ndarray], *, cap: int, terminals: tuple[str, ...],
                 available: frozenset[str], start_state: int, root: tuple[int, int],
                 closed: bool, hydrate: Callable[[SignatureTable], None]) -> SignatureTable:
        """A table decoding can use at once, from the arrays of the disk cache (the stepping
        tables' stored rows ``chain_pairs``, ``chain_state_rows``, ``chain_code_rows``,
        ``goto``, ``rule_origin``, ``rule_size``, ``reach``, ``weights``, ``keys``, ``vals``,
        ``need``, ``accept``, ``completion``); ``hydrate(table)`` fills in the rest before the
        first evaluation."""
        t = cls.__new__(cls)
        t.tables = None  # type: ignore[assignment]  # filled by hydrate
        t.cap, t.terminals, t.available = cap, terminals, available
        t.start_state, t._hydrate, t._lists, t._small, t.chain = start_state, hydrate, None, \
            None, {}
        t._probe = None
        t.n_terms = len(terminals)
        t._dense = None
        t._set_chain_rows(arrays["chain_pairs"], arrays["chain_state_rows"],
                          arrays["chain_code_rows"], arrays["weights"].shape[0] - 1)
        t.goto = arrays["goto"]
        t.goto_flat = t.goto.reshape(-1)
        t.rule_origin, t.rule_size, t.reach = arrays["rule_origin"], arrays["rule_size"], \
            arrays["reach"]
        t._weights, t._keys, t._vals = arrays["weights"], arrays["keys"], arrays["vals"]
        t.depth = t._weights.shape[1]
        t.bottom = t.n_states
        t._bits = (62 - int(np.ceil(np.log2(t.bottom + 2)))) // t.depth
        t.ctx_mask = t._weights.sum(axis=1) * ((1 << t._bits) - 1)
        t._row_arrays = (arrays["need"], arrays["accept"], arrays["completion"])
        t._pending, t.misses, t.closed = [], 0, closed
        t.root_sid, t.root_row = root
        return t

    def ensure_evaluator(self) -> None:
        """Fill in what evaluating signatures needs (a table from :meth:`restored`)."""
        if self._hydrate is not None:
            hydrate, self._hydrate = self._hydrate, None
            hydrate(self)
            self._row_arrays = None

    @property
    def n_rows(self) -> int:
        """Mask rows evaluated so far."""
        return len(self._row_arrays[0]) if self._row_arrays else len(self.need_rows)

    def rows_from(self, have: int) -> tuple[np.ndarray, np.ndarray]:
        """(need (r, n_terms) int64, accept (r,) bool) of the rows from ``have`` on."""
        if self._row_arrays is not None:
            return self._row_arrays[0][have:], self._row_arrays[1][have:]
        need = np.array(self.need_rows[have:], dtype=np.int64).reshape(-1, self.n_terms)
        return need, np.array(self.accept_rows[have:], dtype=bool)

    def completions(self) -> np.ndarray:
        """(R,) the shortest completion of every row."""
        if self._row_arrays is not None:
            return self._row_arrays[2]
        return np.array(self.completion_rows, dtype=np.int64)

    def chain_pair(self, pair: int) -> tuple[list[int], list[int]]:
        """``(chain_state, chain_code)`` over the terminals for the (state below, top state)
        pair ``below * S + top``, as lists, memoized in :attr:`chain` (the row-by-row stepping
        of a decode touches few pairs: no table-wide conversion)."""
        row = self.pair_row.item(pair)
        entry = self.chain[pair] = (self.chain_rows_state[row].tolist(),
                                    self.chain_rows_code[row].tolist())
        return entry

    def small_lists(self) -> tuple[list, list, list]:
        """``goto``, ``rule_origin`` and ``rule_size`` as Python lists."""
        if self._small is None:
            self._small = (self.goto.tolist(), self.rule_origin.tolist(),
                           self.rule_size.tolist())
        return self._small

    def lists(self) -> tuple[list, list, list, list, list]:
        """The stepping tables as nested Python lists, for row-by-row stepping: the chain
        tables by state below, each converted on first use (a cold decode touches few)."""
        if self._lists is None:
            S = self.chain_state.shape[0]
            self._lists = (_LazyRows(self.chain_state, S), _LazyRows(self.chain_code, S),
                           self.goto.tolist(), self.rule_origin.tolist(),
                           self.rule_size.tolist())
        return self._lists

    def lookup(self, states: np.ndarray, ctx: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(summary ids, rows) for signatures ``states`` (N,) over ``ctx`` (N, depth)."""
        keys = (ctx * self._weights[states]).sum(axis=1) + (states << self._bits * self.depth)
        pos = np.minimum(np.searchsorted(self._keys, keys), max(len(self._keys) - 1, 0))
        hit = (self._keys[pos] == keys) if len(self._keys) else np.zeros(len(keys), bool)
        if not hit.all():
            miss = np.flatnonzero(~hit)
            _, first = np.unique(keys[miss], return_index=True)
            self.ensure_evaluator()
            before = len(self.need_rows)
            for i in miss[first]:
                self.signature(int(states[i]), tuple(int(c) for c in ctx[i]))
            self.misses += len(self.need_rows) - before
            self.flush()
            return self.lookup(states, ctx)
        return self._vals[pos, 0], self._vals[pos, 1]

    def lookup_packed(self, states: np.ndarray,
                      packed: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`lookup` with each context packed into one integer (as the keys pack it:
        summary id ``j`` below at bits ``bits * (depth - 1 - j)``, see :meth:`pack_under`)."""
        keys = (packed & self.ctx_mask[states]) | (states << self._bits * self.depth)
        probe, sid, row = self._probe_arrays()
        pos = probe.searchsorted(keys)  # (N,), never past the sentinel
        if (probe[pos] == keys).all():
            return sid[pos], row[pos]
        return self.lookup(states, self._unpack(packed))

    def sid_packed(self, states: np.ndarray, packed: np.ndarray) -> np.ndarray:
        """The summary ids alone of :meth:`lookup_packed`."""
        keys = (packed & self.ctx_mask[states]) | (states << self._bits * self.depth)
        probe, sid, _ = self._probe_arrays()
        pos = probe.searchsorted(keys)
        if (probe[pos] == keys).all():
            return sid[pos]
        return self.lookup(states, self._unpack(packed))[0]

    def _probe_arrays(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The sorted keys with a sentinel past the end, and the summary ids and rows as
        separate columns (a gather from each is cheaper than one of pairs); rebuilt when
        :meth:`flush` replaced the keys."""
        if self._probe is None or self._probe[0] is not self._keys:
            pad = np.zeros(1, np.int64)
            self._probe = (self._keys, np.append(self._keys, np.iinfo(np.int64).max),
                           np.concatenate([self._vals[:, 0], pad]),
                           np.concatenate([self._vals[:, 1], pad]))
        return self._probe[1:]

    def _unpack(self, packed: np.ndarray) -> np.ndarray:
        """(N, depth) summary ids from packed contexts (N,)."""
        shifts = self._bits * (self.depth - 1 - np.arange(self.depth))
        return (packed[:, None] >> shifts[None, :]) & ((1 << self._bits) - 1)

    def pack_under(self, sid: np.ndarray, packed: np.ndarray) -> np.ndarray:
        """The packed context of the position above one with summary id ``sid`` and packed
        context ``packed``: ``sid`` first, then that position's own context but its last."""
        return (sid << self._bits * (self.depth - 1)) | (packed >> self._bits)

    def sorted_keys(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, int]:
        """(keys, values, weights, state shift) of :meth:`lookup`, pending signatures merged:
        a signature's key is ``(ctx * weights[state]).sum() + (state << shift)``, found at
        ``keys[i]`` with ``values[i] = (summary id, row)`` (the compiled engine reads these)."""
        self.flush()
        return self._keys, self._vals, self._weights, self._bits * self.depth

    def flush(self) -> None:
        """Merge the signatures evaluated since the last look-up into the sorted keys."""
        if not self._pending:
            return
        keys = np.concatenate([self._keys, np.array([k for k, _ in self._pending])])
        vals = np.concatenate([self._vals, np.array([v for _, v in self._pending])])
        order = np.argsort(keys, kind="stable")
        self._keys, self._vals, self._pending = keys[order], vals[order], []

    def signature(self, state: int, ctx: tuple[int, ...]) -> tuple[int, int]:
        """(summary id, row) of a stack position in ``state`` over summary ids ``ctx``."""
        self.ensure_evaluator()
        ctx = tuple(c if j < self.reach[state] else 0 for j, c in enumerate(ctx))
        hit = self._sig.get((state, ctx))
        if hit is None:
            hit = self._sig[(state, ctx)] = self._evaluate(state, ctx)
            if hit[0] >= 1 << self._bits:
                raise InternalError("internal error: too many distinct stack summaries for the "
                                    "signature keys")
            key = state
            for c in ctx:
                key = (key << self._bits) | c
            self._pending.append((key, hit))
        return hit

    def _order_gotos(self, u: int) -> list[tuple[str, int]]:
        """Gotos of ``u``, each after the nonterminals its unit reductions reduce to."""
        gotos = self.tables.goto[u]
        deps = {a: {b for _, b, k in self._reduces[s] if k == 1 and b in gotos}
                for a, s in gotos.items()}
        end: dict[str, tuple[str, ...]] = {}
        for a, s in gotos.items():
            e = self._end[s]
            if e is not None and e[1] == 1 and e[0] in gotos:
                end[a] = (e[0],)
        order: list[str] = []
        seen: set[str] = set()

        def visit(a: str, path: frozenset) -> None:
            if a in seen:
                return
            if a in path:
                raise ConfigError(f"grammars with cyclic unit rules are not supported "
                                  f"(through {a!r})")
            for b in sorted(deps[a] | set(end.get(a, ()))):
                visit(b, path | {a})
            seen.add(a)
            order.append(a)

        for a in sorted(gotos):
            visit(a, frozenset())
        return [(a, gotos[a]) for a in order]

    def _reach_of(self, u: int) -> int:
        """How many ancestors a node in state ``u`` can consult (its signature length)."""
        def dots(s: int, shift: int) -> list[int]:
            return [d - shift for _, d, _, root in self._kernel[s] if not root]

        def local(s: int, shift: int) -> list[int]:
            out = [k - shift for _, _, k in self._reduces[s]]
            e = self._end[s]
            out += [e[1] - shift] if e is not None else []
            for _, target in self._shifts[s]:
                out += dots(target, shift + 1)
            return out

        need = dots(u, 0) + local(u, 0)
        for _, s in self._gotos[u]:
            need += dots(s, 1) + local(s, 1)
            for _, s2 in self._gotos[s]:
                need += dots(s2, 2)
        return max([0, *need])

    # -- signatures --------------------------------------------------------------------------
    def _mc(self, u: int, hcs: list[dict[str, int]]) -> int:
        """Shortest completion of a node in state ``u`` whose ancestors' hc are ``hcs``."""
        best = cap = self.cap
        for origin, dot, cost, root in self._kernel[u]:
            if not root:
                cost += hcs[dot - 1].get(origin, cap)
            best = min(best, cost)
        return best

    def _hc(self, u: int, tail: list[dict[str, int]]) -> dict[str, int]:
        """Fixed point of hc for a node in state ``u`` (left recursion makes it cyclic)."""
        hc = {a: self.cap for a, _ in self._gotos[u]}
        hcs = [hc, *tail]
        changed = True
        while changed:
            changed = False
            for a, s in self._gotos[u]:
                v = self._mc(s, hcs)
                if v < hc[a]:
                    hc[a] = v
                    changed = True
        return hc

    def _need(self, u: int, hc: dict[str, int], anc: list[Summary]) -> tuple[list[int], bool]:
        """Completion cost per terminal and $END acceptance at a node in state ``u``."""
        cap = self.cap
        need = [cap] * self.n_terms
        hcs = [hc] + [s.hc for s in anc]
        for t, target in self._shifts[u]:
            need[t] = min(1 + self._mc(target, hcs), cap)
        for t, origin, size in self._reduces[u]:
            vec = anc[size - 1].gn.get(origin)
            if vec is not None:
                need[t] = vec[t]
        end = self._end[u]
        return need, bool(end and anc[end[1] - 1].ge.get(end[0], False))

    def _evaluate(self, u: int, ctx: tuple[int, ...]) -> tuple[int, int]:
        """Summary id and mask row of a node in state ``u`` over ancestors ``ctx``."""
        anc = [self._sums[i] for i in ctx]
        tail = [s.hc for s in anc]
        hc = self._hc(u, tail)
        own = Summary(hc, {}, {})
        for a, s in self._gotos[u]:
            hc_v = self._hc(s, [hc, *tail])
            need, acc = self._need(s, hc_v, [own, *anc])
            own.gn[a] = tuple(need)
            own.ge[a] = s == self.tables.end_state or acc
        key = own.key()
        sid = self._sum_ids.get(key)
        if sid is None:
            sid = len(self._sums)
            self._sum_ids[key] = sid
            self._sums.append(own)
        need, acc = self._need(u, hc, anc)
        self.need_rows.append(tuple(need))
        self.accept_rows.append(acc)
        self.completion_rows.append(self._mc(u, tail))
        return sid, len(self.need_rows) - 1
