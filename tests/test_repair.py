"""Verify-and-repair: smoothing that cuts a corner (or skips a visit) is repaired."""
from __future__ import annotations

import json

import numpy as np
import pytest

from ltlkit.certificate import Certificate, workspace_monitor
from ltlkit.cli import main
from ltlkit.errors import ConfigError, FormulaError, InfeasibleError
from ltlkit.region import Region
from ltlkit.synthesis import Projection, Smoother, project
from ltlkit.trajectory import Trajectory
from ltlkit.workspace import Workspace

REACH_AVOID = "G !box & F goal"


def l_path() -> np.ndarray:
    """Right along the bottom, then up the right side: 40 points, corner at (0.9, 0.1)."""
    leg1 = np.linspace([0.1, 0.1], [0.9, 0.1], 20)
    leg2 = np.linspace([0.9, 0.1], [0.9, 0.9], 21)[1:]
    return np.vstack([leg1, leg2])  # (40, 2)


@pytest.fixture(scope="module")
def corner_ws() -> Workspace:
    """A box tucked inside the corner of the L, and a goal at its end."""
    return Workspace((Region.box("box", (0.55, 0.15), (0.85, 0.6)),
                      Region.box("goal", (0.8, 0.8), (1.0, 1.0))),
                     bounds=((0.0, 0.0), (1.0, 1.0)), name="corner")


def verdict(formula: str, ws: Workspace, points: np.ndarray) -> str:
    monitor, cols = workspace_monitor(formula, "finite", ws)
    return monitor.check(ws.label(points)[:, cols]).verdict


def test_plain_smoothing_cuts_the_corner(corner_ws):
    y = l_path()
    assert verdict(REACH_AVOID, corner_ws, y) == "satisfied"
    smoothed = Smoother(40, 0.1, 1.0, 0.2).project(y).points
    assert verdict(REACH_AVOID, corner_ws, smoothed) == "violated"


def test_repair_restores_satisfaction_around_a_box(corner_ws):
    proj = project(l_path(), REACH_AVOID, corner_ws, vmax=1.0, amax=0.2, dt=0.1)
    assert isinstance(proj, Projection) and proj.ok
    assert proj.rounds >= 1 and proj.certificate.rounds == proj.rounds
    pts = proj.trajectory.points
    assert verdict(REACH_AVOID, corner_ws, pts) == "satisfied"
    speed = np.abs(np.diff(pts, axis=0)).max() / 0.1
    accel = np.abs(np.diff(pts, 2, axis=0)).max() / 0.01
    assert speed <= 1.0 * (1 + 1e-9) and accel <= 0.2 * (1 + 1e-9)
    np.testing.assert_array_equal(pts[0], l_path()[0])
    assert proj.certificate.verify(proj.trajectory, corner_ws) == []


def test_repair_around_a_disc():
    ws = Workspace((Region.disc("box", (0.75, 0.27), 0.12),
                    Region.box("goal", (0.8, 0.8), (1.0, 1.0))),
                   bounds=((0.0, 0.0), (1.0, 1.0)), name="disc-corner")
    plain = Smoother(40, 0.1, 1.0, 0.2).project(l_path()).points
    assert verdict(REACH_AVOID, ws, plain) == "violated"
    proj = project(l_path(), REACH_AVOID, ws, vmax=1.0, amax=0.2, dt=0.1)
    assert proj.ok and proj.rounds >= 1
    assert proj.certificate.verify(proj.trajectory, ws) == []


def test_repair_keeps_a_visit_that_smoothing_skips():
    ws = Workspace((Region.box("goal", (0.45, 0.75), (0.55, 0.85)),),
                   bounds=((0.0, 0.0), (1.0, 1.0)), name="spike")
    x = np.linspace(0.1, 0.9, 41)
    y = np.stack([x, 0.5 + 0.3 * np.exp(-((x - 0.5) / 0.05) ** 2)], axis=1)  # a spike to goal
    assert verdict("F goal", ws, Smoother(41, 0.1, 1.0, 1.0).project(y).points) == "violated"
    proj = project(y, "F goal", ws, vmax=1.0, amax=1.0, dt=0.1)
    assert proj.ok and proj.rounds == 1
    assert ws.label(proj.trajectory.points)[:, 0].any()


def test_no_repair_needed_means_zero_rounds(corner_ws):
    proj = project(Trajectory(l_path(), dt=0.1), REACH_AVOID, corner_ws, vmax=1.0, amax=1.0)
    assert proj.rounds == 0 and proj.ok and proj.certificate.solver_statuses == ("solved",)


def test_repair_that_cannot_succeed_raises_with_reasons(corner_ws):
    with pytest.raises(InfeasibleError, match="keep-in-cell repair did not restore it") as info:
        project(l_path(), REACH_AVOID, corner_ws, vmax=1.0, amax=0.1, dt=0.1)
    assert info.value.reasons and info.value.reasons[0].startswith("round 0")


def test_zero_rounds_reports_the_broken_verdict(corner_ws):
    with pytest.raises(InfeasibleError, match="did not restore"):
        project(l_path(), REACH_AVOID, corner_ws, vmax=1.0, amax=0.2, dt=0.1, max_rounds=0)


def test_violating_input_raises_with_each_rounds_verdict(corner_ws):
    y = np.linspace([0.1, 0.1], [0.7, 0.3], 30)  # ends inside the box
    with pytest.raises(InfeasibleError, match="the input is violated under finite semantics, "
                       "not satisfied") as info:
        project(y, REACH_AVOID, corner_ws, vmax=1.0, amax=2.0, dt=0.1)
    assert "start from a satisfying trajectory" in str(info.value)
    assert info.value.reasons[0].startswith("round 0: smoothed trajectory is violated")
    assert len(info.value.reasons) == 1  # keeping a violating input's labels cannot help


def spiked_l_path() -> np.ndarray:
    """The L path with one step poking into the box (violated); a gentle smoother removes it."""
    y = l_path().copy()
    y[12, 1] = 0.3
    return y


@pytest.mark.parametrize("amax, ok", [(0.5, True), (1.0, True), (2.0, False), (0.2, False)])
def test_a_violating_input_is_returned_only_when_smoothing_makes_it_satisfy(corner_ws, amax, ok):
    assert verdict(REACH_AVOID, corner_ws, spiked_l_path()) == "violated"
    if ok:
        proj = project(spiked_l_path(), REACH_AVOID, corner_ws, vmax=1.0, amax=amax, dt=0.1)
        assert proj.ok and proj.rounds == 0
        assert proj.certificate.verify(proj.trajectory, corner_ws) == []
    else:
        with pytest.raises(InfeasibleError, match="the input is violated"):
            project(spiked_l_path(), REACH_AVOID, corner_ws, vmax=1.0, amax=amax, dt=0.1)


@pytest.mark.parametrize("formula, certified", [
    ("F goal", True),               # reached: no continuation can undo it
    ("G !box", False),              # a safety prefix is at best inconclusive under rv
    (REACH_AVOID, False),
])
def test_rv_certifies_only_satisfied(corner_ws, formula, certified):
    if certified:
        proj = project(l_path(), formula, corner_ws, vmax=1.0, amax=1.0, dt=0.1,
                       semantics="rv")
        assert proj.ok and proj.certificate.verdict == "satisfied"
    else:
        with pytest.raises(InfeasibleError, match=r"the input is inconclusive under rv "
                           r"semantics.*certify it under finite or lasso semantics"):
            project(l_path(), formula, corner_ws, vmax=1.0, amax=1.0, dt=0.1, semantics="rv")


def test_l2_repair(corner_ws):
    proj = project(l_path(), REACH_AVOID, corner_ws, vmax=1.0, amax=0.25, dt=0.1, norm="l2")
    assert proj.ok and proj.certificate.norm == "l2"
    v = np.linalg.norm(np.diff(proj.trajectory.points, axis=0), axis=1).max() / 0.1
    assert v <= 1.0 * (1 + 1e-9)


@pytest.mark.parametrize("bad", [-1, 1.5, True])
def test_bad_max_rounds(corner_ws, bad):
    with pytest.raises(ConfigError, match="max_rounds"):
        project(l_path(), REACH_AVOID, corner_ws, vmax=1.0, amax=1.0, max_rounds=bad)


def test_cli_smooth_with_formula_writes_a_certificate(corner_ws, tmp_path, capsys):
    ws_file, src = tmp_path / "ws.json", tmp_path / "in.csv"
    out, cert = tmp_path / "out.csv", tmp_path / "cert.json"
    corner_ws.save(ws_file)
    Trajectory(l_path(), dt=0.1).save(src)
    code = main(["smooth", str(src), "--vmax", "1", "--amax", "0.2", "--formula", REACH_AVOID,
                 "--workspace", str(ws_file), "--out", str(out), "--certificate", str(cert),
                 "--json"])
    assert code == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["feasible"] and doc["rounds"] >= 1
    certificate = Certificate.load(cert)
    assert certificate.verify(Trajectory.load(out), Workspace.load(ws_file)) == []


def test_cli_smooth_infeasible_repair_exits_1(corner_ws, tmp_path, capsys):
    ws_file, src = tmp_path / "ws.json", tmp_path / "in.csv"
    corner_ws.save(ws_file)
    Trajectory(l_path(), dt=0.1).save(src)
    code = main(["smooth", str(src), "--vmax", "1", "--amax", "0.1", "--formula", REACH_AVOID,
                 "--workspace", str(ws_file), "--out", str(tmp_path / "o.csv")])
    assert code == 1
    assert "infeasible" in capsys.readouterr().out


def test_cli_smooth_violating_input_exits_1_and_writes_nothing(corner_ws, tmp_path, capsys):
    ws_file, src, out = tmp_path / "ws.json", tmp_path / "in.csv", tmp_path / "o.csv"
    corner_ws.save(ws_file)
    Trajectory(np.linspace([0.1, 0.1], [0.7, 0.3], 30), dt=0.1).save(src)  # ends in the box
    code = main(["smooth", str(src), "--vmax", "1", "--amax", "2", "--formula", REACH_AVOID,
                 "--workspace", str(ws_file), "--out", str(out), "--certificate",
                 str(tmp_path / "c.json"), "--json"])
    assert code == 1 and not out.exists() and not (tmp_path / "c.json").exists()
    doc = json.loads(capsys.readouterr().out)
    assert not doc["feasible"] and doc["reason"].startswith("the input is violated")
    assert doc["reasons"][0].startswith("round 0: smoothed trajectory is violated")


def test_formula_with_a_proposition_the_workspace_lacks(corner_ws):
    with pytest.raises(FormulaError, match="not in workspace 'corner'"):
        project(l_path(), "F stove", corner_ws, vmax=1.0, amax=1.0)


def test_kitchen_reach_avoid_keeps_its_certificate():
    kitchen = Workspace.kitchen()
    legs = [np.linspace((0.1, 0.1), (0.1, 0.78), 14, endpoint=False),
            np.linspace((0.1, 0.78), (0.66, 0.78), 16, endpoint=False),
            np.linspace((0.66, 0.78), (0.66, 0.6), 6),
            np.linspace((0.66, 0.6), (0.74, 0.6), 4)[1:]]
    proj = project(np.vstack(legs), "G !stove & F pot", kitchen, vmax=0.8, amax=0.5, dt=0.1)
    assert proj.ok and proj.certificate.workspace == kitchen.name
    assert proj.certificate.verify(proj.trajectory, kitchen) == []


@pytest.mark.parametrize("formula, out, cert, code, words", [
    (REACH_AVOID, "missing/o.csv", None, 2, "missing/o.csv: cannot write (folder "),
    (REACH_AVOID, "o.csv", "missing/c.json", 2, "missing/c.json: cannot write (folder "),
    (None, "missing/o.json", None, 2, "missing/o.json: cannot write (folder "),
    ("G !box & F goal & G !Fbox", "o.csv", None, 0, "warning: 'Fbox' is read as 'F box'"),
    ("@empty.ltl", "o.csv", None, 2, "empty.ltl: empty formula file"),
])
def test_cli_smooth_bad_paths_and_warnings_go_to_stderr(corner_ws, tmp_path, capsys, formula,
                                                       out, cert, code, words):
    import warnings

    from ltlkit.formula import LtlWarning

    ws_file, src = tmp_path / "ws.json", tmp_path / "in.csv"
    corner_ws.save(ws_file)
    Trajectory(l_path(), dt=0.1).save(src)
    (tmp_path / "empty.ltl").write_text("")
    argv = ["smooth", str(src), "--vmax", "1", "--amax", "0.3", "--out", str(tmp_path / out)]
    if formula is not None:
        formula = formula.replace("@", f"@{tmp_path}/")
        argv += ["--formula", formula, "--workspace", str(ws_file)]
    if cert is not None:
        argv += ["--certificate", str(tmp_path / cert)]
    with warnings.catch_warnings():
        warnings.simplefilter("error", LtlWarning)  # a raw LtlWarning would fail the command
        assert main(argv) == code
    err = capsys.readouterr().err
    assert words in err and "Traceback" not in err


# -- loops: periodic smoothing keeps the cycle ------------------------------------------------

def test_project_smooths_a_patrol_across_its_seam_and_keeps_the_loop():
    from ltlkit.synthesis import plan

    kitchen, patrol = Workspace.kitchen(), "G F sink & G F stove & G !knife"
    traj = plan(patrol, kitchen, (0.1, 0.1), semantics="lasso", horizon=60).trajectory
    vmax, amax, dt = 0.5, 2.0, 0.1
    result = project(traj, patrol, kitchen, vmax=vmax, amax=amax, dt=dt)
    out, cert = result.trajectory, result.certificate
    assert out.loop == traj.loop and cert.loop == traj.loop and cert.semantics == "lasso"
    assert result.ok and cert.verify(out, kitchen) == []
    k, x = out.loop, out.points
    seam_v = np.abs(x[k] - x[-1]).max() / dt
    seam_a = max(np.abs(x[k] - 2 * x[-1] + x[-2]).max(),
                 np.abs(x[k + 1] - 2 * x[k] + x[-1]).max()) / dt ** 2
    assert seam_v <= vmax * (1 + 1e-6) and seam_a <= amax * (1 + 1e-6)
    with pytest.raises(ConfigError, match="under lasso semantics, not finite"):
        project(traj, patrol, kitchen, vmax=vmax, amax=amax, semantics="finite")
