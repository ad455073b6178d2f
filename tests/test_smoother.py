"""Smoothers: bounds always hold, OSQP matches CVXPY (CLARABEL), l2 meets Euclidean bounds."""
from __future__ import annotations

import importlib.util

import cvxpy as cp
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from ltlkit.cli import main
from ltlkit.errors import ConfigError, InfeasibleError, TrajectoryError
from ltlkit.synthesis import Smoother, SmoothResult
from ltlkit.synthesis.smoother import STATUSES, SmootherConfig, motion_stats, restore_feasibility
from ltlkit.trajectory import Trajectory

RTOL = 1e-9


def within(result: SmoothResult, vmax: float, amax: float) -> bool:
    return bool(np.all(result.max_speed <= vmax * (1 + RTOL))
                and np.all(result.max_accel <= amax * (1 + RTOL)))


def cvxpy_reference(y: np.ndarray, dt: float, vmax: float, amax: float, *, norm: str = "box",
                    jerk_weight: float = 0.0, loop: int | None = None) -> np.ndarray:
    """The baseline's problem (cvxpy_smooth.py), solved tightly with CLARABEL; with ``loop``
    the differences also wrap around the cycle (x[T-1] -> x[loop], written out here)."""
    T, d = y.shape
    x = cp.Variable((T, d))
    v, a = x[1:] - x[:-1], x[2:] - 2 * x[1:-1] + x[:-2]
    if loop is not None:
        after = x[loop + 1] if loop + 1 < T else x[loop]
        v = cp.vstack([v, cp.reshape(x[loop] - x[T - 1], (1, d), order="C")])
        a = cp.vstack([a, cp.reshape(x[loop] - 2 * x[T - 1] + x[T - 2], (1, d), order="C"),
                       cp.reshape(after - 2 * x[loop] + x[T - 1], (1, d), order="C")])
    if norm == "box":
        cons = [x[0] == y[0], cp.abs(v) <= vmax * dt, cp.abs(a) <= amax * dt * dt]
    else:
        cons = [x[0] == y[0], cp.norm(v, 2, axis=1) <= vmax * dt,
                cp.norm(a, 2, axis=1) <= amax * dt * dt]
    obj = cp.sum_squares(x - y)
    if jerk_weight:
        obj = obj + jerk_weight * cp.sum_squares(a[1:] - a[:-1])
    cp.Problem(cp.Minimize(obj), cons).solve(solver=cp.CLARABEL, tol_gap_abs=1e-11,
                                             tol_gap_rel=1e-11, tol_feas=1e-11)
    return np.asarray(x.value)


def baseline_module(shared_dir):
    spec = importlib.util.spec_from_file_location(
        "cvxpy_smooth", shared_dir / "baselines" / "cvxpy_smooth.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


# -- box: properties --------------------------------------------------------------------------
trajectories = st.integers(3, 30).flatmap(lambda T: st.integers(1, 3).flatmap(
    lambda d: arrays(np.float64, (T, d), elements=st.floats(-5, 5, allow_nan=False))))


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(y=trajectories, vmax=st.floats(0.05, 5.0), amax=st.floats(0.05, 10.0),
       dt=st.sampled_from([0.05, 0.1, 0.5]), jerk=st.sampled_from([0.0, 0.0, 1.0]))
def test_box_result_meets_bounds_and_keeps_start(y, vmax, amax, dt, jerk):
    result = Smoother(y.shape[0], dt, vmax, amax, jerk_weight=jerk).project(y)
    assert result.points.shape == y.shape
    np.testing.assert_array_equal(result.points[0], y[0])
    assert result.status in STATUSES and result.bounds_ok
    assert within(result, vmax, amax)
    speed, accel = motion_stats(result.points, dt)
    assert speed == pytest.approx(result.max_speed) and accel == pytest.approx(result.max_accel)


@settings(max_examples=15, deadline=None)
@given(y=trajectories, vmax=st.floats(0.1, 3.0), amax=st.floats(0.1, 5.0))
def test_box_matches_cvxpy_on_random_problems(y, vmax, amax):
    result = Smoother(y.shape[0], 0.1, vmax, amax).project(y)
    ref = cvxpy_reference(y, 0.1, vmax, amax)
    np.testing.assert_allclose(result.points, ref, atol=1e-4)


def test_box_matches_cvxpy_on_the_baseline_problems(shared_dir):
    ys = baseline_module(shared_dir).noisy_trajectories(20, 50, 0)  # (20, 50, 2)
    result = Smoother(50, 0.1, 1.0, 2.0).project(ys)
    assert result.status == "solved" and result.points.shape == ys.shape
    worst = 0.0
    for y, x in zip(ys, result.points, strict=True):
        worst = max(worst, float(np.abs(x - cvxpy_reference(y, 0.1, 1.0, 2.0)).max()))
    assert worst < 1e-4
    assert within(result, 1.0, 2.0)


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(y=trajectories, vmax=st.floats(0.05, 5.0), amax=st.floats(0.05, 10.0),
       dt=st.sampled_from([0.05, 0.1, 0.5]))
def test_kernel_meets_bounds_and_matches_osqp(y, vmax, amax, dt):
    kernel = Smoother(y.shape[0], dt, vmax, amax, solver="kernel").project(y)
    osqp = Smoother(y.shape[0], dt, vmax, amax, solver="osqp").project(y)
    np.testing.assert_array_equal(kernel.points[0], y[0])
    assert kernel.status == "solved" and within(kernel, vmax, amax)
    scale = 1.0 + float(np.abs(y).max())
    np.testing.assert_allclose(kernel.points, osqp.points, atol=1e-6 * scale)


@pytest.mark.parametrize("T", [3, 4, 7, 50, 120])
def test_kernel_matches_cvxpy_on_noisy_batches(T):
    ys = np.cumsum(np.random.default_rng(T).normal(0, 0.15, (8, T, 2)), axis=1)
    result = Smoother(T, 0.1, 1.0, 2.0, solver="kernel").project(ys)
    assert result.status == "solved" and within(result, 1.0, 2.0)
    for y, x in zip(ys, result.points, strict=True):
        np.testing.assert_allclose(x, cvxpy_reference(y, 0.1, 1.0, 2.0), atol=1e-6)


def test_kernel_result_is_a_kkt_point():
    """Independent of any solver: the kernel's answer satisfies the KKT conditions, checked
    through the active rows' least-squares multipliers."""
    y = np.cumsum(np.random.default_rng(7).normal(0, 0.15, 40))  # one axis
    T, dt, vmax, amax = 40, 0.1, 1.0, 2.0
    x = Smoother(T, dt, vmax, amax, solver="kernel").project(y[:, None]).points[:, 0]
    x, y = x - y[0], y - y[0]  # the start is fixed: translate it to the origin
    eye = np.eye(T)
    rows = np.vstack([(eye[1:] - eye[:-1]) / (vmax * dt),
                      (eye[2:] - 2 * eye[1:-1] + eye[:-2]) / (amax * dt * dt)])[:, 1:]
    z = rows @ x[1:]
    assert np.abs(z).max() <= 1 + 1e-9
    active = np.abs(np.abs(z) - 1) <= 1e-9
    mult, *_ = np.linalg.lstsq(rows[active].T, (y - x)[1:], rcond=None)  # x = y - C_A^T mu
    np.testing.assert_allclose(rows[active].T @ mult, (y - x)[1:], atol=1e-9)
    assert (mult * np.sign(z[active]) >= -1e-9).all()  # each multiplier pushes inward


def test_auto_solver_agrees_with_osqp_on_a_large_batch():
    ys = np.cumsum(np.random.default_rng(5).normal(0, 0.15, (1100, 50, 2)), axis=1)
    Smoother(50, 0.1, 1.0, 2.0, solver="kernel").project(ys[:1])  # loaded: "auto" now uses it
    auto = Smoother(50, 0.1, 1.0, 2.0).project(ys)
    osqp = Smoother(50, 0.1, 1.0, 2.0, solver="osqp").project(ys[:40])
    assert auto.status == "solved" and within(auto, 1.0, 2.0)
    np.testing.assert_allclose(auto.points[:40], osqp.points, atol=1e-7)


EXTREME = [  # (T, d, scale, vmax, amax, dt, kind): once raised, found by fuzzing both solvers
    (169, 1, 3.37e3, 111.0, 0.01, 0.0583, "steps"),  # coordinates >> amax dt²: rounding
    (139, 2, 855.0, 12.7, 0.00277, 0.0324, "noise"),  # OSQP found "no feasible point"
    (132, 1, 0.757, 0.00135, 0.466, 0.0207, "walk"),
    (76, 2, 343.0, 0.592, 89.1, 1.82, "walk"),
]


@pytest.mark.parametrize("solver", ["osqp", "kernel"])
@pytest.mark.parametrize(("T", "d", "scale", "vmax", "amax", "dt", "kind"), EXTREME)
def test_extreme_scales_still_meet_the_bounds(solver, T, d, scale, vmax, amax, dt, kind):
    """A plain problem is always feasible (staying put is), so it never raises; rounding of
    large coordinates is absorbed by the feasibility scaling."""
    rng = np.random.default_rng(T)
    noise = rng.normal(0, scale, (3, T, d))
    ys = {"noise": noise, "walk": np.cumsum(noise, axis=1),
          "steps": np.cumsum((rng.random((3, T, d)) < 0.1) * scale, axis=1)}[kind]
    result = Smoother(T, dt, vmax, amax, solver=solver).project(ys)
    assert within(result, vmax, amax) and result.status in STATUSES
    np.testing.assert_array_equal(result.points[:, 0], ys[:, 0])


def test_a_smoother_is_safe_to_share_between_threads():
    from concurrent.futures import ThreadPoolExecutor

    ys = np.cumsum(np.random.default_rng(11).normal(0, 0.15, (4, 300, 50, 2)), axis=2)
    smoother = Smoother(50, 0.1, 1.0, 2.0, solver="kernel")
    alone = [smoother.project(y).points for y in ys]
    with ThreadPoolExecutor(4) as pool:  # the kernel releases the GIL
        together = list(pool.map(lambda y: smoother.project(y).points, ys))
    # OSQP's warm starts depend on the order: round-off
    for a, b in zip(alone, together, strict=True):
        np.testing.assert_allclose(a, b, atol=1e-9)


def test_jerk_weight_matches_cvxpy():
    y = np.cumsum(np.random.default_rng(3).normal(0, 0.1, (25, 2)), axis=0)
    result = Smoother(25, 0.1, 1.0, 3.0, jerk_weight=5.0).project(y)
    np.testing.assert_allclose(result.points, cvxpy_reference(y, 0.1, 1.0, 3.0, jerk_weight=5.0),
                               atol=1e-4)
    plain = Smoother(25, 0.1, 1.0, 3.0).project(y)
    jerk = np.abs(np.diff(result.points, 3, axis=0)).sum()
    assert jerk < np.abs(np.diff(plain.points, 3, axis=0)).sum()


def test_batch_equals_one_by_one_and_reports_per_trajectory():
    ys = np.cumsum(np.random.default_rng(1).normal(0, 0.15, (6, 20, 2)), axis=1)
    smoother = Smoother(20, 0.1, 1.0, 2.0)
    batch = smoother.project(ys)
    assert batch.max_speed.shape == (6,) and len(batch.statuses) == 6
    for i, y in enumerate(ys):
        one = smoother.project(y)
        np.testing.assert_allclose(one.points, batch.points[i], atol=1e-6)
        assert isinstance(one.max_speed, float) and one.objective == pytest.approx(
            batch.objective[i], rel=1e-4, abs=1e-8)


def test_feasible_input_is_returned_unchanged():
    y = np.stack([np.linspace(0, 0.5, 30), np.linspace(0, -0.2, 30)], axis=1)
    result = Smoother(30, 0.1, 1.0, 1.0).project(y)
    np.testing.assert_allclose(result.points, y, atol=1e-7)
    assert result.objective < 1e-12


def test_loose_solver_tolerance_still_never_breaks_a_bound():
    ys = np.cumsum(np.random.default_rng(7).normal(0, 0.3, (20, 40, 2)), axis=1)
    result = Smoother(40, 0.1, 0.5, 0.5, eps=0.5).project(ys)
    assert within(result, 0.5, 0.5)
    assert set(result.statuses) <= set(STATUSES)


def test_restore_feasibility_scales_about_the_start():
    c = SmootherConfig(10, 0.1, 1.0, 1.0)
    x = np.cumsum(np.full((10, 2), 0.2), axis=0)  # speed 2 per axis
    fixed, s = restore_feasibility(x, c)
    np.testing.assert_array_equal(fixed[0], x[0])
    speed, accel = motion_stats(fixed, 0.1)
    assert s < 1 and speed <= 1.0 and accel <= 1.0


def test_accepts_a_trajectory_object():
    traj = Trajectory(np.cumsum(np.ones((12, 2)) * 0.3, axis=0), dt=0.1)
    result = Smoother(12, 0.1, 1.0, 2.0).project(traj)
    assert within(result, 1.0, 2.0) and result.points.shape == (12, 2)


# -- pins and infeasibility -------------------------------------------------------------------
def test_pins_are_met():
    y = np.cumsum(np.random.default_rng(2).normal(0, 0.05, (30, 2)), axis=0)
    end = y[0] + np.array([0.4, -0.2])
    for norm in ("box", "l2"):
        r = Smoother(30, 0.1, 1.0, 2.0, norm=norm).project(
            y, start_velocity=[0.5, 0.0], end=end, end_velocity=[0.0, 0.0])
        p = r.points
        np.testing.assert_allclose((p[1] - p[0]) / 0.1, [0.5, 0.0], atol=1e-6)
        np.testing.assert_allclose(p[-1], end, atol=1e-6)
        np.testing.assert_allclose(p[-1] - p[-2], [0.0, 0.0], atol=1e-6)


INFEASIBLE = [
    ("the start velocity exceeds vmax", {"start_velocity": [1.5, 0.0]}),
    ("the end velocity exceeds vmax", {"end_velocity": [0.0, -2.0]}),
    ("cannot be changed to the end velocity in time",
     {"start_velocity": [1.0, 0.0], "end_velocity": [-1.0, 0.0]}),
    ("no trajectory meets the bounds", {"end": [5.0, 5.0]}),
    ("no trajectory meets the bounds", {"start_velocity": [1.0, 0.0], "end": [0.0, 0.0]}),
]


@pytest.mark.parametrize(("message", "pins"), INFEASIBLE)
def test_infeasible_bounds_raise(message, pins):
    y = np.zeros((10, 2))
    with pytest.raises(InfeasibleError, match=message) as info:
        Smoother(10, 0.1, 1.0, 2.0).project(y, **pins)
    assert info.value.reasons


def test_infeasible_l2_end_raises():
    with pytest.raises(InfeasibleError, match="Euclidean"):
        Smoother(10, 0.1, 1.0, 2.0, norm="l2").project(np.zeros((10, 2)), end=[5.0, 5.0])


def test_infeasible_batch_names_the_trajectory():
    with pytest.raises(InfeasibleError, match="trajectory 0 of the batch"):
        Smoother(10, 0.1, 1.0, 2.0).project(np.zeros((2, 10, 2)), end=[5.0, 5.0])


BAD_CONFIG = [
    ("T must be an integer >= 3", {"T": 2}),
    ("T must be an integer >= 3", {"T": 5.0}),
    ("dt must be a positive", {"dt": 0.0}),
    ("vmax must be a positive", {"vmax": -1.0}),
    ("amax must be a positive", {"amax": float("inf")}),
    ("norm must be 'box' or 'l2'", {"norm": "l3"}),
    ("jerk_weight must be >= 0", {"jerk_weight": -1.0}),
    # out of the documented ranges: dt**2 would underflow (dt = 1e-200 gave a RuntimeError),
    # or the scaled problems over- or underflow
    (r"dt = 1e-200 is outside the supported range \[1e-06, 1e\+06\]", {"dt": 1e-200}),
    (r"dt = 1e\+07 is outside", {"dt": 1e7}),
    (r"vmax = 1e\+300 is outside the supported range \[1e-12, 1e\+12\]", {"vmax": 1e300}),
    ("amax = 1e-300 is outside", {"amax": 1e-300}),
    ("amax must be a positive", {"amax": float("nan")}),
    ("jerk_weight must be >= 0", {"jerk_weight": float("nan")}),
    ("jerk_weight = 1e\\+13 is above the supported 1e\\+12", {"jerk_weight": 1e13}),
    ("solver must be 'auto', 'numpy', 'osqp' or 'kernel'", {"solver": "cplex"}),
]


@pytest.mark.parametrize(("message", "change"), BAD_CONFIG)
def test_bad_configuration_raises(message, change):
    kwargs = {"T": 10, "dt": 0.1, "vmax": 1.0, "amax": 1.0} | change
    extra = {k: kwargs.pop(k) for k in ("norm", "jerk_weight", "solver") if k in kwargs}
    with pytest.raises(ConfigError, match=message):
        Smoother(kwargs["T"], kwargs["dt"], kwargs["vmax"], kwargs["amax"], **extra)


BAD_POINTS = [
    ("expected points of shape", np.zeros((9, 2))),
    ("expected points of shape", np.zeros(10)),
    ("NaN or infinite", np.full((10, 2), np.nan)),
    ("numeric array", [["a", "b"]] * 10),
    ("beyond the supported 1e", np.full((10, 2), 1e200)),  # the l2 problem overflowed
]


@pytest.mark.parametrize("norm", ["box", "l2"])
@pytest.mark.parametrize("dt, vmax, amax", [(1e-6, 1e-12, 1e12), (1e6, 1e12, 1e-12),
                                            (1e-6, 1e12, 1e-12), (1e6, 1e-12, 1e12)])
def test_the_ends_of_the_ranges_smooth_within_the_bounds(norm, dt, vmax, amax):
    y = np.cumsum(np.random.default_rng(3).normal(size=(12, 2)), axis=0)
    result = Smoother(12, dt, vmax, amax, norm=norm).project(y)
    assert within(result, vmax, amax) and np.array_equal(result.points[0], y[0])


def test_smooth_cli_refuses_a_tiny_dt(tmp_path, capsys):
    Trajectory(np.linspace((0.1, 0.1), (0.5, 0.4), 8)).save(tmp_path / "in.csv")
    argv = ["smooth", str(tmp_path / "in.csv"), "--vmax", "1", "--amax", "5", "--dt", "1e-200",
            "--out", str(tmp_path / "out.csv")]
    assert main(argv) == 2
    assert "ltlkit: error: dt = 1e-200 is outside the supported range" in capsys.readouterr().err
    assert not (tmp_path / "out.csv").exists()


@pytest.mark.parametrize(("message", "y"), BAD_POINTS)
def test_bad_points_raise(message, y):
    with pytest.raises(TrajectoryError, match=message):
        Smoother(10, 0.1, 1.0, 1.0).project(y)


def test_bad_pin_raises():
    with pytest.raises(ConfigError, match="end must be 2 finite numbers"):
        Smoother(10, 0.1, 1.0, 1.0).project(np.zeros((10, 2)), end=[1.0])


# -- l2 ---------------------------------------------------------------------------------------
def test_l2_meets_euclidean_bounds_and_matches_cvxpy():
    rng = np.random.default_rng(5)
    ys = np.cumsum(rng.normal(0, 0.15, (3, 15, 2)), axis=1)
    result = Smoother(15, 0.1, 1.0, 2.0, norm="l2").project(ys)
    assert result.norm == "l2" and result.status == "solved"
    v = np.linalg.norm(np.diff(result.points, axis=1), axis=-1) / 0.1
    a = np.linalg.norm(np.diff(result.points, 2, axis=1), axis=-1) / 0.01
    assert v.max() <= 1.0 * (1 + RTOL) and a.max() <= 2.0 * (1 + RTOL)
    np.testing.assert_array_equal(result.points[:, 0], ys[:, 0])
    for y, x in zip(ys, result.points, strict=True):
        np.testing.assert_allclose(x, cvxpy_reference(y, 0.1, 1.0, 2.0, norm="l2"), atol=1e-4)


def test_l2_is_a_true_speed_limit_where_box_is_not():
    y = np.cumsum(np.full((12, 2), 0.5), axis=0)  # diagonal, too fast
    box = Smoother(12, 0.1, 1.0, 5.0).project(y)
    l2 = Smoother(12, 0.1, 1.0, 5.0, norm="l2").project(y)
    box_speed = np.linalg.norm(np.diff(box.points, axis=0), axis=1).max() / 0.1
    assert box_speed == pytest.approx(np.sqrt(2), rel=1e-6)
    assert l2.max_speed <= 1.0 * (1 + RTOL)


EXTREME_L2 = [  # (T, d, scale, vmax, amax, dt): IPOPT once reported these infeasible
    (67, 2, 19.5, 0.909, 0.09, 0.0621),
    (63, 1, 0.403, 56.7, 0.0326, 0.109),
    (9, 2, 0.0148, 0.0243, 1.79, 0.0212),
]


@pytest.mark.parametrize(("T", "d", "scale", "vmax", "amax", "dt"), EXTREME_L2)
def test_l2_extreme_scales_still_meet_the_bounds(T, d, scale, vmax, amax, dt):
    ys = np.cumsum(np.random.default_rng(T).normal(0, scale, (2, T, d)), axis=1)
    result = Smoother(T, dt, vmax, amax, norm="l2").project(ys)
    speed, accel = motion_stats(result.points, dt, "l2")
    assert (speed <= vmax * (1 + RTOL)).all() and (accel <= amax * (1 + RTOL)).all()
    assert result.status in STATUSES


def test_l2_is_quiet(capfd):
    Smoother(8, 0.1, 1.0, 1.0, norm="l2").project(np.cumsum(np.ones((8, 2)), axis=0))
    out, err = capfd.readouterr()
    assert out == "" and err == ""


# -- CLI --------------------------------------------------------------------------------------
def test_cli_smooth_writes_a_bounded_trajectory(tmp_path, capsys):
    src, out = tmp_path / "in.csv", tmp_path / "out.csv"
    Trajectory(np.cumsum(np.random.default_rng(0).normal(0, 0.1, (30, 2)), axis=0),
               dt=0.1).save(src)
    assert main(["smooth", str(src), "--vmax", "0.5", "--amax", "1", "--out", str(out)]) == 0
    assert "solved" in capsys.readouterr().out
    smoothed = Trajectory.load(out)
    speed, accel = motion_stats(smoothed.points, 0.1)
    assert speed <= 0.5 * (1 + 1e-6) and accel <= 1.0 * (1 + 1e-6)


@pytest.mark.parametrize(("argv", "message"), [
    (["--vmax", "0", "--amax", "1"], "vmax must be a positive"),
    (["--vmax", "1", "--amax", "1", "--certificate", "c.json"], "--certificate needs"),
])
def test_cli_smooth_bad_input(tmp_path, capsys, argv, message):
    src = tmp_path / "in.csv"
    Trajectory(np.zeros((10, 2)), dt=0.1).save(src)
    code = main(["smooth", str(src), *argv, "--out", str(tmp_path / "o.csv")])
    assert code == 2
    assert message in capsys.readouterr().err


def test_cli_smooth_rejects_uneven_time_stamps(tmp_path, capsys):
    src = tmp_path / "uneven.csv"
    src.write_text("x,y,t\n0,0,0\n0.1,0,0.1\n0.2,0,0.3\n0.3,0,0.4\n")
    code = main(["smooth", str(src), "--vmax", "1", "--amax", "1", "--out",
                 str(tmp_path / "o.csv")])
    assert code == 2
    assert "not equally spaced" in capsys.readouterr().err


# -- periodic smoothing: a loop's seam --------------------------------------------------------

def seam_motion(x: np.ndarray, loop: int, dt: float, norm: str) -> tuple[float, float]:
    """Speed of the step from the last point back to ``x[loop]`` and the accelerations on
    either side of it, written out (not through the library's rows)."""
    nxt = loop + 1 if loop + 1 < len(x) else loop
    v = (x[loop] - x[-1]) / dt
    a = np.stack([x[loop] - 2 * x[-1] + x[-2], x[nxt] - 2 * x[loop] + x[-1]]) / dt ** 2
    size = (lambda u: np.abs(u).max(axis=-1)) if norm == "box" else (
        lambda u: np.linalg.norm(u, axis=-1))
    return float(size(v)), float(np.max(size(a)))


@pytest.mark.parametrize("norm", ["box", "l2"])
@pytest.mark.parametrize("loop", [0, 1, 9, 18, 19])  # T = 20: 18 a two-point cycle, 19 a stop
def test_periodic_smoothing_holds_the_bounds_across_the_seam(norm, loop):
    y = np.cumsum(np.random.default_rng(loop).normal(0, 0.2, (20, 2)), axis=0)
    vmax, amax, dt = 0.5, 2.0, 0.1
    result = Smoother(20, dt, vmax, amax, norm=norm, loop=loop).project(y)
    speed, accel = seam_motion(result.points, loop, dt, norm)
    assert speed <= vmax * (1 + 1e-6) and accel <= amax * (1 + 1e-6)  # seam bounds
    assert within(result, vmax, amax) and result.bounds_ok
    np.testing.assert_array_equal(result.points[0], y[0])
    assert (result.max_speed, result.max_accel) == pytest.approx(
        motion_stats(result.points, dt, norm, loop))
    plain = Smoother(20, dt, vmax, amax, norm=norm).project(y)  # blind to the seam
    speed, accel = seam_motion(plain.points, loop, dt, norm)
    assert max(speed / vmax, accel / amax) > 1.05  # so the test above bites


@pytest.mark.parametrize("loop", [0, 6, 13, 14])
def test_periodic_box_smoothing_matches_cvxpy(loop):
    y = np.cumsum(np.random.default_rng(40 + loop).normal(0, 0.15, (15, 2)), axis=0)
    result = Smoother(15, 0.1, 1.0, 2.0, loop=loop).project(y)
    ref = cvxpy_reference(y, 0.1, 1.0, 2.0, loop=loop)
    assert result.status == "solved"
    np.testing.assert_allclose(result.points, ref, atol=1e-5)


def test_periodic_smoothing_of_a_trajectory_needs_its_loop():
    traj = Trajectory(np.cumsum(np.ones((10, 2)) * 0.01, axis=0), dt=0.1, loop=4)
    assert Smoother(10, 0.1, 1.0, 2.0, loop=4).project(traj).bounds_ok
    with pytest.raises(ConfigError, match=r"loops back to step 4 .* loop=None"):
        Smoother(10, 0.1, 1.0, 2.0).project(traj)
    for bad in (-1, 10, 2.5, True):
        with pytest.raises(ConfigError, match=r"loop must be a step in 0\.\.9"):
            Smoother(10, 0.1, 1.0, 2.0, loop=bad)
    assert "loop=4" in repr(Smoother(10, 0.1, 1.0, 2.0, loop=4))


def test_cli_smooth_keeps_a_loop_and_its_seam_bounds(tmp_path, capsys):
    src, out = tmp_path / "loop.csv", tmp_path / "out.csv"
    pts = np.cumsum(np.random.default_rng(5).normal(0, 0.1, (30, 2)), axis=0)
    Trajectory(pts, dt=0.1, loop=12).save(src)
    assert main(["smooth", str(src), "--vmax", "0.5", "--amax", "1", "--out", str(out)]) == 0
    capsys.readouterr()
    smoothed = Trajectory.load(out)
    assert smoothed.loop == 12
    speed, accel = seam_motion(smoothed.points, 12, 0.1, "box")
    assert speed <= 0.5 * (1 + 1e-6) and accel <= 1.0 * (1 + 1e-6)
