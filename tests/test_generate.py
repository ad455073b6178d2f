"""Verified generation end to end: generate(), the generate/demo CLIs, certificates re-checked."""
from __future__ import annotations

import json
import re

import numpy as np
import pytest

import ltlkit
from ltlkit.cli import main
from ltlkit.errors import ConfigError, FormulaError, InfeasibleError
from ltlkit.generation import generate
from ltlkit.neural.bundle import ModelBundle
from ltlkit.synthesis import plan

SPEC = "F (onion & F cutting_board) & G !stove"
BOUNDS = {"vmax": 1.0, "amax": 8.0, "dt": 0.1}


class PlanSampler:
    """A stand-in generator that proposes the plan plus noise of a chosen size (a real,
    deterministic proposal source: the pipeline must verify whatever it is given)."""

    def __init__(self, noise: float, offset: float = 0.0) -> None:
        self.noise, self.offset = noise, offset

    def sample(self, task, speech, start, n):
        base = plan(SPEC, ltlkit.Workspace.kitchen(), start).trajectory.points  # (T, 2)
        rng = np.random.default_rng(0)
        out = base[None] + self.offset + rng.normal(0, self.noise, (n, *base.shape))
        return np.clip(out, 0.0, 1.0)


def _check_certified(g):
    assert g.certificate.ok
    assert g.certificate.verify(g.trajectory, g.workspace) == []
    assert ltlkit.check(g.formula, g.trajectory, g.workspace).verdict == "satisfied"


def test_formula_without_model_comes_from_the_planner():
    g = generate(formula=SPEC, model=ModelBundle(), **BOUNDS)
    assert g.source == "planner" and g.formula_source == "given"
    assert g.counts["samples"] == 0
    _check_certified(g)


def test_a_patrol_is_generated_as_a_certified_cycle():
    # the stay-at-the-end reading cannot satisfy it: the plan (and its certificate) is a loop
    patrol = "G F sink & G F stove & G !knife"
    g = generate(formula=patrol, model=ModelBundle(), semantics="lasso", **BOUNDS)
    assert g.source == "planner"
    loop = g.trajectory.loop
    assert loop is not None and loop < g.trajectory.T - 1
    assert g.certificate.ok and g.certificate.to_dict()["loop"] == loop
    assert g.certificate.verify(g.trajectory, g.workspace) == []
    assert ltlkit.check(patrol, g.trajectory.with_loop(None), g.workspace,
                        "lasso").verdict == "violated"


def test_good_samples_are_returned_as_generator_output():
    g = generate(formula=SPEC, model=PlanSampler(noise=0.0005), **BOUNDS)
    assert g.source == "generator"
    assert g.counts["samples"] == 16 and g.counts["satisfied_smoothed"] >= 1
    _check_certified(g)


def test_samples_that_miss_the_goal_are_repaired_or_replanned():
    # shifted far off the route: no sample visits the onion, so the pipeline must fix it
    from ltlkit.generation import REFINE_MAX_DISPLACEMENT

    g = generate(formula=SPEC, model=PlanSampler(noise=0.01, offset=0.15), **BOUNDS)
    assert g.counts["satisfied_raw"] == 0
    assert g.source in ("refined", "blended", "planner")
    if g.source == "refined":
        assert g.displacement <= REFINE_MAX_DISPLACEMENT
    _check_certified(g)


def test_a_refinement_beyond_the_displacement_bound_is_not_called_refined(monkeypatch):
    # the samples need ~0.02 of correction; with the bound at 0.002 refinement may not
    # claim them: the result comes from a later stage, which says so
    import ltlkit.generation as generation

    monkeypatch.setattr(generation, "REFINE_MAX_DISPLACEMENT", 0.002)
    g = generate(formula=SPEC, model=PlanSampler(noise=0.01, offset=0.05), **BOUNDS)
    assert g.counts["refined"] >= 1 and g.counts["satisfied_refined"] == 0
    assert g.source in ("blended", "planner")
    if g.source == "blended":
        assert g.blend_weight is not None and g.displacement is not None
    _check_certified(g)


def test_samples_that_smoothing_breaks_are_repaired_keep_in_cell():
    # the exact plan satisfies as drawn; bounds this tight make the smoother cut a corner,
    # and keep-in-cell repair restores it (refinement off: it runs first, see below)
    g = generate(formula=SPEC, model=PlanSampler(noise=0.0), vmax=0.4, amax=1.0, dt=0.1,
                 refine_steps=0)
    assert g.counts["satisfied_raw"] == 16 and g.counts["satisfied_smoothed"] == 0
    assert g.source == "repaired" and g.counts["repair_tries"] >= 1
    assert g.blend_weight is None and "blend_weight_pct" not in g.counts
    _check_certified(g)


def test_samples_that_smoothing_breaks_are_refined_back_before_repair():
    # the same corner cut: guided refinement (tried before repair) pushes the smoothed samples
    # back inside, a little, without leaving the bounds
    from ltlkit.generation import REFINE_MAX_DISPLACEMENT

    g = generate(formula=SPEC, model=PlanSampler(noise=0.0), vmax=0.4, amax=1.0, dt=0.1)
    assert g.counts["satisfied_smoothed"] == 0
    assert g.source == "refined" and g.counts["repair_tries"] == 0
    assert 0 < g.displacement <= REFINE_MAX_DISPLACEMENT
    _check_certified(g)


def test_samples_off_the_route_are_refined_by_the_surrogate():
    # shifted off the route: no sample satisfies as drawn; a few surrogate steps fix them
    g = generate(formula=SPEC, model=PlanSampler(noise=0.01, offset=0.05), **BOUNDS)
    assert g.counts["satisfied_raw"] == 0 and g.counts["satisfied_smoothed"] == 0
    from ltlkit.generation import REFINE_MAX_DISPLACEMENT

    assert g.source == "refined" and g.blend_weight is None
    assert g.counts["refined"] >= 1 and g.counts["satisfied_refined"] >= 1
    assert 0 < g.displacement <= REFINE_MAX_DISPLACEMENT  # close to its raw self
    # one batch, stopped at the first step the Monitor certified one
    assert 1 <= g.counts["refine_steps"] <= 40
    assert json.loads(json.dumps(g.to_dict()))["displacement"] == round(g.displacement, 4)
    _check_certified(g)


def test_samples_pulled_toward_the_plan_are_blended_with_their_weight():
    g = generate(formula=SPEC, model=PlanSampler(noise=0.01, offset=0.05), refine_steps=0,
                 **BOUNDS)
    assert g.counts["satisfied_raw"] == 0
    assert g.source == "blended"
    from ltlkit.generation import BLEND_WEIGHTS

    assert g.blend_weight in BLEND_WEIGHTS
    assert g.counts["blend_weight_pct"] == round(100 * g.blend_weight)
    doc = json.loads(json.dumps(g.to_dict()))
    assert doc["source"] == "blended" and doc["blend_weight"] == g.blend_weight
    from ltlkit.cli.generate import summary

    assert f"source:      blended (w={g.blend_weight:.2f})" in summary(g)
    _check_certified(g)


class NaNSampler(PlanSampler):
    """Like PlanSampler, but every other sample has a non-finite point (a diverged model)."""

    def sample(self, task, speech, start, n):
        out = super().sample(task, speech, start, n)
        out[::2, 10] = np.nan
        return out


def test_non_finite_samples_are_dropped_not_labelled():
    g = generate(formula=SPEC, model=NaNSampler(noise=0.0005), n_samples=8, **BOUNDS)
    assert g.counts["samples"] == 4 and g.source == "generator"
    _check_certified(g)


def test_a_repair_that_raises_is_a_failed_stage_with_its_reason_kept():
    """Bounds too tight for any route: project() raises for the repair and for the plan;
    generate() goes on through every stage and reports each one."""
    with pytest.raises(InfeasibleError, match="no verified trajectory") as info:
        generate(formula=SPEC, model=PlanSampler(noise=0.0005), vmax=1.0, amax=0.05, dt=0.1)
    reasons = info.value.reasons
    repairs = [r for r in reasons if r.startswith("repair of sample")]
    assert repairs and all(re.search(r"\[round \d+: [^\n]+\]$", r) for r in repairs)
    assert any(r.startswith("blend toward the plan") for r in reasons)
    assert any(r.startswith("planner + smoothing: ") for r in reasons)


def test_infeasible_specification_lists_each_stage():
    with pytest.raises(InfeasibleError, match="no verified trajectory") as info:
        generate(formula="F stove & G !stove", model=ModelBundle(), **BOUNDS)
    assert any(r.startswith("planner") for r in info.value.reasons)


@pytest.mark.parametrize("kwargs, error, message", [
    ({"formula": "F moon"}, FormulaError, "does not define: moon"),
    ({"formula": SPEC, "start": (2.0, 0.1)}, ConfigError, "outside the bounds of workspace"),
    ({"formula": SPEC, "start": (0.1,)}, ConfigError, "start must have 2 coordinates"),
    ({}, FormulaError, "needs an instruction or a formula"),
    ({"formula": SPEC, "refine_steps": -1}, ConfigError, "refine_steps must be an integer"),
])
def test_bad_requests_raise_typed_errors(kwargs, error, message):
    with pytest.raises(error, match=message):
        generate(model=ModelBundle(), **kwargs)


def test_generation_serializes_and_certificate_round_trips(tmp_path):
    g = generate(formula=SPEC, model=ModelBundle(), **BOUNDS)
    doc = json.loads(json.dumps(g.to_dict()))
    assert doc["source"] == "planner" and doc["certificate"]["verdict"] == "satisfied"
    assert doc["blend_weight"] is None
    path = tmp_path / "c.json"
    g.certificate.save(path)
    assert ltlkit.Certificate.load(path) == g.certificate


def test_cli_generate_writes_files_that_check_confirms(tmp_path, capsys):
    out, cert, png = tmp_path / "t.csv", tmp_path / "c.json", tmp_path / "t.png"
    code = main(["generate", "--formula", SPEC, "--out", str(out), "--certificate", str(cert),
                 "--plot", str(png), "--model", str(tmp_path / "none")])
    assert code == 2  # a --model folder without a run is bad input
    assert "no trained run" in capsys.readouterr().err
    code = main(["generate", "--formula", SPEC, "--out", str(out), "--certificate", str(cert),
                 "--plot", str(png), "--amax", "8"])
    assert code == 0 and out.is_file() and png.stat().st_size > 10_000
    assert "certificate: satisfied" in capsys.readouterr().out
    assert main(["check", "--certificate", str(cert), str(out)]) == 0
    assert "certified" in capsys.readouterr().out


def test_cli_check_certificate_rejects_a_tampered_trajectory(tmp_path, capsys):
    out, cert = tmp_path / "t.csv", tmp_path / "c.json"
    assert main(["generate", "--formula", SPEC, "--out", str(out), "--certificate",
                 str(cert)]) == 0
    traj = ltlkit.Trajectory.load(out)
    moved = traj.points.copy()
    moved[20:] = moved[20:] * 0.5 + 0.25  # a jump: breaks the bounds and the route
    ltlkit.Trajectory(moved, dt=traj.dt).save(out)
    capsys.readouterr()
    assert main(["check", "--certificate", str(cert), str(out)]) == 1
    assert "NOT certified" in capsys.readouterr().out


def test_cli_generate_infeasible_exits_1(tmp_path, capsys):
    code = main(["generate", "--formula", "F stove & G !stove", "--out",
                 str(tmp_path / "t.csv")])
    assert code == 1
    assert "no verified trajectory" in capsys.readouterr().err


def test_demo_without_training_certifies_three_trajectories(tmp_path, capsys):
    assert main(["demo", "--no-train", "--out", str(tmp_path)]) == 0
    text = capsys.readouterr().out
    assert text.count(" yes") == 3
    certs = sorted(tmp_path.glob("*.cert.json"))
    assert len(certs) == 3 and (tmp_path / "overview.png").is_file()
    for cert in certs:
        traj = cert.with_name(cert.name.replace(".cert.json", ".csv"))
        assert main(["check", "--certificate", str(cert), str(traj)]) == 0


@pytest.mark.parametrize("extra, message", [
    (["--out", "{tmp}/missing/x.csv"], "missing/x.csv: cannot write (folder "),
    (["--out", "{tmp}/x.npz", "--certificate", "{tmp}/missing/c.json"],
     "missing/c.json: cannot write (folder "),
    (["--out", "{tmp}/x.json", "--plot", "{tmp}/missing/x.png"],
     "missing/x.png: cannot write (folder "),
    (["--out", "{tmp}/x.txt"], "x.txt: cannot write (unsupported format '.txt'"),
    (["--out", "{tmp}/x.csv", "--formula", "@{tmp}/empty.ltl"], "empty.ltl: empty formula file"),
    (["--out", "{tmp}/x.csv", "--formula", "@{tmp}/none.ltl"],
     "none.ltl: cannot read formula file"),
])
def test_cli_generate_bad_paths_exit_2_naming_the_file(tmp_path, capsys, extra, message):
    (tmp_path / "empty.ltl").write_text("\n")
    argv = ["generate", *[a.format(tmp=tmp_path) for a in extra]]
    if "--formula" not in argv:
        argv += ["--formula", "F bowl & G !stove"]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.startswith("ltlkit: error:") and message in err


def test_demo_output_folder_that_cannot_be_made_exits_2(tmp_path, capsys):
    (tmp_path / "file").write_text("not a folder")
    assert main(["demo", "--no-train", "--out", str(tmp_path / "file" / "demo")]) == 2
    assert "file/demo: cannot write (" in capsys.readouterr().err  # before any training


def test_a_kitchen_layout_with_distractor_copies_keeps_the_kitchen_tasks():
    from ltlkit._instruction import kitchen_vocabulary as _kitchen_vocabulary

    kitchen = ltlkit.Workspace.kitchen()
    copy = ltlkit.Region.box("bowl_2", (0.02, 0.9), (0.08, 0.97), props=("bowl",))
    layout = ltlkit.Workspace((*kitchen.regions, copy))
    assert _kitchen_vocabulary(kitchen) and _kitchen_vocabulary(layout)
    stranger = ltlkit.Region.box("lamp", (0.02, 0.9), (0.08, 0.97))
    assert not _kitchen_vocabulary(ltlkit.Workspace((*kitchen.regions, stranger)))
    mislabelled = ltlkit.Region.box("bowl_3", (0.02, 0.9), (0.08, 0.97), props=("lamp",))
    assert not _kitchen_vocabulary(ltlkit.Workspace((*kitchen.regions, mislabelled)))
    g = generate(formula="F bowl", workspace=layout, model=ModelBundle(), **BOUNDS)
    _check_certified(g)
