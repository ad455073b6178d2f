"""Why a product has no accepting run, in workspace terms.

A label class is *forbidden* when reading it from every live, reachable monitor state leads to a
dead state (``G !stove`` forbids every class where ``stove`` holds). The regions that cover the
forbidden classes are named; then each region the formula mentions is looked up on the grid
with and without the forbidden cells: absent at this resolution, lying wholly inside forbidden
regions, or cut off from the start by them.
"""
from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:  # pragma: no cover
    from .product import Product

__all__ = ["explain", "forbidden_classes", "forbidden_names", "quote"]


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


def forbidden_names(product: Product, aps: Sequence[str], forbidden: np.ndarray,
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
            resolution: float, semantics: str = "finite") -> tuple[list[str], bool]:
    """Reasons the product has no accepting run, and whether a finer grid might find one.

    Returns ``(reasons, refine)``; ``refine`` is true when a formula proposition holds in no
    cell or is cut off from the start at this resolution (a finer grid may find it, or a
    corridor to it).
    """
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
    if not reasons:
        where = f"; it forbids {quote(banned, 'and')}" if banned else ""
        reasons.append("every region the formula names is reachable, but no route visits them "
                       f"in an order the specification accepts{where}")
        if semantics == "lasso":
            reasons.append("under lasso semantics the robot stays where it stops: what must hold "
                           "infinitely often (G F ...) must hold together at its final point")
    return reasons, refine
