"""Grounded proposition features: where each of a formula's propositions is in a layout.

The LTL tokens name propositions, not where they are; a sample's layout is randomized, so a
model that reads only the names puts its trajectories where the training layouts usually had
things. :func:`grounding_features` gives it the geometry: one row per region of each of the
formula's propositions, in the sample's own workspace, relative to the trajectory's start::

    (cx - sx, cy - sy, hx, hy, polarity)

(centroid minus start and half-extents of the region's bounding box, workspace units;
``polarity`` +1 when the proposition occurs only un-negated in the formula, -1 only negated,
0 both), with the proposition's slot (its order of first occurrence in the formula, as
:func:`~ltlkit.neural.training.spec_loss.skeleton` numbers them) and a mask. A proposition's
regions (a distractor ``bowl_2`` carries ``bowl``) come nearest to the start first; at most
:data:`GROUND_TOKENS` rows, the propositions taking turns so that each gets its nearest region
before any gets a second. The data loader builds them from ``sample.workspace`` and
:class:`~ltlkit.neural.pretrained.TrajectorySampler` from the user's workspace, with this one
function.
"""
from __future__ import annotations

from typing import Any

import numpy as np

__all__ = ["GROUND_FEATURES", "GROUND_SLOTS", "GROUND_TOKENS", "grounding_features",
           "polarities"]

GROUND_TOKENS = 8  # rows per sample (the kitchen's formulas name at most 4 propositions)
GROUND_SLOTS = 8  # proposition slots a model embeds (slot >= GROUND_SLOTS shares the last)
GROUND_FEATURES = 5  # dx, dy, hx, hy, polarity


def polarities(formula: Any) -> dict[str, int]:
    """Per proposition of ``formula``: +1 when it occurs only un-negated, -1 only negated
    (under ``!`` or the left of ``->``), 0 both or under ``<->``/``xor``."""
    from ltlkit.formula import Formula
    from ltlkit.grammar.ast import Atom, Binary, children

    seen: dict[str, set[int]] = {}
    stack: list[tuple[Any, int]] = [(Formula.coerce(formula).node, 1)]
    while stack:
        node, sign = stack.pop()
        if isinstance(node, Atom):
            seen.setdefault(node.name, set()).add(sign)
            continue
        if getattr(node, "op", None) == "!":
            stack.extend((c, -sign) for c in children(node))
        elif isinstance(node, Binary) and node.op == "->":
            stack += [(node.left, -sign), (node.right, sign)]
        elif isinstance(node, Binary) and node.op in ("<->", "xor"):
            stack += [(node.left, 0), (node.right, 0)]
        else:
            stack.extend((c, sign) for c in children(node))
    return {ap: (next(iter(s)) if len(s) == 1 else 0) for ap, s in seen.items()}


def grounding_features(formula: Any, workspace: Any, start: Any,
                       tokens: int = GROUND_TOKENS
                       ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(features (tokens, 5) float32, slots (tokens,) int64, mask (tokens,) bool)`` of
    ``formula``'s propositions in ``workspace`` from ``start`` (2,); see the module doc.

    A proposition the workspace lacks gets no row (the formula is then not the workspace's,
    which :func:`ltlkit.generate` reports itself); rows past the last real one are zeros with
    the mask False.
    """
    from ltlkit.formula import Formula
    from ltlkit.grammar.ast import Atom, walk

    feats = np.zeros((tokens, GROUND_FEATURES), np.float32)
    slots = np.zeros(tokens, np.int64)
    mask = np.zeros(tokens, bool)
    if workspace is None or getattr(workspace, "dim", 2) != 2:
        return feats, slots, mask
    s = np.asarray(start, dtype=float).reshape(-1)[:2]
    order: list[str] = []  # first occurrence, as spec_loss.skeleton numbers the slots
    for node in walk(Formula.coerce(formula).node):
        if isinstance(node, Atom) and node.name not in order:
            order.append(node.name)
    pol = polarities(formula)
    have = set(workspace.aps)
    per: list[list[np.ndarray]] = []  # per slot: its regions' rows, nearest first
    for ap in order:
        rows = []
        for r in (workspace.regions_with(ap) if ap in have else ()):
            lo, hi = r.bbox
            c = np.asarray(r.centroid, dtype=float)
            rows.append(np.array([c[0] - s[0], c[1] - s[1], (hi[0] - lo[0]) / 2,
                                  (hi[1] - lo[1]) / 2, pol.get(ap, 0)], np.float32))
        rows.sort(key=lambda v: float(np.hypot(v[0], v[1])))
        per.append(rows)
    k = 0
    for rank in range(max((len(r) for r in per), default=0)):
        for slot, rows in enumerate(per):
            if rank < len(rows) and k < tokens:
                feats[k], slots[k], mask[k] = rows[rank], slot, True
                k += 1
    return feats, slots, mask
