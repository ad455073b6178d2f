"""Metrics against values computed by hand on small arrays."""
from __future__ import annotations

import numpy as np
import pytest

from ltlkit.neural.evaluation.metrics import (
    ade,
    exact_match,
    fde,
    paren_balance,
    prefix_accuracy,
    semantic_accuracy,
    trajectory_errors,
    validity,
)

GT = np.zeros((2, 3, 2))  # two trajectories of three steps at the origin
PRED = np.array([[[3.0, 4.0], [0.0, 0.0], [0.0, 1.0]],  # distances 5, 0, 1
                 [[0.0, 0.0], [0.0, 2.0], [0.0, 0.0]]])  # distances 0, 2, 0


def test_ade_fde_by_hand():
    assert ade(PRED, GT) == pytest.approx(((5 + 0 + 1) / 3 + (0 + 2 + 0) / 3) / 2)
    assert fde(PRED, GT) == pytest.approx((1 + 0) / 2)


def test_mask_selects_real_steps_and_last_real_step():
    mask = np.array([[True, True, False], [True, True, True]])
    assert ade(PRED, GT, mask) == pytest.approx(((5 + 0) / 2 + 2 / 3) / 2)
    assert fde(PRED, GT, mask) == pytest.approx((0 + 0) / 2)  # step 1 of the first, 2 of second


def test_mean_and_best_of_k():
    far = PRED * 2  # sample 2: every distance doubled
    stack = np.stack([PRED, far])  # (K=2, B, T, d)
    single = ade(PRED, GT)
    assert ade(stack, GT) == pytest.approx(1.5 * single)  # mean over samples
    assert ade(stack, GT, reduce="best") == pytest.approx(single)
    assert fde(stack, GT, reduce="best") == pytest.approx(fde(PRED, GT))
    errors = trajectory_errors(stack, GT)
    assert errors["ade_best"] <= errors["ade"] and errors["fde"] == pytest.approx(0.75)


@pytest.mark.parametrize("pred, gt, mask, match", [
    (np.zeros((2, 3, 2)), np.zeros((2, 4, 2)), None, "does not match"),
    (np.zeros((2, 3, 2)), np.zeros((2, 3, 2)), np.ones((2, 2), bool), "mask"),
    (np.zeros((2, 3, 2)), np.zeros((2, 3, 2)), np.zeros((2, 3), bool), "at least one"),
])
def test_bad_trajectory_inputs(pred, gt, mask, match):
    with pytest.raises(ValueError, match=match):
        ade(pred, gt, mask)


def test_bad_reduce():
    with pytest.raises(ValueError, match="reduce"):
        ade(PRED, GT, reduce="median")  # type: ignore[arg-type]


def test_exact_and_prefix_accuracy_by_hand():
    ref = [["F", "(", "a", ")"], ["G", "b"]]
    pred = [["F", "(", "b", ")"], ["G", "b"]]
    assert exact_match(pred, ref) == 0.5
    assert prefix_accuracy(pred, ref) == pytest.approx((2 / 4 + 1) / 2)
    assert prefix_accuracy([[]], [[]]) == 1.0
    assert prefix_accuracy([["x"]], [[]]) == 0.0


def test_paren_balance_by_hand():
    assert paren_balance(["F(a & F(b))", "F(a", ")a(", "G b"]) == pytest.approx(2 / 4)
    assert paren_balance([["(", "a", ")"]]) == 1.0


@pytest.mark.parametrize("fn, args, match", [
    (exact_match, ([["a"]], [["a"], ["b"]]), "1 predictions for 2"),
    (prefix_accuracy, ([], []), "no sequences"),
    (paren_balance, ([],), "no sequences"),
    (validity, ([],), "no formulas"),
])
def test_bad_sequence_inputs(fn, args, match):
    with pytest.raises(ValueError, match=match):
        fn(*args)


def test_validity_counts_parse_failures():
    pytest.importorskip("ltlkit.formula")
    assert validity(["F a", "G (b", "a U b", "&&"]) == 0.5


def test_semantic_accuracy_uses_language_equivalence():
    pytest.importorskip("ltlkit.formula")
    pred = ["F(a & F b) & G !c", "G !c & F(a & F b)", "F b", "F (a"]
    ref = ["F(a & F b) & G !c"] * 4
    out = semantic_accuracy(pred, ref)
    assert out["semantic_accuracy"] == 0.5  # the reordered conjunction is equivalent
    assert out["parse_failures"] == 1.0
    assert semantic_accuracy(["!(F a)"], ["G !a"])["semantic_accuracy"] == 1.0
