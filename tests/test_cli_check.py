"""``ltlkit check`` and ``ltlkit automaton`` through ``main([...])``: exit codes, JSON, bad input."""
from __future__ import annotations

import json
from pathlib import Path

import pytest

from ltlkit.cli import main

EXAMPLES = Path(__file__).resolve().parents[1] / "examples" / "data"


@pytest.fixture
def files(tmp_path: Path) -> dict[str, Path]:
    """Small trajectory and trace files in every supported format."""
    out = {
        "traj": tmp_path / "traj.csv",            # start -> bowl (0.5, 0.21), avoiding stove
        "hot": tmp_path / "hot.csv",              # start -> stove
        "trace": tmp_path / "trace.json",
        "trace_csv": tmp_path / "trace.csv",
        "formula": tmp_path / "spec.ltl",
    }
    out["traj"].write_text("x,y\n0.1,0.1\n0.3,0.15\n0.5,0.21\n")
    out["hot"].write_text("x,y\n0.1,0.1\n0.3,0.4\n0.5,0.6\n0.5,0.21\n")
    out["trace"].write_text(json.dumps([["a"], ["a", "b"], []]))
    out["trace_csv"].write_text("a,b\n1,0\n1,1\n0,0\n")
    out["formula"].write_text("G !stove & F bowl\n")
    return out


def test_single_trajectory_satisfied_and_violated(files, capsys):
    assert main(["check", "G !stove & F bowl", str(files["traj"])]) == 0
    assert capsys.readouterr().out.startswith("satisfied (step 2, finite)")
    assert main(["check", f"@{files['formula']}", str(files["hot"]), "--workspace",
                 "kitchen"]) == 1
    out = capsys.readouterr().out
    assert out.startswith("violated (step 2, finite)") and "in counter, stove" in out


def test_json_output_and_trace_files(files, capsys):
    assert main(["check", "F b & G(a -> X b)", str(files["trace"]), "--json"]) == 1
    doc = json.loads(capsys.readouterr().out)
    assert doc["verdict"] == "violated" and doc["semantics"] == "finite" and doc["step"] == 2
    assert main(["check", "a U b", str(files["trace_csv"]), "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert (doc["ok"], doc["step"], doc["valuation"]) == (True, 1, ["a", "b"])


@pytest.mark.parametrize("semantics, code", [("finite", 1), ("lasso", 1), ("rv", 1)])
def test_semantics_option(files, capsys, semantics, code):
    assert main(["check", "G F a", str(files["trace"]), "--semantics", semantics]) == code
    assert f", {semantics})" in capsys.readouterr().out


def test_rv_inconclusive_is_exit_1(files, capsys):
    assert main(["check", "F c", str(files["trace"]), "--semantics", "rv", "--json"]) == 1
    assert json.loads(capsys.readouterr().out)["verdict"] == "inconclusive"


def test_shipped_example_trajectory(capsys):
    if not (EXAMPLES / "kitchen_ok.csv").is_file():
        pytest.skip("examples/data not present")
    assert main(["check", "G !stove & F bowl", str(EXAMPLES / "kitchen_ok.csv"),
                 "--workspace", "kitchen"]) == 0
    assert main(["check", "G !stove & F bowl", str(EXAMPLES / "kitchen_bad.csv")]) == 1
    assert "stove" in capsys.readouterr().out


def test_pairs_csv_and_jsonl(files, tmp_path, capsys):
    pairs = tmp_path / "pairs.csv"
    pairs.write_text('formula,trajectory,trace\n'
                     'G !stove & F bowl,traj.csv,\n'
                     'F a,,"[[""b""], [""a""]]"\n'
                     'G !stove,hot.csv,\n')
    assert main(["check", "--pairs", str(pairs)]) == 1
    lines = capsys.readouterr().out.strip().splitlines()
    assert [line.split(":")[0] for line in lines[:3]] == ["1", "2", "3"]
    assert lines[-1] == "3 pairs: 2 satisfied, 1 violated, 0 inconclusive"
    jsonl = tmp_path / "pairs.jsonl"
    jsonl.write_text(json.dumps({"formula": "F a", "trace": [["a"]]}) + "\n\n"
                     + json.dumps({"formula": "F bowl", "trajectory": str(files["traj"])}) + "\n")
    assert main(["check", "--pairs", str(jsonl), "--json"]) == 0
    docs = [json.loads(line) for line in capsys.readouterr().out.splitlines()]
    assert [d.get("row") for d in docs[:2]] == [1, 3]
    assert docs[-1] == {"summary": {"pairs": 2, "satisfied": 2, "violated": 0,
                                    "inconclusive": 0}}


def test_automaton_command_prints_each_kind_and_format(capsys):
    assert main(["automaton", "a U b"]) == 0
    assert capsys.readouterr().out.startswith("finite automaton: 2 states")
    assert main(["automaton", "a U b", "--kind", "monitor", "--format", "hoa"]) == 0
    assert "parity min even" in capsys.readouterr().out
    assert main(["automaton", "G F a", "--kind", "buchi", "--format", "dot"]) == 0
    assert capsys.readouterr().out.startswith("digraph")


BAD = [  # (argv builder, words the error must contain)
    (lambda f: ["check", "G (a", str(f["trace"])], "missing closing parenthesis"),
    (lambda f: ["check", "F a", str(f["trace"].with_name("nope.json"))], "nope.json: no such"),
    (lambda f: ["check", "F bowl", str(f["traj"]), "--workspace", "moon.txt"], "moon.txt"),
    (lambda f: ["check", "F moon", str(f["traj"])], "'moon' of 'F moon'"),
    (lambda f: ["check", "@" + str(f["formula"].with_name("none.ltl")), str(f["traj"])],
     "none.ltl"),
    (lambda f: ["check", "F a"], "FORMULA and TRAJECTORY"),
    (lambda f: ["check", "F a", str(f["traj"]), "--pairs", str(f["traj"])], "not both"),
    (lambda f: ["automaton", "a U"], "unexpected end"),
]


@pytest.mark.parametrize("argv, words", BAD)
def test_bad_input_exits_2_naming_the_problem(files, capsys, argv, words):
    assert main(argv(files)) == 2
    err = capsys.readouterr().err
    assert err.startswith("ltlkit: error:") and words in err


BAD_PAIRS = [  # (file name, content, words)
    ("p.csv", "formula,trace\n,[[]]\n", "p.csv row 1: missing column 'formula'"),
    ("p.csv", "formula,trace\nF a,[[]]\nF b,\n", "p.csv row 2: missing column 'trajectory'"),
    ("p.csv", "formula,trace\nF a,[[\n", "row 1, column 'trace': not valid JSON"),
    ("p.jsonl", '{"formula": "F a", "trace": [["a"]]}\n[1]\n', "p.jsonl line 2: expected"),
    ("p.jsonl", '{"formula": "F (a", "trace": [["a"]]}\n', "line 1: missing closing"),
    ("p.jsonl", '{"formula": "F a", "trajectory": "gone.csv"}\n', "gone.csv: no such file"),
    ("p.csv", "formula,trace\n", "no pairs"),
]


@pytest.mark.parametrize("name, content, words", BAD_PAIRS)
def test_bad_pairs_file_exits_2_naming_row_and_column(tmp_path, capsys, name, content, words):
    path = tmp_path / name
    path.write_text(content)
    assert main(["check", "--pairs", str(path)]) == 2
    assert words in capsys.readouterr().err
