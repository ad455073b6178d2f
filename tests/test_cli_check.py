"""``ltlkit check`` and ``ltlkit automaton`` through ``main([...])``: exit codes, JSON, bad
input."""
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


DISAGREE = [  # (formula, trace, verdict per semantics): cases where the three semantics differ
    # the README's example: the weak X holds at the last step; staying in the bowl never
    # reaches the sink; some continuations go to the sink next, some do not
    ("G (bowl -> X sink)", [[], ["bowl"]],
     {"finite": "satisfied", "lasso": "violated", "rv": "inconclusive"}),
    # the strong X[!] fails at the last step; staying in `a` forever keeps `a` next
    ("G (a -> X[!] a)", [[], ["a"]],
     {"finite": "violated", "lasso": "satisfied", "rv": "inconclusive"}),
    # decided by the prefix: every semantics agrees, rv included
    ("F a", [[], ["a"]], {"finite": "satisfied", "lasso": "satisfied", "rv": "satisfied"}),
    ("G !a", [[], ["a"]], {"finite": "violated", "lasso": "violated", "rv": "violated"}),
]


@pytest.mark.parametrize("formula, trace, verdicts", DISAGREE)
@pytest.mark.parametrize("semantics", ["finite", "lasso", "rv"])
def test_semantics_option_gives_each_semantics_own_verdict(tmp_path, capsys, formula, trace,
                                                           verdicts, semantics):
    path = tmp_path / "trace.json"
    path.write_text(json.dumps(trace))
    want = verdicts[semantics]
    code = main(["check", formula, str(path), "--semantics", semantics, "--json"])
    doc = json.loads(capsys.readouterr().out)
    assert (doc["verdict"], doc["semantics"], doc["step"]) == (want, semantics, 1)
    assert code == (0 if want == "satisfied" else 1)
    assert main(["check", formula, str(path), "--semantics", semantics]) == code
    assert capsys.readouterr().out.startswith(f"{want} (step 1, {semantics})")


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
    (lambda f: ["check", "G (a", str(f["trace"])], "expected ')'"),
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
    ("p.jsonl", '{"formula": "F (a", "trace": [["a"]]}\n', "line 1: unexpected end of formula"),
    ("p.jsonl", '{"formula": "F a", "trajectory": "gone.csv"}\n', "gone.csv: no such file"),
    ("p.csv", "formula,trace\n", "no pairs"),
]


@pytest.mark.parametrize("name, content, words", BAD_PAIRS)
def test_bad_pairs_file_exits_2_naming_row_and_column(tmp_path, capsys, name, content, words):
    path = tmp_path / name
    path.write_text(content)
    assert main(["check", "--pairs", str(path)]) == 2
    assert words in capsys.readouterr().err


SOURCE_FILES = [  # (file name, content, words the error must contain) -- read by content
    ("m.json", '[["stove"], "bowl"]', "m.json: step 1: expected a list of propositions"),
    ("m.json", '[["stove"], [3]]', "m.json: step 1: proposition 3 is not a string"),
    ("m.json", '["stove", "bowl"]', "m.json: step 0: expected a list of propositions"),
    ("m.json", '[[0.1, 0.1], [0.2, "y"]]', "row 2, coordinate 2: not a number"),
    ("t3.csv", "x,y,z\n0.1,0.1,0\n0.2,0.2,0\n", "t3.csv: workspace 'kitchen' is 2-D"),
    ("t3.json", "[[0.1, 0.1, 0], [0.2, 0.2, 0]]", "t3.json: workspace 'kitchen' is 2-D"),
]


@pytest.mark.parametrize("name, content, words", SOURCE_FILES)
def test_malformed_or_mismatched_source_names_the_file_and_problem(tmp_path, capsys, name,
                                                                  content, words):
    path = tmp_path / name
    path.write_text(content)
    assert main(["check", "F bowl", str(path)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("ltlkit: error:") and words in err


BOM = "\ufeff"


@pytest.mark.parametrize("name, content, formula, first", [
    ("t.csv", BOM + "x,y\n0.1,0.1\n0.5,0.21\n", "F bowl", "satisfied (step 1"),
    ("t.csv", BOM + "X,Y,t\n0.1,0.1,0\n0.5,0.21,0.5\n", "F bowl", "satisfied (step 1"),
    ("t.csv", BOM + "a,b\n1,0\n0,1\n", "a U b", "satisfied (step 1"),
    ("t.json", BOM + '[["a"], ["b"]]', "a U b", "satisfied (step 1"),
    ("t.json", BOM + "[[0.1, 0.1], [0.5, 0.21]]", "F bowl", "satisfied (step 1"),
])
def test_utf8_bom_files_are_read_by_content(tmp_path, capsys, name, content, formula, first):
    path = tmp_path / name
    path.write_text(content, encoding="utf-8")
    assert main(["check", formula, str(path)]) == 0
    assert capsys.readouterr().out.startswith(first)


MORE_BAD_PAIRS = [  # (file name, content, words)
    ("p.jsonl", '{"formula": "F a", "trace": [["a"]], "trajectory": "t.csv"}\n',
     "p.jsonl line 1: both 'trajectory' and 'trace' given (ambiguous)"),
    ("p.csv", 'formula,trajectory,trace\nF a,t.csv,"[[""a""]]"\n',
     "p.csv row 1: both 'trajectory' and 'trace' given"),
    ("p.csv", 'formula,trace\nF a,"[[""a""]]"\nF a | b,"[[""a""]]",extra\n',
     "p.csv row 2: 1 more field(s) than the header"),
    ("p.csv", "formula,trace\nF a,[],x,y\n", "p.csv row 1: 2 more field(s)"),
    ("p.jsonl", '{"formula": 5, "trace": [["a"]]}\n', "line 1, column 'formula': not a string"),
    ("p.jsonl", '{"formula": ["F a"], "trace": [["a"]]}\n', "'formula': not a string"),
    ("p.jsonl", '{"trace": [["a"]]}\n', "p.jsonl line 1: missing column 'formula'"),
    ("p.csv", BOM + 'formula,trace\nF a,"[[""a""]]"\nF b,\n',  # BOM: 'formula' still found
     "p.csv row 2: missing column 'trajectory'"),
]


@pytest.mark.parametrize("name, content, words", MORE_BAD_PAIRS)
def test_ambiguous_extra_or_non_string_pair_rows_exit_2(tmp_path, capsys, name, content, words):
    path = tmp_path / name
    path.write_text(content, encoding="utf-8")
    (tmp_path / "t.csv").write_text("x,y\n0.1,0.1\n")
    assert main(["check", "--pairs", str(path)]) == 2
    assert words in capsys.readouterr().err


@pytest.mark.parametrize("rows, as_json", [(60, False), (60, True), (3, False)])
def test_pairs_results_are_written_beside_progress_lines(tmp_path, capsys, rows, as_json):
    path = tmp_path / "p.jsonl"
    path.write_text("".join(json.dumps({"formula": "F a", "trace": [["b"], ["a"]]}) + "\n"
                            for _ in range(rows)))
    argv = ["check", "--pairs", str(path), "--progress"] + (["--json"] if as_json else [])
    assert main(argv) == 0
    captured = capsys.readouterr()
    lines = captured.out.splitlines()
    assert len(lines) == rows + 1  # one clean line per row, then the summary
    heads = [json.loads(line)["row"] for line in lines[:-1]] if as_json else \
        [int(line.split(":")[0]) for line in lines[:-1]]
    assert heads == list(range(1, rows + 1))
    # stderr is not a terminal here: plain progress lines (the bar itself: test_progress.py),
    # never carriage-return redraws, ending with the count of pairs checked
    assert "\r" not in captured.err and f"{rows} pairs in" in captured.err


# -- trace propositions the formula does not use: a warning, or an error with --strict ---------

@pytest.fixture
def typo(tmp_path: Path) -> dict[str, Path]:
    """Logged runs that misspell `bowl`, as a JSON trace, a CSV trace and pairs files."""
    out = {"json": tmp_path / "run.json", "csv": tmp_path / "run.csv",
           "pairs": tmp_path / "pairs.csv", "jsonl": tmp_path / "pairs.jsonl"}
    out["json"].write_text(json.dumps([["counter"], ["counter", "bowel"]]))
    out["csv"].write_text("stove,bowel\n0,0\n0,1\n")
    out["pairs"].write_text('formula,trajectory,trace\n'
                            'F bowl,,"[[""bowel""]]"\n'
                            'F bowl,run.json,\n'
                            'G !stove & F bowl,traj.csv,\n')
    out["jsonl"].write_text(json.dumps({"formula": "F bowl", "trace": [["bowl"]]}) + "\n")
    (tmp_path / "traj.csv").write_text("x,y\n0.1,0.1\n0.5,0.21\n")
    return out


WARNED = [  # (argv builder, exit status, lines the stderr must hold, in order)
    (lambda f: ["check", "F bowl", str(f["json"])], 1,
     [("ltlkit: warning: {json}: the trace mentions 'bowel' (did you mean 'bowl'?), "
       "'counter', which 'F bowl' does not use; they are ignored")]),
    (lambda f: ["check", "F bowl & F counter", str(f["json"]), "--json"], 1,
     ["ltlkit: warning: {json}: the trace mentions 'bowel' (did you mean 'bowl'?), which"]),
    (lambda f: ["check", "G !stove & F bowl", str(f["csv"]), "--semantics", "rv"], 1,
     ["ltlkit: warning: {csv}: the trace mentions 'bowel' (did you mean 'bowl'?), which"]),
    (lambda f: ["check", "--pairs", str(f["pairs"])], 1,
     ["ltlkit: warning: {pairs} row 1: the trace mentions 'bowel' (did you mean 'bowl'?)",
      "ltlkit: warning: {pairs} row 2: {json}: the trace mentions 'bowel'"]),
]


@pytest.mark.parametrize("argv, code, lines", WARNED)
def test_unknown_trace_propositions_warn_on_stderr(typo, capsys, argv, code, lines):
    assert main(argv(typo)) == code
    captured = capsys.readouterr()
    err = captured.err.splitlines()
    assert len(err) == len(lines)  # one line per trace, nothing else
    for got, want in zip(err, lines, strict=True):
        assert got.startswith(want.format(**typo))
    if "--json" in argv(typo):
        assert json.loads(captured.out)["verdict"] == "violated"  # stdout stays clean JSON
    else:
        assert "ltlkit: warning" not in captured.out


STRICT = [  # (argv builder, words of the error)
    (lambda f: ["check", "F bowl", str(f["json"]), "--strict"],
     ("ltlkit: error: {json}: the trace mentions 'bowel' (did you mean 'bowl'?), 'counter', "
      "which 'F bowl' does not use (--strict)")),
    (lambda f: ["check", "F bowl", str(f["csv"]), "--strict", "--json"],
     ("ltlkit: error: {csv}: the trace mentions 'stove', 'bowel' (did you mean 'bowl'?), "
      "which")),  # CSV: in column order
    (lambda f: ["check", "--pairs", str(f["pairs"]), "--strict"],
     "ltlkit: error: {pairs} row 1: the trace mentions 'bowel' (did you mean 'bowl'?)"),
]


@pytest.mark.parametrize("argv, words", STRICT)
def test_strict_makes_unknown_trace_propositions_exit_2(typo, capsys, argv, words):
    assert main(argv(typo)) == 2
    captured = capsys.readouterr()
    assert captured.err.startswith(words.format(**typo)) and captured.out == ""


@pytest.mark.parametrize("argv, code, first", [
    (lambda f: ["check", "F bowl & F sink", str(f["jsonl"].with_name("ok.json")), "--strict"],
     1, "violated (step 1, finite)"),  # sink never holds
    (lambda f: ["check", "--pairs", str(f["jsonl"]), "--strict"], 0, "1: satisfied"),
    (lambda f: ["check", "G !stove & F bowl", str(f["pairs"].with_name("traj.csv")),
                "--strict"], 0, "satisfied (step 1, finite)"),
])
def test_no_warning_for_unmentioned_formula_propositions_or_trajectories(typo, capsys, argv,
                                                                         code, first):
    typo["jsonl"].with_name("ok.json").write_text(json.dumps([[], ["bowl"]]))  # no sink: false
    assert main(argv(typo)) == code
    captured = capsys.readouterr()
    assert captured.out.startswith(first) and captured.err == ""
