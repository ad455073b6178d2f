"""Metrics of the two pathways (numpy only, no torch).

Trajectories (normalized workspace coordinates, arrays ``(B, T, d)`` or ``(K, B, T, d)`` for K
samples per condition, optional step mask ``(B, T)``):

- :func:`ade`: mean L2 distance over the real steps;
- :func:`fde`: L2 distance at the last real step;

each with ``reduce="mean"`` (mean over steps, samples and conditions: the convention of the
tables, as in the paper) or ``reduce="best"`` (best-of-K: per condition the sample with the
lowest error, then the mean over conditions).

LTL sequences (token lists or formula strings): :func:`exact_match`, :func:`prefix_accuracy`,
:func:`paren_balance`, :func:`validity` and :func:`semantic_accuracy` (Spot language
equivalence, parse failures counted as wrong).
"""
from __future__ import annotations

from collections.abc import Hashable, Sequence
from typing import Literal

import numpy as np

from ltlkit.errors import ConfigError, DataError, FormulaError, LtlkitError, TrajectoryError

__all__ = [
    "ade",
    "exact_match",
    "fde",
    "paren_balance",
    "prefix_accuracy",
    "semantic_accuracy",
    "trajectory_errors",
    "validity",
]

Reduce = Literal["mean", "best"]


def _prepare(pred: np.ndarray, gt: np.ndarray, mask: np.ndarray | None
             ) -> tuple[np.ndarray, np.ndarray]:
    """Per-step distances (K, B, T) and the mask (B, T) as floats."""
    pred = np.asarray(pred, dtype=float)
    gt = np.asarray(gt, dtype=float)
    if pred.ndim == gt.ndim:
        pred = pred[None]  # (1, B, T, d)
    if pred.ndim != 4 or pred.shape[1:] != gt.shape:
        raise TrajectoryError(f"pred {pred.shape} does not match ground truth {gt.shape} "
                              "(expected (B, T, d) or (K, B, T, d))")
    m = np.ones(gt.shape[:2], bool) if mask is None else np.asarray(mask, bool)
    if m.shape != gt.shape[:2]:
        raise TrajectoryError(f"mask {m.shape} does not match trajectories {gt.shape[:2]}")
    if not m.any(1).all():
        raise TrajectoryError("every trajectory needs at least one real step in the mask")
    dist = np.linalg.norm(pred - gt[None], axis=-1)  # (K, B, T)
    return dist, m.astype(float)


def _reduce(per: np.ndarray, reduce: Reduce) -> float:
    """per (K, B) errors → one number."""
    if reduce == "mean":
        return float(per.mean())
    if reduce == "best":
        return float(per.min(0).mean())
    raise ConfigError(f"reduce must be 'mean' or 'best', got {reduce!r}")


def ade(pred: np.ndarray, gt: np.ndarray, mask: np.ndarray | None = None, *,
        reduce: Reduce = "mean") -> float:
    """Average displacement error: mean L2 over real steps (``mask`` True), see module doc."""
    dist, m = _prepare(pred, gt, mask)
    per = (dist * m).sum(-1) / m.sum(-1)  # (K, B)
    return _reduce(per, reduce)


def fde(pred: np.ndarray, gt: np.ndarray, mask: np.ndarray | None = None, *,
        reduce: Reduce = "mean") -> float:
    """Final displacement error: L2 at each trajectory's last real step, see module doc."""
    dist, m = _prepare(pred, gt, mask)
    last = m.shape[1] - 1 - np.argmax(m[:, ::-1], axis=1)  # (B,) index of the last real step
    per = dist[:, np.arange(m.shape[0]), last]  # (K, B)
    return _reduce(per, reduce)


def trajectory_errors(pred: np.ndarray, gt: np.ndarray,
                      mask: np.ndarray | None = None) -> dict[str, float]:
    """``ade``, ``fde`` (mean convention) and ``ade_best``, ``fde_best`` (best-of-K)."""
    return {"ade": ade(pred, gt, mask), "fde": fde(pred, gt, mask),
            "ade_best": ade(pred, gt, mask, reduce="best"),
            "fde_best": fde(pred, gt, mask, reduce="best")}


def _pairs(pred: Sequence, ref: Sequence) -> None:
    if len(pred) != len(ref):
        raise DataError(f"{len(pred)} predictions for {len(ref)} references")
    if not len(ref):
        raise DataError("no sequences to score")


def exact_match(pred: Sequence[Sequence[Hashable]], ref: Sequence[Sequence[Hashable]]) -> float:
    """Share of predictions identical to their reference (token lists or strings)."""
    _pairs(pred, ref)
    return float(np.mean([list(p) == list(r) for p, r in zip(pred, ref, strict=False)]))


def prefix_accuracy(pred: Sequence[Sequence[Hashable]],
                    ref: Sequence[Sequence[Hashable]]) -> float:
    """Mean over pairs of (length of the common prefix) / (length of the reference).

    1.0 for an exact match; a prediction that goes wrong at token ``i`` of a reference of ``n``
    tokens scores ``i / n``. An empty reference scores 1 if the prediction is empty too.
    """
    _pairs(pred, ref)
    scores = []
    for p, r in zip(pred, ref, strict=False):
        p, r = list(p), list(r)
        n = 0
        while n < min(len(p), len(r)) and p[n] == r[n]:
            n += 1
        scores.append(n / len(r) if r else float(not p))
    return float(np.mean(scores))


def _balanced(tokens: Sequence[Hashable]) -> bool:
    depth = 0
    for tok in tokens:
        depth += (tok == "(") - (tok == ")")
        if depth < 0:
            return False
    return depth == 0


def paren_balance(seqs: Sequence[Sequence[Hashable]]) -> float:
    """Share of sequences whose parentheses balance (never closing more than opened).

    A sequence is a string (each character a token) or a list of token strings.
    """
    if not len(seqs):
        raise DataError("no sequences to score")
    return float(np.mean([_balanced(list(s)) for s in seqs]))


def _try_parse(text: object):
    from ltlkit.formula import Formula

    try:
        return Formula.coerce(text)  # type: ignore[arg-type]
    except LtlkitError:
        return None


def validity(texts: Sequence[object]) -> float:
    """Share of outputs that parse as LTL formulas (``Formula`` objects count as valid)."""
    if not len(texts):
        raise DataError("no formulas to score")
    return float(np.mean([_try_parse(t) is not None for t in texts]))


def semantic_accuracy(pred: Sequence[object], ref: Sequence[object]) -> dict[str, float]:
    """Share of predictions language-equivalent (Spot) to their reference.

    Returns ``{"semantic_accuracy", "parse_failures"}``; a prediction that does not parse counts
    as wrong and is counted in ``parse_failures`` (a number of outputs, not a share).
    """
    _pairs(pred, ref)
    right = failures = 0
    for p, r in zip(pred, ref, strict=False):
        fp = _try_parse(p)
        if fp is None:
            failures += 1
            continue
        fr = _try_parse(r)
        if fr is None:
            raise FormulaError(f"reference formula {r!r} does not parse")
        right += bool(fp.equivalent(fr))
    return {"semantic_accuracy": right / len(ref), "parse_failures": float(failures)}
