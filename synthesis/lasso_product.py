r"""The product of a workspace grid with a formula's Büchi automaton, and its optimal lasso.

A product state is ``(q, c)``: the robot is in cell ``c``, the Büchi automaton in state ``q``
(ids ``q * N + c``). Moves are those of :mod:`.product`: a king move to a neighbouring cell of
the same label class is silent (``q`` unchanged), entering a cell of another class or waiting
in place reads that class, along *every* automaton edge whose guard holds (the automaton may be
non-deterministic). A move costs its Euclidean length in workspace units, waiting
``WAIT_COST`` cell sides. The start is read first: the start states are the automaton's
initial edges on the start point's valuation.

An accepting run is a lasso: a prefix to a product state ``u`` and a cycle from ``u`` back to
itself through an accepting edge (Spot marks the edges of transition-based acceptance, and
every edge leaving an accepting state for state-based acceptance; silent moves are never
accepting, so a cycle reads at least one letter). As in LOMAP's and P_MAS_TG's optimal runs,
the cycle starts at the source of an accepting edge and the search minimizes

.. math::

    J = d(s, u) + w \, \bigl(c(e) + d(v, u)\bigr)
    \quad \text{over accepting edges } e = (u \to v),

``d(s, u)`` by one Dijkstra from the start states, ``d(v, u)`` by Dijkstra on the reversed
graph from each candidate ``u`` (within the strongly connected components, candidates in order
of their lower bound ``d(s, u) + w c(e)``, each search cut off at what could still beat the
best lasso so far), ``w`` the suffix weight.
"""
from __future__ import annotations

import logging
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from ltlkit.errors import ConfigError

from .discretize import Grid
from .product import MAX_EDGES, WAIT_COST, allowed_moves, labelled_with_start

if TYPE_CHECKING:  # pragma: no cover
    from ltlkit._spot.buchi import BuchiTables
    from ltlkit.workspace import Workspace

__all__ = ["LassoProduct", "LassoRun"]

log = logging.getLogger(__name__)

_BATCH_FLOATS = 4_000_000  # distances held at once by the batched cycle searches (32 MB)


@dataclass(frozen=True, eq=False)
class LassoRun:
    """An optimal accepting lasso of a :class:`LassoProduct` (product ids)."""

    prefix: np.ndarray  # (P,) a start state .. the anchor u
    cycle: np.ndarray  # (L+1,) u -> v -> ... -> u; the first edge is accepting
    prefix_cost: float  # d(s, u), workspace units
    suffix_cost: float  # c(e) + d(v, u): one lap of the cycle
    suffix_weight: float

    @property
    def cost(self) -> float:
        """``prefix_cost + suffix_weight * suffix_cost``, the minimized objective."""
        return self.prefix_cost + self.suffix_weight * self.suffix_cost


@dataclass(frozen=True, eq=False)
class LassoProduct:
    """Grid x Büchi edges: ``(E,)`` arrays ``src``, ``dst``, ``cost``, ``acc`` (one edge per
    pair of product states; accepting when some automaton edge behind it is)."""

    grid: Grid
    cell_class: np.ndarray  # (N,) label class of each cell (start cell: the start's valuation)
    classes: np.ndarray  # (K, n_ap) bool, the distinct valuations
    n_states: int  # Büchi states Q
    starts: np.ndarray  # (S,) product ids after reading the start point
    src: np.ndarray  # (E,) int64
    dst: np.ndarray  # (E,) int64
    cost: np.ndarray  # (E,) float
    acc: np.ndarray  # (E,) bool
    start_cell: int

    @classmethod
    def build(cls, buchi: BuchiTables, workspace: Workspace, resolution: float,
              start: np.ndarray) -> LassoProduct:
        """Label the grid and expand every move along every automaton edge that reads it.

        Raises ConfigError when the product would exceed ``MAX_EDGES`` edges.
        """
        grid, classes, cell_class, start_cell, k0 = labelled_with_start(workspace, resolution,
                                                                        start)
        N, Q = grid.n_cells, buchi.n_states
        cols = [list(workspace.aps).index(a) for a in buchi.aps]
        reads = buchi.edges_on(classes[:, cols])  # (M, K): automaton edge m reads class k
        moves = grid.neighbours()  # (D, N), row 0: wait
        ok = allowed_moves(grid, cell_class)  # (D, N)
        target = np.maximum(moves, 0)
        same = ok & (cell_class[target] == cell_class[None, :])
        same[0] = False  # waiting reads the letter again
        letter = ok & ~same  # (D, N) moves that read the target cell's class
        lengths = np.linalg.norm(grid.offsets() * grid.cell_size, axis=1)  # (D,)
        lengths[0] = WAIT_COST * float(grid.cell_size.min())  # (D,)
        per_class = np.bincount(cell_class[target[letter]], minlength=len(classes))  # (K,)
        n_edges = Q * int(same.sum()) + int((reads @ per_class).sum())
        if n_edges > MAX_EDGES:
            raise ConfigError(f"the product has {Q} Büchi states x {N} cells ({n_edges} edges), "
                              "too large to search; use a coarser resolution")
        rows, cells = np.nonzero(same)  # silent moves, for every automaton state
        q = np.repeat(np.arange(Q), rows.size)
        src = [q * N + np.tile(cells, Q)]
        dst = [q * N + np.tile(target[rows, cells], Q)]
        cost = [np.tile(lengths[rows], Q)]
        acc = [np.zeros(q.size, dtype=bool)]
        rows, cells = np.nonzero(letter)
        to = target[rows, cells]
        for m in range(len(buchi.edge_src)):
            hit = reads[m, cell_class[to]]
            src.append(buchi.edge_src[m] * N + cells[hit])
            dst.append(buchi.edge_dst[m] * N + to[hit])
            cost.append(lengths[rows[hit]])
            acc.append(np.full(int(hit.sum()), bool(buchi.edge_acc[m])))
        first = (buchi.edge_src == buchi.initial) & reads[:, k0]
        starts = np.unique(buchi.edge_dst[first] * N + start_cell)
        s, d, c, a = _merge(np.concatenate(src), np.concatenate(dst), np.concatenate(cost),
                            np.concatenate(acc), Q * N)
        log.debug("lasso product: %d cells x %d Büchi states, %d edges", N, Q, s.size)
        return cls(grid, cell_class, classes, Q, starts, s, d, c, a, start_cell)

    def graph(self, *, reverse: bool = False) -> Any:  # scipy.sparse.csr_matrix (V, V)
        """The edges as a sparse matrix ``(V, V)`` of costs (``reverse``: transposed)."""
        from scipy import sparse

        V = self.n_states * self.grid.n_cells
        rows, cols = (self.dst, self.src) if reverse else (self.src, self.dst)
        return sparse.csr_matrix((self.cost, (rows, cols)), shape=(V, V))

    def search(self, suffix_weight: float) -> LassoRun | None:
        """The lasso minimizing ``prefix + suffix_weight * cycle`` (module docstring), or None
        when no accepting cycle is reachable from the start."""
        from scipy.sparse import csgraph

        if self.starts.size == 0:
            return None
        w = float(suffix_weight)
        graph = self.graph()
        dist, pred, _ = csgraph.dijkstra(graph, indices=self.starts, min_only=True,
                                         return_predecessors=True)
        _, scc = csgraph.connected_components(graph, directed=True, connection="strong")
        keep = self.acc & np.isfinite(dist[self.src]) & (scc[self.src] == scc[self.dst])
        u, v, ce = self.src[keep], self.dst[keep], self.cost[keep]  # (A,) candidate edges
        if u.size == 0:
            return None
        reverse = self.graph(reverse=True)
        best_edge, best_lap = _best_cycle(reverse, dist, u, v, ce, w)
        if best_edge < 0:
            return None
        anchor, after = int(u[best_edge]), int(v[best_edge])
        _, back_pred = csgraph.dijkstra(reverse, indices=anchor, return_predecessors=True)
        cycle = [anchor, after]
        while cycle[-1] != anchor:
            cycle.append(int(back_pred[cycle[-1]]))
        prefix = [anchor]
        while pred[prefix[-1]] >= 0:
            prefix.append(int(pred[prefix[-1]]))
        return LassoRun(np.array(prefix[::-1], dtype=np.int64), np.array(cycle, dtype=np.int64),
                        float(dist[anchor]), best_lap, w)


def _merge(src: np.ndarray, dst: np.ndarray, cost: np.ndarray, acc: np.ndarray,
           V: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """One edge per ``(src, dst)``: the cheapest cost, accepting if any duplicate is (the
    duplicates of one move along several automaton edges cost the same)."""
    key = src * V + dst
    order = np.lexsort((cost, key))
    key, cost, acc = key[order], cost[order], acc[order]
    head = np.concatenate([[True], key[1:] != key[:-1]])
    starts = np.flatnonzero(head)
    any_acc = np.maximum.reduceat(acc, starts) if starts.size else acc[:0]
    return key[head] // V, key[head] % V, cost[head], any_acc.astype(bool)


def _best_cycle(reverse: Any, dist: np.ndarray, u: np.ndarray, v: np.ndarray, ce: np.ndarray,
                w: float) -> tuple[int, float]:
    """The candidate edge ``u -> v`` (arrays ``(A,)``, costs ``ce``) minimizing
    ``dist[u] + w (ce + d(v, u))`` and its lap ``ce + d(v, u)``; ``(-1, inf)`` when none
    closes. ``reverse``: the transposed graph, so Dijkstra from ``u`` on it gives ``d(x, u)``.

    Anchors are searched in order of their lower bound ``dist[u] + w ce`` in growing batches,
    each search cut off at what could still beat the best lasso so far.
    """
    from scipy.sparse import csgraph

    bound = dist[u] + w * ce  # (A,) lower bounds of the lassos through each edge
    anchors = np.unique(u)
    lower = np.minimum.reduceat(bound[np.argsort(u, kind="stable")],
                                np.searchsorted(np.sort(u), anchors))  # (U,) per anchor
    anchors = anchors[np.argsort(lower, kind="stable")]
    lower = np.sort(lower, kind="stable")
    row_of = np.full(reverse.shape[0], -1, dtype=np.int64)
    best, best_edge, best_lap = np.inf, -1, np.inf
    done, batch = 0, 1
    most = max(1, _BATCH_FLOATS // max(1, reverse.shape[0]))
    while done < anchors.size and lower[done] < best:
        group = anchors[done:done + batch]
        limit = np.inf if not np.isfinite(best) else (best - float(dist[group].min())) / w
        back = csgraph.dijkstra(reverse, indices=group, limit=limit)  # (g, V): d(x, u)
        row_of[group] = np.arange(group.size)
        mine = row_of[u] >= 0
        lap = np.full(u.size, np.inf)
        lap[mine] = ce[mine] + back[row_of[u[mine]], v[mine]]  # c(e) + d(v, u)
        total = dist[u] + w * lap
        k = int(np.argmin(total))
        if total[k] < best:
            best, best_edge, best_lap = float(total[k]), k, float(lap[k])
        row_of[group] = -1
        done += group.size
        batch = min(batch * 4, most)
    return best_edge, best_lap
