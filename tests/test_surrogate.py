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


def _perturbed_plans(spec: str, n: int = 16) -> np.ndarray:
    """The plan for ``spec`` shifted off its route and smoothed onto vmax 1, amax 8."""
    from ltlkit.synthesis import Smoother

    base = plan(spec, KITCHEN, (0.1, 0.1), horizon=50).trajectory.points
    rng = np.random.default_rng(3)
    raw = base[None] + rng.normal(0, 0.01, (n, *base.shape)) + rng.uniform(-0.08, 0.08,
                                                                           (n, 1, 2))
    raw[:, 0] = base[0]
    return np.asarray(Smoother(50, 0.1, 1.0, 8.0).project(raw).points)


def test_refinement_respects_the_displacement_bound():
    """A sample that would have to move further than ``max_displacement`` from its origin is
    never accepted; the accepted ones are within it, satisfy the formula and the bounds."""
    from ltlkit.synthesis.smoother import motion_stats

    spec = "F (onion & F cutting_board) & G !stove"
    pts = _perturbed_plans(spec)
    monitor = Monitor(spec, "finite", aps=KITCHEN.aps)
    seen: list[int] = []

    def accept(p: np.ndarray) -> np.ndarray:
        seen.append(len(p))
        return monitor.check_batch(KITCHEN.label(p)).satisfied

    for bound in (0.004, 0.03):
        r = refine(pts, Surrogate(spec, KITCHEN), dt=0.1, vmax=1.0, amax=8.0, steps=40,
                   max_displacement=bound, accept=accept)
        assert r.accepted is not None and r.done is not None
        assert np.all(r.displacement[r.accepted] <= bound)
        ok = monitor.check_batch(KITCHEN.label(r.points)).satisfied
        assert np.all(ok[r.accepted])
        speed, accel = motion_stats(r.points, 0.1)
        assert np.all(speed <= 1.0 + 1e-9) and np.all(accel <= 8.0 + 1e-9)
        # past the bound a sample stops moving: at most one step beyond it
        assert np.all(r.displacement[r.moved] <= bound + 0.1)
        if bound == 0.03:
            assert r.accepted.any()  # a few steps suffice for these


def test_refinement_stops_at_the_first_step_the_check_accepts():
    spec = "F (onion & F cutting_board) & G !stove"
    pts = _perturbed_plans(spec)
    surrogate = Surrogate(spec, KITCHEN)
    free = refine(pts, surrogate, dt=0.1, vmax=1.0, amax=8.0, steps=40)
    first = refine(pts, surrogate, dt=0.1, vmax=1.0, amax=8.0, steps=40,
                   accept=lambda p: np.ones(len(p), dtype=bool))
    assert first.accepted is not None and first.accepted.any()
    assert first.steps <= free.steps
    # every done sample reached the margin in exact robustness (temperature 0)
    exact = surrogate.robustness(torch.as_tensor(first.points), temperature=0.0).numpy()
    assert first.done is not None and np.all(exact[first.done] >= 0.02 - 1e-12)


def test_temperature_override_matches_a_surrogate_built_at_it():
    pts = torch.as_tensor(random_walks(np.random.default_rng(5), 6))
    spec = "F (onion & F cutting_board) & G !stove"
    warm = Surrogate(spec, KITCHEN, temperature=0.05)
    for tau in (0.0, 0.003):
        want = Surrogate(spec, KITCHEN, temperature=tau)(pts)
        assert torch.allclose(warm.robustness(pts, temperature=tau), want)
    assert warm.temperature == 0.05  # the override is for that call only


@pytest.mark.parametrize("kwargs, message", [
    ({"steps": -1}, "steps must be an integer"),
    ({"temperature": (0.01,)}, "temperature must be"),
    ({"temperature": (0.01, -1.0)}, "temperature must be"),
    ({"max_displacement": 0.0}, "max_displacement must be"),
    ({"projection": "qp"}, "projection must be"),
])
def test_refine_bad_options_raise_config_error(kwargs, message):
    pts = random_walks(np.random.default_rng(2), 2)
    with pytest.raises(ConfigError, match=message):
        refine(pts, Surrogate("F onion", KITCHEN), dt=0.1, vmax=1.0, amax=8.0, **kwargs)
