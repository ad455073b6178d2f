"""The differentiable satisfaction surrogate against the exact Monitor, and guided refinement."""
from __future__ import annotations

import numpy as np
import pytest
import torch

from ltlkit import Monitor, Workspace
from ltlkit.errors import ConfigError, FormulaError
from ltlkit.grammar.ast import Atom, Binary, Node, Unary
from ltlkit.neural.evaluation.surrogate import Surrogate, clamp_to_bounds, refine
from ltlkit.synthesis import plan

KITCHEN = Workspace.kitchen()
APS = ("onion", "cutting_board", "stove", "sink", "bowl", "pot", "counter", "knife")


def random_formula(rng: np.random.Generator, depth: int) -> Node:
    """A random formula over kitchen propositions: G F U X ! & | -> (finite semantics)."""
    if depth == 0 or rng.random() < 0.2:
        return Atom(str(rng.choice(APS)))
    op = str(rng.choice(["G", "F", "X", "!", "&", "|", "->", "U"]))
    if op in ("G", "F", "X", "!"):
        return Unary(op, random_formula(rng, depth - 1))  # type: ignore[arg-type]
    return Binary(op, random_formula(rng, depth - 1), random_formula(rng, depth - 1))  # type: ignore[arg-type]


def random_walks(rng: np.random.Generator, n: int, T: int = 40) -> np.ndarray:
    steps = rng.normal(0.0, 0.05, (n, T, 2))
    steps[:, 0] = 0.0
    return np.clip(rng.uniform(0, 1, (n, 1, 2)) + np.cumsum(steps, axis=1), 0.0, 1.0)


def _agreement(temperature: float, margin: float) -> tuple[float, float, int]:
    """(agreement where confident, share confident, formulas) over random formulas/trajectories."""
    rng = np.random.default_rng(14)
    agree = confident = total = 0
    formulas = 0
    from ltlkit.formula import Formula

    for _ in range(40):
        f = Formula(random_formula(rng, 3))
        formulas += 1
        pts = random_walks(rng, 48)
        verdict = Monitor(f, "finite", aps=KITCHEN.aps).check_batch(KITCHEN.label(pts)).satisfied
        rho = Surrogate(f, KITCHEN, temperature=temperature)(torch.as_tensor(pts)).numpy()
        conf = np.abs(rho) > margin
        agree += int(((rho > 0) == verdict)[conf].sum())
        confident += int(conf.sum())
        total += len(pts)
    return agree / max(confident, 1), confident / total, formulas


def test_exact_robustness_sign_is_the_monitor_verdict():
    rate, share, _ = _agreement(0.0, 1e-9)
    print(f"exact (temperature 0): agreement {rate:.4f} on {share:.1%} of pairs")
    assert share > 0.95 and rate == 1.0


def test_soft_robustness_agrees_with_the_monitor_where_confident():
    rate, share, n = _agreement(0.01, 0.05)
    print(f"soft (temperature 0.01, margin 0.05): agreement {rate:.4f} on {share:.1%} of "
          f"pairs, {n} random formulas")
    assert share > 0.5 and rate >= 0.99


@pytest.mark.parametrize("formula, inside, outside", [
    ("F onion", "onion", "stove"),
    ("G !stove", "sink", "stove"),
    ("X[!] onion", "onion", "stove"),
])
def test_sign_on_constructed_traces(formula, inside, outside):
    s = Surrogate(formula, KITCHEN, temperature=0.0)
    good = np.repeat(KITCHEN.region(inside).centroid[None, None], 5, axis=1)  # (1, 5, 2)
    bad = np.repeat(KITCHEN.region(outside).centroid[None, None], 5, axis=1)
    rho = s(torch.as_tensor(np.concatenate([good, bad]))).numpy()
    assert rho[0] > 0 > rho[1]


def test_weak_next_holds_at_the_last_step_and_strong_does_not():
    one = torch.as_tensor(KITCHEN.region("stove").centroid[None, None])  # (1, 1, 2)
    assert float(Surrogate("X onion", KITCHEN)(one)[0]) > 0
    assert float(Surrogate("X[!] onion", KITCHEN)(one)[0]) < 0


def test_bad_inputs_raise_typed_errors():
    with pytest.raises(FormulaError, match="does not define: moon"):
        Surrogate("F moon", KITCHEN)
    with pytest.raises(ConfigError, match="temperature"):
        Surrogate("F onion", KITCHEN, temperature=-1.0)
    with pytest.raises(ConfigError, match="points must be"):
        Surrogate("F onion", KITCHEN).robustness(torch.zeros(4, 3))


def test_clamp_to_bounds_keeps_the_start_and_meets_the_bounds():
    from ltlkit.synthesis.smoother import motion_stats

    x = torch.as_tensor(random_walks(np.random.default_rng(1), 8, 30)) * 3
    y = clamp_to_bounds(x, dt=0.1, vmax=0.5, amax=2.0).numpy()
    speed, accel = motion_stats(y, 0.1)
    assert np.all(speed <= 0.5 + 1e-9) and np.all(accel <= 2.0 + 1e-9)
    assert np.allclose(y[:, 0], x.numpy()[:, 0])
    ok = clamp_to_bounds(torch.as_tensor(y), dt=0.1, vmax=0.5, amax=2.0).numpy()
    assert np.allclose(ok, y)  # inside the bounds already: unchanged


def test_refinement_raises_satisfaction_of_perturbed_plans():
    """Plans pushed off their route (most no longer visit the onion) are pulled back by a few
    projected-gradient steps, staying near their raw selves and inside the bounds."""
    from ltlkit.synthesis.smoother import motion_stats

    spec = "F (onion & F cutting_board) & G !stove"
    base = plan(spec, KITCHEN, (0.1, 0.1), horizon=50).trajectory.points
    rng = np.random.default_rng(3)
    raw = base[None] + rng.normal(0, 0.01, (32, *base.shape)) + rng.uniform(-0.08, 0.08,
                                                                            (32, 1, 2))
    raw[:, 0] = base[0]
    from ltlkit.synthesis import Smoother

    pts = np.asarray(Smoother(50, 0.1, 1.0, 8.0).project(raw).points)
    monitor = Monitor(spec, "finite", aps=KITCHEN.aps)
    before = monitor.check_batch(KITCHEN.label(pts)).satisfied.mean()
    r = refine(pts, Surrogate(spec, KITCHEN), dt=0.1, vmax=1.0, amax=8.0, steps=12)
    after = monitor.check_batch(KITCHEN.label(r.points)).satisfied.mean()
    print(f"satisfied before {before:.2f}, after {after:.2f}; mean displacement "
          f"{r.displacement[r.moved].mean():.3f}")
    assert after >= before + 0.3 and after >= 0.9
    assert r.displacement.max() < 0.2
    speed, accel = motion_stats(r.points, 0.1)
    assert np.all(speed <= 1.0 + 1e-9) and np.all(accel <= 8.0 + 1e-9)
    assert np.array_equal(r.points[~r.moved], pts[~r.moved])  # confident samples stay put
