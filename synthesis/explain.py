"""Why a product has no accepting run, in workspace terms.

A label class is *forbidden* when reading it from every live, reachable monitor state leads to a
dead state (``G !stove`` forbids every class where ``stove`` holds). The regions that cover the
forbidden classes are named; then each region the formula mentions is looked up on the grid
with and without the forbidden cells: absent at this resolution, lying wholly inside forbidden
regions, or cut off from the start by them.

For a lasso plan (:func:`explain_lasso`) the same per-region reasons come first; then the
formula's Büchi automaton is read over the valuations the grid has: either it has no accepting
cycle over them at all (the guards of its accepting edges hold in no cell), or every accepting
cycle must visit some propositions and stay out of some regions, and no cycle on the grid that
the start can reach does (a finer grid may find a corridor).
"""
from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:  # pragma: no cover
    from ltlkit._spot.buchi import BuchiTables

    from .lasso_product import LassoProduct
    from .product import Product

__all__ = ["explain", "explain_lasso", "forbidden_classes", "forbidden_names", "quote"]


def quote(names: Sequence[str], joiner: str = "or") -> str:
    """```a`, `b` or `c``` for messages."""
    items = [f"`{n}`" for n in names]
    if len(items) <= 1:
        return "".join(items)
    return ", ".join(items[:-1]) + f" {joiner} " + items[-1]


def forbidden_classes(product: Product) -> np.ndarray:
    """Classes whose valuation kills the monitor from every reachable live state, (K,) bool."""
    live = product.reachable_states()
    if live.size == 0:
        return np.ones(len(product.classes), dtype=bool)
    return np.all(product.dead[product.delta[live]], axis=0)


def forbidden_names(product: Product | LassoProduct, aps: Sequence[str], forbidden: np.ndarray,
                    prefer: Sequence[str] = ()) -> list[str]:
    """A small set of propositions whose classes cover the forbidden ones (greedy set cover).

    Only propositions all of whose present classes are forbidden qualify; names in ``prefer``
    (the formula's own) win ties.
    """
    present = np.zeros(len(product.classes), dtype=bool)
    present[np.unique(product.cell_class)] = True
    todo = forbidden & present
    rank = {name: (0 if name in prefer else 1, i) for i, name in enumerate(aps)}
    cands = [j for j, _ in enumerate(aps)
             if product.classes[present, j].any()
             and np.all(forbidden[present & product.classes[:, j]])]
    chosen: list[str] = []
    while todo.any() and cands:
        best = max(cands, key=lambda j: (int(np.sum(todo & product.classes[:, j])),
                                         -rank[aps[j]][0], -rank[aps[j]][1]))
        gain = todo & product.classes[:, best]
        if not gain.any():
            break
        chosen.append(aps[best])
        todo &= ~gain
        cands.remove(best)
    return chosen


def _reachable_cells(product: Product, allowed: np.ndarray) -> np.ndarray:
    """Cells connected to the start through allowed cells (king moves), (N,) bool."""
    from scipy import sparse
    from scipy.sparse import csgraph

    N = product.grid.n_cells
    mask = allowed.copy()
    mask[product.start_cell] = True
    nbr = product.grid.neighbours()[1:]  # (D-1, N)
    src = np.broadcast_to(np.arange(N), nbr.shape)
    keep = (nbr >= 0) & mask[src] & mask[np.maximum(nbr, 0)]
    graph = sparse.csr_matrix((np.ones(int(keep.sum())), (src[keep], nbr[keep])), shape=(N, N))
    order = csgraph.breadth_first_order(graph, product.start_cell, directed=True,
                                        return_predecessors=False)
    reach = np.zeros(N, dtype=bool)
    reach[order] = True
    return reach


def explain(product: Product, aps: Sequence[str], formula_aps: Sequence[str],
            resolution: float) -> tuple[list[str], bool]:
    """Reasons the product has no accepting run, and whether a finer grid might find one.

    Returns ``(reasons, refine)``; ``refine`` is true when a formula proposition holds in no
    cell or is cut off from the start at this resolution (a finer grid may find it, or a
    corridor to it).
    """
    reasons, refine, banned = _region_reasons(product, aps, formula_aps, resolution)
    if not reasons:
        where = f"; it forbids {quote(banned, 'and')}" if banned else ""
        reasons.append("every region the formula names is reachable, but no route visits them "
                       f"in an order the specification accepts{where}")
    return reasons, refine


def _region_reasons(product: Product, aps: Sequence[str], formula_aps: Sequence[str],
                    resolution: float) -> tuple[list[str], bool, list[str]]:
    """Per formula proposition: absent from the grid, inside forbidden regions or cut off
    from the start by them; ``(reasons, refine, forbidden names)``."""
    forbidden = forbidden_classes(product)
    banned = forbidden_names(product, aps, forbidden, prefer=formula_aps)
    cell_vals = product.classes[product.cell_class]  # (N, n_ap)
    allowed = ~forbidden[product.cell_class]  # (N,)
    reach = _reachable_cells(product, allowed)
    reasons: list[str] = []
    refine = False
    for name in formula_aps:
        if name in banned or name not in aps:
            continue
        has = cell_vals[:, list(aps).index(name)]  # (N,)
        if not has.any():
            refine = True
            reasons.append(f"`{name}` covers no cell of the {resolution:g} grid (too small for "
                           "this resolution)")
        elif not (has & allowed).any():
            inside = [b for b in banned if cell_vals[has, list(aps).index(b)].any()] or banned
            reasons.append(f"every cell of `{name}` also lies in {quote(inside)}, which the "
                           "specification forbids")
        elif not (has & reach).any():
            refine = True
            reasons.append(f"every route from the start to `{name}` enters {quote(banned)} "
                           f"(on the {resolution:g} grid)")
    return reasons, refine, banned


# -- lasso plans ------------------------------------------------------------------------------

def explain_lasso(product: LassoProduct, buchi: BuchiTables, monitor_product: Product,
                  aps: Sequence[str], formula_aps: Sequence[str],
                  resolution: float) -> tuple[list[str], bool]:
    """Reasons no accepting cycle is reachable in the Büchi ``product``, and whether a finer
    grid might find one (``monitor_product``: the deterministic monitor's product on the same
    grid, for the regions the formula forbids outright).

    First the regions themselves (:func:`explain`'s per-proposition reasons); then, on the
    automaton alone over the valuations the grid has: no accepting cycle at all (the guards
    it needs hold in no cell), or the propositions every accepting cycle must visit and the
    regions it must stay out of, which no cycle on the grid manages.
    """
    reasons, refine, _ = _region_reasons(monitor_product, aps, formula_aps, resolution)
    if reasons:
        return reasons, refine
    cols = [list(aps).index(a) for a in buchi.aps]
    reads = buchi.edges_on(product.classes[:, cols])  # (M, K)
    present = np.zeros(len(product.classes), dtype=bool)
    present[np.unique(product.cell_class)] = True
    k0 = int(product.cell_class[product.start_cell])
    first = np.unique(buchi.edge_dst[(buchi.edge_src == buchi.initial) & reads[:, k0]])
    usable = _cycle_edges(buchi, reads, present, first)  # (M,) on a reachable accepting SCC
    if not usable.any():
        needed = sorted({buchi.guard_text[g] for g in
                         buchi.edge_guard[_cycle_edges(buchi, None, None, first) & buchi.edge_acc]})
        what = (f": every accepting cycle of its Büchi automaton reads {quote(needed)}, "
                "which no cell satisfies" if needed else "")
        return [f"no infinite sequence of the valuations on the {resolution:g} grid satisfies "
                f"the formula{what}"], False
    on_cycle = (reads[usable] & present).any(axis=0)  # (K,) classes some accepting cycle reads
    banned = forbidden_names(product, aps, present & ~on_cycle, prefer=formula_aps)
    needed = [name for name in formula_aps if name in aps and not _cycle_edges(
        buchi, reads, present, first,
        cycle=present & ~product.classes[:, list(aps).index(name)]).any()]
    must = " and ".join(x for x in (f"visit {quote(needed, 'and')}" if needed else "",
                                    f"stay out of {quote(banned, 'and')}" if banned else "") if x)
    if must:
        return [f"every accepting cycle must {must}, and no cycle on the {resolution:g} grid "
                "that the start can reach does"], True
    return [f"no accepting cycle is reachable from the start on the {resolution:g} grid"], True


def _cycle_edges(buchi: BuchiTables, reads: np.ndarray | None, reach: np.ndarray | None,
                 first: np.ndarray, cycle: np.ndarray | None = None) -> np.ndarray:
    """``(M,)`` bool: automaton edges on a cycle through an accepting edge that reads only
    classes in ``cycle`` (default ``reach``), in the part reachable from the states ``first``
    over edges reading classes in ``reach`` (None: every edge, every class)."""
    from scipy import sparse
    from scipy.sparse import csgraph

    Q, M = buchi.n_states, len(buchi.edge_src)

    def usable(classes: np.ndarray | None) -> np.ndarray:
        if reads is None or classes is None:
            return np.ones(M, dtype=bool)
        return (reads & classes).any(axis=1)  # (M,)

    def graph(edges: np.ndarray) -> Any:  # scipy.sparse.csr_matrix (Q, Q)
        return sparse.csr_matrix((np.ones(int(edges.sum())),
                                  (buchi.edge_src[edges], buchi.edge_dst[edges])), shape=(Q, Q))

    seen = np.zeros(Q, dtype=bool)
    if first.size:
        dist = csgraph.shortest_path(graph(usable(reach)), unweighted=True, indices=first)
        seen = np.isfinite(np.atleast_2d(dist)).any(axis=0)
    edges = usable(reach if cycle is None else cycle)
    _, scc = csgraph.connected_components(graph(edges), directed=True, connection="strong")
    inner = edges & (scc[buchi.edge_src] == scc[buchi.edge_dst]) & seen[buchi.edge_src]
    good = np.zeros(Q, dtype=bool)  # SCCs with an accepting edge inside
    good[scc[buchi.edge_src[inner & buchi.edge_acc]]] = True
    return inner & good[scc[buchi.edge_src]]
