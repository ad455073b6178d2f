"""``ltlkit.generate_many`` and ``ltlkit generate --batch`` on the local engine: one row per input
row (certified, not certified with its reason, or bad with its error naming the file, line and
column), seeds per row, reports that resume. The Ray engine: tests/test_ray_engines.py."""
from __future__ import annotations

import json

import numpy as np
import pytest

import ltlkit
from ltlkit._generate_batch import GenerateOptions, generate_many, row_seed
from ltlkit.cli import main
from ltlkit.errors import ConfigError, DataError
from ltlkit.neural.bundle import ModelBundle
from ltlkit.synthesis import plan

SPEC = "F (onion & F cutting_board) & G !stove"
PLANNER = GenerateOptions(amax=8.0, model=ModelBundle())  # no generator: the planner proposes


class SeededSampler:
    """A stand-in generator drawing the plan plus noise from ``seed`` (a real proposal source
    whose draw depends on the seed alone)."""

    def sample(self, task, speech, start, n, seed=None):
        base = plan(SPEC, ltlkit.Workspace.kitchen(), start).trajectory.points  # (T, 2)
        noise = np.random.default_rng(seed).normal(0, 0.002, (n, *base.shape))
        return np.clip(base[None] + noise, 0.0, 1.0)


def _batch(tmp_path, rows, name="batch.jsonl"):
    path = tmp_path / name
    path.write_text("".join((r if isinstance(r, str) else json.dumps(r)) + "\n" for r in rows))
    return path


BAD_ROWS = [  # (row, the start of its error after "<file> line N")
    ("not json", ": not valid JSON"),
    ({"formula": "F bowl", "instruction": "get the bowl"}, ": give 'instruction' or 'formula'"),
    ({"seed": 3}, ": give 'instruction' or 'formula'"),
    ({"formula": "F (", "id": "open"}, ", column 'formula': unexpected end of formula"),
    ({"formula": "F bowl", "seed": "x"}, ", column 'seed': expected a non-negative integer"),
    ({"formula": "F bowl", "seed": -1}, ", column 'seed': expected a non-negative integer"),
    ({"formula": "F bowl", "start": "a,b"}, ", column 'start': expected X,Y"),
    ({"formula": "F nowhere"}, ", column 'formula': formula F nowhere uses propositions"),
]


def test_every_row_gets_its_row_good_infeasible_or_bad(tmp_path):
    rows = [{"formula": SPEC, "id": "soup"}, {"formula": "F stove & G !stove"}]
    path = _batch(tmp_path, rows + [r for r, _ in BAD_ROWS])
    result = generate_many(path, options=PLANNER)
    assert [r["key"] for r in result.rows][:3] == ["soup", "batch.jsonl:2", "batch.jsonl:3"]
    good, none, *bad = result.rows
    assert good["certified"] and good["source"] == "planner" and good["error"] is None
    assert good["certificate"]["verdict"] == "satisfied" == good["verdict"]
    traj = ltlkit.Trajectory(np.array(good["points"]), dt=good["certificate"]["dt"])
    assert ltlkit.check(SPEC, traj).verdict == "satisfied"
    assert none["certified"] is False and none["error"] is None
    assert "no verified trajectory" in none["reason"] and "planner:" in none["reason"]
    for number, (row, (_, message)) in enumerate(zip(bad, BAD_ROWS, strict=True), start=3):
        assert row["error"].startswith(f"{path} line {number}{message}"), row["error"]
    assert result.counts == {"certified": 1, "uncertified": 1, "error": len(BAD_ROWS)}


def test_repeated_ids_and_an_empty_file(tmp_path):
    path = _batch(tmp_path, [{"formula": "F bowl", "id": "a"}, {"formula": "F sink", "id": "a"}])
    rows = generate_many(path, options=PLANNER).rows
    assert rows[0]["certified"] and "'a' is the id of" in rows[1]["error"]
    (tmp_path / "empty.csv").write_text("formula\n")
    with pytest.raises(DataError, match=r"empty\.csv"):
        generate_many(tmp_path / "empty.csv")
    with pytest.raises(DataError, match="no such batch file"):
        generate_many(tmp_path / "none.jsonl")
    with pytest.raises(ConfigError, match="engine"):
        generate_many(path, engine="spark")  # type: ignore[arg-type]


def test_seeds_per_row_make_the_draw_repeatable(tmp_path):
    opts = GenerateOptions(amax=8.0, model=SeededSampler(), refine_steps=0)
    path = _batch(tmp_path, [{"formula": SPEC}, {"formula": SPEC, "seed": 11},
                             {"formula": SPEC, "id": "x"}])
    one = generate_many(path, options=opts, seed=5).rows
    assert [r["seed"] for r in one] == [row_seed(5, "batch.jsonl:1"), 11, row_seed(5, "x")]
    assert all(r["certified"] and r["source"] == "generator" for r in one)
    assert generate_many(path, options=opts, seed=5).rows == one  # same seeds, same rows
    other = generate_many(path, options=opts, seed=6).rows
    assert other[1] == one[1] and other[0]["points"] != one[0]["points"]
    # generate(seed=) is the single-row form of the same draw
    g = ltlkit.generate(formula=SPEC, amax=8.0, model=SeededSampler(), refine_steps=0,
                        seed=11)
    assert g.trajectory.points.tolist() == one[1]["points"]


@pytest.mark.parametrize("suffix", [".jsonl", ".csv"])
def test_a_report_resumes_and_refuses_other_options(tmp_path, suffix):
    path = _batch(tmp_path, [{"formula": "F bowl"}, {"formula": "F ("},
                             {"formula": "F stove & G !stove"}])
    report = tmp_path / f"report{suffix}"
    first = generate_many(path, report=report, options=PLANNER)
    assert first.generated == 3 and first.skipped == 0
    again = generate_many(path, report=report, options=PLANNER)
    assert again.skipped == 2 and again.generated == 1  # the bad row is tried again
    assert again.rows == first.rows  # CSV cells read back with their types
    with pytest.raises(DataError, match="another row or other options"):
        generate_many(path, report=report, options=GenerateOptions(amax=4.0,
                                                                   model=ModelBundle()))


def test_cli_batch_rows_summary_and_exit_codes(tmp_path, capsys):
    good = _batch(tmp_path, [{"formula": "F bowl"}, {"formula": "F sink & G !stove"}])
    assert main(["generate", "--batch", str(good), "--amax", "8", "--json"]) == 0
    lines = [json.loads(x) for x in capsys.readouterr().out.splitlines()]
    assert [x.get("certified") for x in lines[:2]] == [True, True]
    assert lines[2]["summary"]["certified"] == 2
    mixed = _batch(tmp_path, [{"formula": "F bowl"}, {"formula": "F stove & G !stove"}],
                   "mixed.csv".replace(".csv", ".jsonl"))
    assert main(["generate", "--batch", str(mixed), "--amax", "8"]) == 1
    assert "no verified trajectory" in capsys.readouterr().out
    bad = _batch(tmp_path, [{"formula": "F bowl"}, "[1]"], "bad.jsonl")
    report = tmp_path / "out.csv"
    assert main(["generate", "--batch", str(bad), "--report", str(report)]) == 2
    err = capsys.readouterr().err
    assert f"{bad} line 2: expected a JSON object" in err
    assert report.read_text().startswith("key,digest,id,seed,")


@pytest.mark.parametrize("extra, message", [
    (["--out", "{tmp}/t.csv"], "--out, --plot, --certificate and --gesture go with one"),
    (["--gesture", "{tmp}/g.npy"], "--gesture go with one instruction"),
    (["--formula", "F bowl"], "not both"),
    (["--address", "127.0.0.1:1"], "--address goes with --engine ray"),
    (["--report", "{tmp}/r.txt"], "r.txt"),
    (["--report", "{tmp}/b.jsonl"], "b.jsonl"),
])
def test_cli_batch_bad_options_exit_2(tmp_path, capsys, extra, message):
    _batch(tmp_path, [{"formula": "F bowl"}], "b.jsonl")
    argv = ["generate", "--batch", str(tmp_path / "b.jsonl"),
            *[a.format(tmp=tmp_path) for a in extra]]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.startswith("ltlkit: error:") and message in err


def test_cli_single_generation_still_needs_out(tmp_path, capsys):
    assert main(["generate", "--formula", "F bowl"]) == 2
    assert "--out is required" in capsys.readouterr().err
    assert main(["generate", "--formula", "F bowl", "--out", str(tmp_path / "t.csv"),
                 "--report", str(tmp_path / "r.jsonl")]) == 2
    assert "go with --batch" in capsys.readouterr().err
    assert main(["generate", "--formula", "F bowl", "--out", str(tmp_path / "t.csv"),
                 "--session-start", "anywhere"]) == 2
    assert "--session-start go with --batch" in capsys.readouterr().err
    assert not (tmp_path / "t.csv").exists()


def test_shared_settings_fail_before_any_row(tmp_path):
    path = _batch(tmp_path, [{"formula": "F bowl"}, {"formula": "F sink", "start": "5,5"}])
    with pytest.raises(ConfigError, match="start"):
        generate_many(path, options=GenerateOptions(start=(9.0, 9.0), model=ModelBundle()))
    with pytest.raises(ConfigError, match="vmax"):
        generate_many(path, options=GenerateOptions(vmax=-1.0, model=ModelBundle()))
    rows = generate_many(path, options=PLANNER).rows
    assert rows[0]["certified"]
    assert rows[1]["error"].startswith(f"{path} line 2, column 'start': ")


def test_batch_rows_take_their_gesture_and_session(tmp_path):
    """A row's ``gesture`` column (keypoints file beside the batch) resolves "that one", and a
    ``session`` reads each row after the session's earlier rows; bad cells name the column."""
    pytest.importorskip("sentence_transformers")
    from ltlkit._generate_batch import read_batch
    from ltlkit.neural.data.gestures import Person, point_at

    kitchen = ltlkit.Workspace.kitchen()
    for name, seed in (("onion", 3), ("tomato", 4)):
        rng = np.random.default_rng(seed)
        np.save(tmp_path / f"{name}.npy", point_at(kitchen.region(name).centroid, rng,
                                                   person=Person.sample(rng)))
    (tmp_path / "g.txt").write_text("0")
    rows = [{"id": "a", "instruction": "chop that one", "gesture": "onion.npy", "session": "s"},
            {"id": "b", "instruction": "chop that one", "gesture": "tomato.npy",
             "session": "s"},
            {"id": "c", "formula": "F bowl", "gesture": "onion.npy"},
            {"id": "d", "instruction": "chop that one", "gesture": "missing.npy"},
            {"id": "e", "instruction": "chop that one", "gesture": "g.txt"}]
    path = _batch(tmp_path, rows)
    result = generate_many(path, options=GenerateOptions(amax=8.0, model=ModelBundle(),
                                                         session_start="anywhere"))
    by = {r["id"]: r for r in result.rows}
    assert by["a"]["task"] == "CuttingOnion" and by["b"]["task"] == "CuttingTomato"
    assert by["a"]["certified"] and by["b"]["certified"]
    assert by["b"]["formula_source"] == "session" and by["a"]["formula_source"] == "session"
    assert "line 3, column 'gesture': goes with an 'instruction'" in by["c"]["error"]
    assert "line 4, column 'gesture'" in by["d"]["error"]
    assert "cannot read keypoints" in by["d"]["error"]
    assert "takes a .npy or .json file" in by["e"]["error"]
    # the session's earlier rows are part of a row's digest: a report resumes only rows
    # whose context is unchanged
    first = read_batch(path)
    rows[0]["instruction"] = "dice that one"
    again = read_batch(_batch(tmp_path, rows, "other.jsonl"))
    assert first[1].previous == (("chop that one", str(tmp_path / "onion.npy")),)
    assert first[1].digest != again[1].digest and first[2].digest == again[2].digest
