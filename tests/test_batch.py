"""``ltlkit.check_many`` and ``ltlkit check --pairs ... --engine/--report``: verdicts the same
as ``ltlkit check`` pair by pair, on the local engine and on a real local Ray cluster; reports
that resume; bad pairs reported in their rows."""
from __future__ import annotations

import json
import os
import random
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

import ltlkit
from ltlkit.cli import main
from ltlkit.cli.check import check_source
from ltlkit.errors import ConfigError, DataError

FORMULAS = ["F a", "G (a -> F b)", "a U b", "G !c & F b", "X[!] a", "G F a", "F G !b"]
VERDICT_FIELDS = ("verdict", "ok", "semantics", "step", "valuation", "reason", "length",
                  "loop", "lap")


def _random_pairs(tmp_path: Path, n: int, seed: int) -> tuple[Path, list[dict]]:
    """A JSON Lines pairs file: inline traces (some with a loop, as Spot words), trace files and
    kitchen trajectory files; returns it and its rows."""
    rng = random.Random(seed)
    rows = []
    for i in range(n):
        kind = rng.choice(["inline", "inline", "word", "file", "trajectory"])
        steps = [[a for a in "abc" if rng.random() < 0.4] for _ in range(rng.randint(1, 12))]
        if kind == "trajectory":
            path = tmp_path / f"traj{i}.csv"
            points = [(rng.random(), rng.random()) for _ in range(rng.randint(1, 8))]
            path.write_text("x,y\n" + "".join(f"{x:.3f},{y:.3f}\n" for x, y in points))
            rows.append({"formula": rng.choice(["F bowl", "G !stove", "!sink U bowl"]),
                         "trajectory": path.name})
            continue
        formula = rng.choice(FORMULAS)
        if kind == "inline":
            rows.append({"formula": formula, "trace": json.dumps(steps)})
        elif kind == "word":
            word = "; ".join(" & ".join(s) or "1" for s in steps)
            rows.append({"formula": formula, "trace": f"{word}; cycle{{a}}"})
        else:
            path = tmp_path / f"trace{i}.json"
            path.write_text(json.dumps(steps))
            rows.append({"formula": formula, "trajectory": path.name})
    pairs = tmp_path / "pairs.jsonl"
    pairs.write_text("".join(json.dumps(r) + "\n" for r in rows))
    return pairs, rows


def _expected(pairs: Path, rows: list[dict], semantics: str) -> list[dict | str]:
    """Pair by pair through ``check_source`` (the path of ``ltlkit check``): the verdict's
    fields, or 'error' for a pair it refuses."""
    from ltlkit._pairs import pair_source

    out: list[dict | str] = []
    for i, row in enumerate(rows, start=1):
        try:
            source = pair_source(pairs, f"line {i}", row)
            verdict = check_source(row["formula"], source, semantics=semantics).verdict
        except ltlkit.LtlkitError:
            out.append("error")
            continue
        out.append({k: verdict.to_dict()[k] for k in VERDICT_FIELDS})
    return out


def _got(result) -> list[dict | str]:
    return ["error" if r["error"] else {k: r[k] for k in VERDICT_FIELDS} for r in result.rows]


@pytest.mark.parametrize("semantics", ["finite", "lasso"])
def test_local_engine_gives_the_verdicts_of_check(tmp_path, semantics):
    pairs, rows = _random_pairs(tmp_path, 120, seed=1)
    result = ltlkit.check_many(pairs, semantics=semantics, batch_size=7)
    expected = _expected(pairs, rows, semantics)
    assert _got(result) == expected
    assert result.checked == 120 and result.skipped == 0
    # finite semantics refuse the words' loops: those pairs are errors, named in their rows
    errors = result.errors
    assert (len(errors) > 0) == (semantics == "finite")
    assert all("pairs.jsonl line" in r["error"] for r in errors)


def test_tuples_and_errors_in_python(tmp_path):
    traj = tmp_path / "t.csv"
    traj.write_text("x,y\n0.1,0.1\n0.5,0.21\n")
    result = ltlkit.check_many([("F bowl", traj), ("F a", [["a"]]), ("F (", [["a"]]),
                                ("F a", tmp_path / "missing.json"), ("", [["a"]])])
    assert [r["key"] for r in result.rows] == ["0", "1", "2", "3", "4"]
    assert [r["verdict"] for r in result.rows[:2]] == ["satisfied", "satisfied"]
    assert "pair 2:" in result.rows[2]["error"] and "F (" in result.rows[2]["error"]
    assert "missing.json: no such file" in result.rows[3]["error"]
    assert "non-empty" in result.rows[4]["error"]
    assert result.counts == {"satisfied": 2, "violated": 0, "inconclusive": 0, "error": 3}
    with pytest.raises(ConfigError, match="engine must be one of"):
        ltlkit.check_many([], engine="spark")  # type: ignore[arg-type]


@pytest.mark.parametrize("suffix", [".jsonl", ".csv"])
def test_report_resumes_after_a_cut(tmp_path, suffix):
    pairs, _ = _random_pairs(tmp_path, 60, seed=2)
    report = tmp_path / f"report{suffix}"
    full = ltlkit.check_many(pairs, report=report, semantics="lasso", batch_size=5)
    text = report.read_text()
    lines = text.splitlines(keepends=True)
    head = 1 if suffix == ".csv" else 0
    kept = lines[:head + 25]
    # a crash mid-write: 25 rows kept, the next one cut in the middle
    report.write_text("".join(kept) + lines[head + 25][:17])
    again = ltlkit.check_many(pairs, report=report, semantics="lasso", batch_size=5)
    assert again.skipped == 25 and again.checked == 35
    assert again.rows == full.rows
    final = ltlkit.check_many(pairs, report=report, semantics="lasso")
    assert final.checked == 0 and final.rows == full.rows
    keys = [r["key"] for r in _report_rows(report)]
    assert sorted(keys) == sorted(r["key"] for r in full.rows)  # each pair once


def _report_rows(path: Path) -> list[dict]:
    from ltlkit._batch_report import Report

    return list(Report(path)._parse(path.read_text())[0])


def test_error_rows_are_checked_again_and_other_options_are_refused(tmp_path):
    pairs = tmp_path / "p.jsonl"
    pairs.write_text('{"formula": "F a", "trajectory": "t.json"}\n'
                     '{"formula": "F a", "trace": "[[\\"a\\"]]"}\n')
    report = tmp_path / "r.jsonl"
    first = ltlkit.check_many(pairs, report=report)
    assert "t.json: no such file" in first.rows[0]["error"]
    (tmp_path / "t.json").write_text('[["b"], ["a"]]')  # fixed: checked again
    second = ltlkit.check_many(pairs, report=report)
    assert second.checked == 1 and second.rows[0]["verdict"] == "satisfied"
    with pytest.raises(DataError, match="written for another pair or other options"):
        ltlkit.check_many(pairs, report=report, semantics="rv")


def test_cli_report_and_bad_pairs(tmp_path, capsys):
    pairs = tmp_path / "pairs.csv"
    pairs.write_text('formula,trace\nF a,"[[""b""],[""a""]]"\nG b,"[[""b""],[""a""]]"\n'
                     'F (,"[[""a""]]"\nF a,"[[1]]"\n')
    report = tmp_path / "out.csv"
    assert main(["check", "--pairs", str(pairs), "--report", str(report)]) == 2
    captured = capsys.readouterr()
    assert "4 pairs: 1 satisfied, 1 violated, 0 inconclusive, 2 not checked" in captured.out
    assert f"ltlkit: error: {pairs} row 3:" in captured.err
    rows = {r["key"]: r for r in _report_rows(report)}
    assert rows["pairs.csv:1"]["verdict"] == "satisfied"
    assert rows["pairs.csv:2"]["ok"] is False and rows["pairs.csv:2"]["step"] == 1
    assert "row 3" in rows["pairs.csv:3"]["error"] and "row 4" in rows["pairs.csv:4"]["error"]
    # the report must not overwrite the pairs, nor land where it would be read as pairs
    assert main(["check", "--pairs", str(pairs), "--report", str(pairs)]) == 2
    assert "--report" in capsys.readouterr().err
    assert main(["check", "--pairs", str(tmp_path), "--report", str(tmp_path / "r.csv")]) == 2
    assert "inside the pairs folder" in capsys.readouterr().err
    assert main(["check", "F a", str(pairs), "--engine", "ray"]) == 2


def test_cli_folder_of_pairs_files_to_stdout(tmp_path, capsys):
    folder = tmp_path / "runs"
    folder.mkdir()
    (folder / "a.jsonl").write_text('{"formula": "F a", "trace": "a"}\n')
    (folder / "b.csv").write_text("formula,trace\nG a,a; !a\n")
    (folder / "notes.txt").write_text("not pairs")
    assert main(["check", "--pairs", str(folder), "--json"]) == 1
    docs = [json.loads(line) for line in capsys.readouterr().out.splitlines()]
    assert [(d.get("key"), d.get("verdict")) for d in docs[:2]] == [
        ("a.jsonl:1", "satisfied"), ("b.csv:1", "violated")]
    assert docs[-1]["summary"]["pairs"] == 2


def test_a_killed_run_resumes_from_its_report(tmp_path):
    """A real interruption: the CLI killed (SIGKILL) while it writes the report."""
    pairs, _ = _random_pairs(tmp_path, 400, seed=3)
    report = tmp_path / "report.jsonl"
    env = {**os.environ, "PYTHONPATH": str(Path(ltlkit.__file__).parents[1])}
    argv = [sys.executable, "-m", "ltlkit", "check", "--pairs", str(pairs), "--report",
            str(report), "--semantics", "lasso", "--batch-size", "2"]
    proc = subprocess.Popen(argv, env=env, stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL)
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline and proc.poll() is None:
        if report.exists() and report.read_text().count("\n") >= 10:
            proc.send_signal(signal.SIGKILL)
            break
        time.sleep(0.01)
    proc.wait()
    assert proc.returncode == -signal.SIGKILL, "the run finished before it could be killed"
    written = report.read_text().count("\n")
    assert 10 <= written < 400
    resumed = ltlkit.check_many(pairs, report=report, semantics="lasso")
    assert resumed.skipped == written and resumed.checked == 400 - written
    fresh = ltlkit.check_many(pairs, semantics="lasso")
    assert resumed.rows == fresh.rows


def test_the_local_engine_never_imports_ray(tmp_path):
    pairs, _ = _random_pairs(tmp_path, 5, seed=6)
    code = ("import sys, ltlkit; ltlkit.check_many(sys.argv[1]); "
            "print('ray' in sys.modules, 'rosbags' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code, str(pairs)], capture_output=True,
                         text=True, check=True, timeout=120,
                         env={**os.environ, "PYTHONPATH": str(Path(ltlkit.__file__).parents[1])})
    assert out.stdout.split() == ["False", "False"]


# -- a real local Ray cluster (the ray_cluster fixture of conftest.py) ---------------------

@pytest.mark.slow
def test_ray_engine_gives_the_local_verdicts(ray_cluster, tmp_path):
    pairs, _ = _random_pairs(tmp_path, 150, seed=4)
    with pairs.open("a") as fh:  # bad pairs: reported in their rows on both engines
        fh.write('{"formula": "F a", "trajectory": "nowhere.csv"}\nnot json\n'
                 '{"formula": "G (a", "trace": "a"}\n')
    local = ltlkit.check_many(pairs, semantics="lasso", batch_size=9)
    report = tmp_path / "ray.jsonl"
    remote = ltlkit.check_many(pairs, engine="ray", semantics="lasso", batch_size=9,
                               report=report)
    assert remote.rows == local.rows
    assert remote.counts["error"] == 3
    assert {r["key"] for r in _report_rows(report)} == {r["key"] for r in local.rows}


@pytest.mark.slow
def test_ray_worker_killed_mid_run_loses_no_pair(ray_cluster, tmp_path):
    """SIGKILL a worker while it runs a batch: Ray retries the task; every pair is reported."""
    pairs, _ = _random_pairs(tmp_path, 600, seed=5)
    killed: list[int] = []

    def kill_one() -> None:
        deadline = time.monotonic() + 60
        while not killed and time.monotonic() < deadline:
            for pid in os.listdir("/proc"):
                try:
                    title = Path(f"/proc/{pid}/cmdline").read_bytes().split(b"\0")[0]
                except (OSError, ValueError):
                    continue
                if title == b"ray::check_chunk":
                    os.kill(int(pid), signal.SIGKILL)
                    killed.append(int(pid))
                    return
            time.sleep(0.005)

    killer = threading.Thread(target=kill_one)
    killer.start()
    report = tmp_path / "ray.csv"
    result = ltlkit.check_many(pairs, engine="ray", semantics="lasso", batch_size=40,
                               report=report)
    killer.join()
    assert killed, "no worker was running a batch to kill"
    assert result.errors == [] and len(result.rows) == 600
    assert result.rows == ltlkit.check_many(pairs, semantics="lasso").rows
    assert len(_report_rows(report)) == 600
