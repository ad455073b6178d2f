"""``L_spec``: the differentiable satisfaction surrogate as a training loss.

:class:`SpecLoss` turns a batch of scaled displacements ``(N, T, 2)`` (what the decoders emit)
into workspace points, scores each row with the surrogate robustness of its sample's formula in
its sample's own layout (``sample.workspace``; the run's workspace when a sample has none), and
returns the mean hinge ``max(0, margin - robustness)``: zero for a trajectory inside its
formula by ``margin``, growing with how far it is from satisfying it. The batch's ``index``
names each row's sample. Rows are grouped by formula: the propositions' signed distances are
taken per layout, the formula's min/max tree once per group.
"""
from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import torch
from torch import Tensor

from ltlkit.neural.evaluation.surrogate import Surrogate

__all__ = ["SpecLoss", "scaled_to_points"]

_MAX_SIDES = 16  # halfspace rows per region after padding (a box has 4, a polygon its edges)
_FAR = 1e3  # a padding halfspace's offset: never the binding one

def scaled_to_points(scaler: Any, scaled: Tensor, start: Tensor) -> Tensor:
    """Scaled displacements ``(N, T, 2)`` → workspace points ``(N, T, 2)`` from ``start
    (N, 2)``, differentiably (the torch twin of :func:`~ltlkit.neural.training.pathways.
    to_absolute`; step 0 is the start)."""
    lo, span, a, width = (torch.as_tensor(v, dtype=scaled.dtype, device=scaled.device)
                          for v in scaler._scale())
    d = lo + (scaled - a) / width * span  # (N, T, 2)
    d = torch.cat([torch.zeros_like(d[:, :1]), d[:, 1:]], dim=1)
    return start[:, None, :].to(d) + torch.cumsum(d, dim=1)


def skeleton(formula: Any) -> tuple[str, tuple[str, ...]]:
    """``formula`` with its propositions renamed ``p0, p1, ...`` (first occurrence order), as
    text, and the propositions in that order."""
    from ltlkit.formula import Formula
    from ltlkit.grammar.ast import Atom, walk

    f = Formula.coerce(formula)
    order: list[str] = []
    for node in walk(f.node):
        if isinstance(node, Atom) and node.name not in order:
            order.append(node.name)
    slots = {name: f"p{i}" for i, name in enumerate(order)}
    return str(Formula(_rename(f.node, slots))), tuple(order)


def _rename(node: Any, slots: dict[str, str]) -> Any:
    from ltlkit.grammar.ast import Atom, Binary, Bounded, NextN, Unary

    if isinstance(node, Atom):
        return Atom(slots[node.name])
    if isinstance(node, Unary):
        return Unary(node.op, _rename(node.arg, slots))
    if isinstance(node, Binary):
        return Binary(node.op, _rename(node.left, slots), _rename(node.right, slots))
    if isinstance(node, NextN):
        return NextN(node.n, _rename(node.arg, slots), node.strong)
    if isinstance(node, Bounded):
        return Bounded(node.op, node.lo, node.hi, _rename(node.arg, slots), node.strong)
    return node  # Const


class SpecLoss:
    """Mean ``max(0, margin - robustness)`` of decoded rows against their samples' formulas."""

    def __init__(self, samples: Sequence[Any], scaler: Any, workspace: Any, *,
                 margin: float = 0.02, temperature: float = 0.01) -> None:
        self.samples = list(samples)
        self.scaler = scaler
        self.workspace = workspace
        self.margin = float(margin)
        self.temperature = float(temperature)
        self._cache: dict[tuple[str, str], Surrogate] = {}  # (formula, layout hash)
        self._by_index: dict[int, Surrogate] = {}
        # per sample: its formula with the propositions renamed p0, p1, ... in order of first
        # occurrence, and the propositions in slot order ("F(a & F b)" and "F(c & F d)" share
        # one skeleton, so one batched evaluation)
        self._skeletons = [skeleton(s.formula) for s in self.samples]
        self._trees: dict[str, Surrogate] = {}
        self._tables_by_index: dict[int, dict[str, tuple[Tensor, Tensor, Tensor, Tensor]]] = {}

    def surrogate(self, i: int) -> Surrogate:
        """The (cached) surrogate of sample ``i``: its formula in its layout."""
        found = self._by_index.get(i)
        if found is None:
            s = self.samples[i]
            ws = s.workspace if getattr(s, "workspace", None) is not None else self.workspace
            key = (str(s.formula), ws.content_hash())
            found = self._cache.get(key)
            if found is None:
                found = self._cache[key] = Surrogate(s.formula, ws,
                                                     temperature=self.temperature)
            self._by_index[i] = found
        return found

    def _tables(self, i: int) -> dict[str, tuple[Tensor, Tensor, Tensor, Tensor]]:
        """Per proposition of sample ``i``'s formula, its regions in its layout as padded
        tensors: cells ``A (R, M, d)``, ``b (R, M)`` (padding rows never bind) and discs
        ``centers (R', d)``, ``radii (R',)``; cached."""
        found = self._tables_by_index.get(i)
        if found is None:
            sur = self.surrogate(i)
            found = {}
            for ap in sur.formula.aps:
                cells = [r for r in sur.workspace.regions_with(ap) if r.kind != "disc"]
                discs = [r for r in sur.workspace.regions_with(ap) if r.kind == "disc"]
                A = torch.zeros(len(cells), _MAX_SIDES, 2, dtype=torch.float64)
                b = torch.full((len(cells), _MAX_SIDES), _FAR, dtype=torch.float64)
                for k, r in enumerate(cells):
                    a_k, b_k = r.halfspaces()
                    A[k, :len(b_k)] = torch.as_tensor(a_k)
                    b[k, :len(b_k)] = torch.as_tensor(b_k)
                centers = torch.tensor([r.center for r in discs], dtype=torch.float64
                                       ).reshape(-1, 2)
                radii = torch.tensor([r.radius for r in discs], dtype=torch.float64)
                found[ap] = (A, b, centers, radii)
            self._tables_by_index[i] = found
        return found

    def atoms(self, points: Tensor, index: Sequence[int]) -> dict[str, Tensor]:
        """Signed distances ``(G, T)`` of rows ``points (G, T, 2)`` to each slot ``p0, p1, ...``
        of their (shared) formula skeleton, row g in the layout of sample ``index[g]`` with
        its own propositions in the slots: one batched op per slot and region kind."""
        tables = [self._tables(i) for i in index]
        names = [self._skeletons[i][1] for i in index]  # per row: the proposition per slot
        out = {}
        for slot in range(len(names[0])):
            per = [t[n[slot]] for t, n in zip(tables, names, strict=True)]
            parts = []  # (rows (P,), distance (P, T)) per region kind
            cell_rows = [g for g, t in enumerate(per) for _ in range(t[0].shape[0])]
            if cell_rows:
                A = torch.cat([t[0] for t in per]).to(points)  # (P, M, 2)
                b = torch.cat([t[1] for t in per]).to(points)  # (P, M)
                x = points[cell_rows]  # (P, T, 2)
                parts.append((cell_rows, (b[:, None, :] - x @ A.transpose(1, 2)).amin(-1)))
            disc_rows = [g for g, t in enumerate(per) for _ in range(t[3].shape[0])]
            if disc_rows:
                c = torch.cat([t[2] for t in per]).to(points)  # (P', 2)
                r = torch.cat([t[3] for t in per]).to(points)  # (P',)
                x = points[disc_rows]
                dist = torch.sqrt(((x - c[:, None]) ** 2).sum(-1) + 1e-12)
                parts.append((disc_rows, r[:, None] - dist))
            rows = torch.tensor([g for p in parts for g in p[0]], device=points.device)
            vals = torch.cat([p[1] for p in parts])  # (P + P', T)
            init = torch.full(points.shape[:2], -_FAR, dtype=points.dtype,
                              device=points.device)
            out[f"p{slot}"] = init.scatter_reduce(0, rows[:, None].expand_as(vals), vals, "amax",
                                          include_self=False)  # (G, T)
        return out

    def robustness(self, scaled: Tensor, batch: dict[str, Tensor]) -> Tensor:
        """Robustness ``(N,)`` of each row of ``scaled`` (N, T, 2) for its sample."""
        points = scaled_to_points(self.scaler, scaled, batch["start"])  # (N, T, 2)
        index = [int(i) for i in batch["index"]]
        groups: dict[str, list[int]] = {}  # rows per formula skeleton (one min/max tree)
        for row, i in enumerate(index):
            groups.setdefault(self._skeletons[i][0], []).append(row)
        out = torch.zeros(len(index), dtype=points.dtype, device=points.device)
        for skeleton, rows in groups.items():
            atoms = self.atoms(points[rows], [index[r] for r in rows])
            tree = self._trees.get(skeleton)
            if tree is None:
                tree = self._trees[skeleton] = Surrogate(skeleton, None,
                                                         temperature=self.temperature)
            rho = tree.trace_from_atoms(atoms)[:, 0]  # (G,)
            out = out.index_put((torch.tensor(rows, device=points.device),), rho)
        return out

    def __call__(self, scaled: Tensor, batch: dict[str, Tensor]) -> Tensor:
        return torch.relu(self.margin - self.robustness(scaled, batch)).mean()
