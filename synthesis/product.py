"""The product of a workspace grid with a monitor's deterministic automaton, and its search.

A product state is ``(q, c)``: the robot is in cell ``c`` and the monitor is in state ``q``.
The monitor reads one letter per *label segment*, not per cell: moving to a neighbouring cell of
the same label class leaves ``q`` unchanged (the move is cheap for the automaton), entering a
cell of another class reads that class, and waiting in place reads the current class once more
(a stutter, which matters only for formulas that count steps with ``X``). A run therefore spells
``l_0^(1+w_0) l_1^(1+w_1) ...`` over the segments it crosses; the planner later gives each
segment at least that many trajectory samples. Because the monitor only sees valuations,
``delta`` is tabulated once per (state, label class); the product's edges are then built with
numpy indexing and searched with scipy's Dijkstra.
"""
from __future__ import annotations

import logging
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from ltlkit.errors import ConfigError

from .discretize import Grid, labelled_grid

if TYPE_CHECKING:  # pragma: no cover
    from ltlkit.monitor import Monitor
    from ltlkit.workspace import Workspace

__all__ = ["MAX_EDGES", "SATISFIED", "WAIT_COST", "Product", "allowed_moves",
           "labelled_with_start"]

log = logging.getLogger(__name__)

SATISFIED = 1  # Monitor verdict code
MAX_EDGES = 40_000_000  # product edges searched at most (memory: about 24 bytes each)
WAIT_COST = 0.25  # search cost of waiting one step in a cell (a move costs 1 or sqrt 2)


@dataclass(frozen=True, eq=False)
class Product:
    """Grid x automaton tables; ``ids`` of product states are ``q * n_cells + c``."""

    grid: Grid
    cell_class: np.ndarray  # (N,) label class of each cell (start cell: the start's valuation)
    classes: np.ndarray  # (K, n_ap) bool, the distinct valuations
    delta: np.ndarray  # (Q, K) int, next monitor state on reading a class
    goal: np.ndarray  # (Q, K) bool, a trace ending here with this last letter satisfies
    dead: np.ndarray  # (Q,) bool, no continuation satisfies
    start_cell: int
    start_state: int  # monitor state after reading the start point's valuation

    @classmethod
    def build(cls, monitor: Monitor, workspace: Workspace, resolution: float,
              start: np.ndarray) -> Product:
        """Label the grid, group cells into label classes and tabulate the monitor on them."""
        grid, classes, cell_class, start_cell, k0 = labelled_with_start(workspace, resolution,
                                                                        start)
        Q, K = int(monitor.n_states), len(classes)
        states = np.repeat(np.arange(Q), K)  # (Q*K,)
        letters = np.tile(classes, (Q, 1))  # (Q*K, n_ap)
        delta = np.asarray(monitor.step(states, letters), dtype=np.int64).reshape(Q, K)
        codes = np.asarray(monitor.verdict_at_end(states, letters)).reshape(Q, K)
        dead = np.asarray(monitor.dead(np.arange(Q)), dtype=bool).reshape(Q)
        q0 = int(delta[monitor.initial, k0])
        log.debug("product: %d cells, %d label classes, %d automaton states",
                  grid.n_cells, K, Q)
        return cls(grid, cell_class, classes, delta, codes == SATISFIED, dead, start_cell, q0)

    @property
    def n_states(self) -> int:
        """Number of monitor states Q."""
        return int(self.delta.shape[0])

    def search(self) -> np.ndarray | None:
        """Product ids along a shortest accepting run from the start, (L,); None if none exists.

        The edges of the product over the live, reachable monitor states are built at once with
        numpy (weights: the move length in cells, 1 or sqrt 2; waiting costs ``WAIT_COST``, it
        only adds a sample) and searched with scipy's Dijkstra. A diagonal move is allowed only
        when the cells it passes between carry one of its two end labels, so no move cuts the
        corner of a third region. The run ends in a product state whose verdict, were the trace
        to end with that cell's valuation, is satisfied. Raises ConfigError when the product
        would exceed ``MAX_EDGES``.
        """
        from scipy import sparse  # imported here: `import ltlkit.synthesis` stays light
        from scipy.sparse import csgraph

        N, Q = self.grid.n_cells, self.n_states
        start = self.start_state * N + self.start_cell
        goal = self.goal[:, self.cell_class].ravel()  # (Q*N,)
        if goal[start]:
            return np.array([start])
        live = self.reachable_states()
        n_moves = self.grid.neighbours().shape[0]
        if live.size * N * n_moves > MAX_EDGES:
            raise ConfigError(f"the product has {live.size} automaton states x {N} cells, too "
                              "large to search; use a coarser resolution")
        nodes = (live[:, None] * N + np.arange(N)[None, :]).ravel()  # (Q_live*N,)
        costs = self.grid.move_lengths()  # (D,), row 0 is the wait move
        costs[0] = WAIT_COST
        dst, src, weight = self._expand(nodes, self.grid.neighbours(), costs,
                                        self.delta[:, self.cell_class])
        graph = sparse.csr_matrix((weight, (src, dst)), shape=(Q * N, Q * N))
        dist, pred = csgraph.dijkstra(graph, directed=True, indices=start,
                                      return_predecessors=True)
        dist = np.where(goal, dist, np.inf)
        end = int(np.argmin(dist))
        if not np.isfinite(dist[end]):
            return None
        path = [end]
        while path[-1] != start:
            path.append(int(pred[path[-1]]))
        return np.array(path[::-1], dtype=np.int64)

    def _expand(self, nodes: np.ndarray, moves: np.ndarray, costs: np.ndarray,
                next_state: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Live successors of product ``nodes (M,)`` under ``moves (D, N)`` (row 0: wait)
        costing ``costs (D,)``: flat (ids, sources, costs)."""
        N = self.grid.n_cells
        here = nodes % N  # (M,)
        cells = moves[:, here]  # (D, M)
        src = np.broadcast_to(nodes, cells.shape)
        cost = np.broadcast_to(costs[:, None], cells.shape)
        cls_here = self.cell_class[here]  # (M,)
        cls_to = np.where(cells >= 0, self.cell_class[cells], -1)  # (D, M)
        same = cls_to == cls_here[None, :]
        same[0] = False  # waiting reads the letter again
        ok = allowed_moves(self.grid, self.cell_class)[:, here]  # (D, M)
        cells, src, cost, same = cells[ok], src[ok], cost[ok], same[ok]
        q = src // N
        states = np.where(same, q, next_state[q, cells])
        live = ~self.dead[states]
        return (states * N + cells)[live], src[live], cost[live]

    def reachable_states(self) -> np.ndarray:
        """Live monitor states reachable from the start state over any letters, (R,)."""
        reach = np.zeros(self.n_states, dtype=bool)
        reach[self.start_state] = not self.dead[self.start_state]
        while True:
            nxt = np.unique(self.delta[reach].ravel())
            nxt = nxt[~self.dead[nxt]]
            if reach[nxt].all():
                return np.flatnonzero(reach)
            reach[nxt] = True


def labelled_with_start(workspace: Workspace, resolution: float,
                        start: np.ndarray) -> tuple[Grid, np.ndarray, np.ndarray, int, int]:
    """The labelled grid with the start cell given the start point's own valuation:
    ``(grid, classes (K, n_ap), cell_class (N,), start_cell, start_class)`` (a class is
    added when the start's valuation labels no cell centre)."""
    grid, classes, cell_class = labelled_grid(workspace, resolution)
    v0 = workspace.label(start[None])  # (1, n_ap)
    same = np.flatnonzero(np.all(classes == v0, axis=1))
    if same.size:
        k0 = int(same[0])
    else:
        classes, k0 = np.concatenate([classes, v0], axis=0), len(classes)
    start_cell = int(grid.cell_of(start[None])[0])
    cell_class = cell_class.copy()
    cell_class[start_cell] = k0
    return grid, classes, cell_class, start_cell, k0


def allowed_moves(grid: Grid, cell_class: np.ndarray) -> np.ndarray:
    """``(D, N)`` bool: move ``row`` of :meth:`Grid.neighbours` from each cell stays on the
    grid and, when diagonal, does not cut the corner of a third label class (the cells it
    passes between carry one of its two end labels)."""
    moves = grid.neighbours()  # (D, N)
    ok = moves >= 0
    cls_to = np.where(ok, cell_class[np.maximum(moves, 0)], -1)  # (D, N)
    for row, sides in enumerate(grid.between_moves()):
        if sides:
            side = cell_class[np.maximum(moves[sides], 0)]  # (s, N)
            ok[row] &= np.all((side == cell_class) | (side == cls_to[row]), axis=0)
    return ok
