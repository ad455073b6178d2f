"""Benchmark baselines on hand-made episodes whose answers are known, and the benchmark rows."""
from __future__ import annotations

import numpy as np
import pytest

from ltlkit.errors import DataError
from ltlkit.neural.evaluation.baselines import (
    EpisodeLibrary,
    constant_velocity,
    goal_point,
    goal_proposition,
    goal_region,
    nearest_episode,
    planner_reference,
    straight_line,
    tune,
)
from ltlkit.region import Region
from ltlkit.workspace import Workspace

T, H = 12, 4


def _line(start, step, n=T):
    return np.asarray(start, float) + np.arange(n)[:, None] * np.asarray(step, float)


def _future_nan(points, h=H):
    out = np.array(points, dtype=float)
    out[:, h:] = np.nan  # a baseline that read the future would return NaN
    return out


def test_constant_velocity_continues_a_straight_line_exactly():
    pts = np.stack([_line([0.1, 0.2], [0.01, 0.02]), _line([0.9, 0.5], [-0.03, 0.0])])
    pred = constant_velocity(_future_nan(pts), H)
    np.testing.assert_allclose(pred, pts, atol=1e-12)
    np.testing.assert_allclose(constant_velocity(_future_nan(pts), H, window=3), pts, atol=1e-12)


def test_constant_velocity_window_and_single_observed_step():
    pts = np.zeros((1, T, 2))
    pts[0, :H, 0] = [0.0, 0.1, 0.1, 0.4]  # displacements 0.1, 0, 0.3
    last = constant_velocity(pts, H, window=1)
    mean = constant_velocity(pts, H, window=3)
    assert last[0, H, 0] == pytest.approx(0.7) and mean[0, H, 0] == pytest.approx(0.4 + 0.4 / 3)
    still = constant_velocity(pts, 1)  # only the start observed: it stays
    np.testing.assert_allclose(still[0], np.zeros((T, 2)))


def test_straight_line_ends_at_the_goal_at_constant_speed():
    pts = np.stack([_line([0.1, 0.1], [0.0, 0.01])])
    goal = np.array([[0.7, 0.9]])
    pred = straight_line(_future_nan(pts), H, goal)
    np.testing.assert_allclose(pred[0, :H], pts[0, :H])
    np.testing.assert_allclose(pred[0, -1], goal[0], atol=1e-12)
    steps = np.linalg.norm(np.diff(pred[0, H - 1:], axis=0), axis=1)
    np.testing.assert_allclose(steps, steps[0])


def test_goal_region_is_the_innermost_f_target_nearest_instance():
    formula = "F(onion & F(knife & F cutting_board)) & G !stove"
    assert goal_proposition(formula) == "cutting_board"
    assert goal_proposition("F(pot & F bowl) & G !pan") == "bowl"
    assert goal_proposition("!a U b") == "b"
    with pytest.raises(DataError, match="no eventuality"):
        goal_proposition("G !stove")
    ws = Workspace((Region.disc("bowl", (0.2, 0.2), 0.05),
                    Region.disc("bowl_2", (0.8, 0.2), 0.05, props=("bowl",)),
                    Region.disc("pot", (0.5, 0.8), 0.05)))
    assert goal_region("F(pot & F bowl)", ws, (0.7, 0.5)).name == "bowl_2"
    assert goal_region("F(pot & F bowl)", ws, (0.1, 0.5)).name == "bowl"
    np.testing.assert_allclose(goal_point("F(bowl & F pot)", ws, (0.1, 0.1)), [0.5, 0.8])
    # the straight-line baseline ends at that centroid
    pts = np.stack([_line([0.5, 0.4], [0.01, 0.0])])
    pred = straight_line(pts, H, goal_point("F(pot & F bowl)", ws, pts[0, H - 1])[None])
    np.testing.assert_allclose(pred[0, -1], [0.8, 0.2], atol=1e-12)
    with pytest.raises(DataError, match="no region"):
        goal_region("F sink", ws, (0.5, 0.5))


def _library():
    speech = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 1.0, 0.0]])
    starts = np.array([[0.1, 0.1], [0.1, 0.1], [0.9, 0.9]])
    steps = ([0.02, 0], [0, 0.02], [-0.02, 0])
    points = np.stack([_line(s, d) for s, d in zip(starts, steps, strict=True)])
    return EpisodeLibrary(speech, starts, points)


def test_nearest_picks_the_right_training_episode_and_shifts_it():
    lib = _library()
    query = np.stack([_line([0.12, 0.1], [0.01, 0.01]), _line([0.85, 0.9], [0.0, 0.0])])
    speech = np.array([[0.0, 2.0, 0.1], [0.0, 1.0, 0.0]])  # both say what episodes 1, 2 say
    pred, index = nearest_episode(lib, speech, _future_nan(query), H, start_weight=1.0)
    assert index.tolist() == [1, 2]  # same speech; then the nearer start
    np.testing.assert_allclose(pred[:, :H], query[:, :H])
    # episode 1 goes up 0.02 per step, continued from the query's last observed point
    np.testing.assert_allclose(pred[0, H:], query[0, H - 1] + np.arange(1, T - H + 1)[:, None]
                               * [0.0, 0.02], atol=1e-12)
    _, by_start = nearest_episode(lib, np.zeros((2, 3)), query, H, start_weight=1.0)
    assert by_start[1] == 2  # no speech: the start decides
    with pytest.raises(DataError, match="differ"):
        nearest_episode(lib, speech, query[:, :5], H)


@pytest.mark.parametrize("call, match", [
    (lambda p: constant_velocity(p, 0), "observed steps"),
    (lambda p: constant_velocity(p, T), "observed steps"),
    (lambda p: constant_velocity(p[0], H), r"\(N, T, d\)"),
    (lambda p: constant_velocity(p, H, window=0), "window"),
    (lambda p: straight_line(p, H, np.zeros((3, 2))), "goals"),
    (lambda p: tune(lambda v: p, (), lambda x: 0.0), "non-empty"),
])
def test_bad_inputs(call, match):
    with pytest.raises(DataError, match=match):
        call(np.zeros((2, T, 2)))


def test_tune_picks_the_lowest_score():
    best, scores = tune(lambda v: np.array(v), (3, 1, 2), lambda x: float(abs(x - 2)))
    assert best == 2 and scores == {"3": 1.0, "1": 1.0, "2": 0.0}


@pytest.fixture(scope="module")
def episodes(tmp_path_factory):
    from ltlkit.neural.data.kitchen import DatasetConfig, KitchenDataset

    cfg = DatasetConfig(participants=6, tasks_per_session=(2, 4), p_deictic=0.3)
    cache = tmp_path_factory.mktemp("plans")
    data = KitchenDataset.build(24, seed=6, config=cfg, plan_cache=cache)  # 11 / 7 / 6
    return data, cache


def test_planner_reference_satisfies_its_formula(episodes):
    from ltlkit.neural.data.demonstrations import DemoGenerator
    from ltlkit.neural.evaluation.formal import satisfied

    data, cache = episodes
    gen = DemoGenerator("kitchen", data.config.demo, cache_dir=cache)
    samples = list(data)
    plans, failed = planner_reference(samples, gen, steps=50)
    assert failed == 0 and plans.shape == (len(samples), 50, 2)
    assert satisfied(plans, [s.formula for s in samples], [s.workspace for s in samples]).all()
    assert gen.stats["plans"] == 0  # every plan came from the demonstrations' cache


def test_baseline_rows_score_the_test_episodes(episodes):
    from ltlkit.neural.data.demonstrations import DemoGenerator
    from ltlkit.neural.evaluation.benchmark import ROW_KEYS, baseline_rows, score

    data, cache = episodes
    d = data.config.demo
    bounds = {"dt": d.dt, "vmax": d.vmax, "amax": d.amax}
    gen = DemoGenerator("kitchen", d, cache_dir=cache)
    train, val, test = (data.split(s) for s in ("train", "val", "test"))
    rows = baseline_rows(train, val, test, steps=50, bounds=bounds, gen=gen)
    assert [r["name"] for r in rows] == ["baseline:cv", "baseline:straight", "baseline:nearest",
                                         "reference:planner"]
    for r in rows:
        assert set(ROW_KEYS) <= set(r) and r["split"] == "test" and r["n"] == len(test)
        assert r["ade"] > 0 and r["fde"] > 0
    planner = rows[-1]
    assert planner["sat"] == 1.0 and planner["bounds_violated"] == 0.0
    # the demonstrations themselves score zero error and satisfy their formulas
    demos = np.stack([s.trajectory.points for s in test])
    perfect = score("demo", demos, test, bounds=bounds, smooth=False)
    assert perfect["ade"] == pytest.approx(0.0, abs=1e-9) and perfect["sat"] == 1.0
