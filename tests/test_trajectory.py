"""Trajectory and Trace: construction, derivatives, file round trips, bad inputs."""
from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import pytest

from ltlkit.errors import TraceError, TrajectoryError
from ltlkit.trajectory import Trace, Trajectory
from ltlkit.workspace import Region, Workspace

EXAMPLES = Path(__file__).resolve().parents[1] / "examples" / "data"


def test_uniform_trajectory_derivatives():
    pts = np.array([[0, 0], [1, 0], [3, 0], [6, 0]], dtype=float)
    t = Trajectory(pts, dt=0.5)
    assert (t.T, t.dim, t.dt, t.uniform) == (4, 2, 0.5, True)
    np.testing.assert_allclose(t.times, [0, 0.5, 1.0, 1.5])
    np.testing.assert_allclose(t.velocities(), [[2, 0], [4, 0], [6, 0]])
    np.testing.assert_allclose(t.accelerations(), [[4, 0], [4, 0]])
    assert t.duration == pytest.approx(1.5)
    assert not t.points.flags.writeable


def test_timestamped_trajectory():
    t = Trajectory([[0, 0], [1, 1], [2, 2]], times=[0.0, 1.0, 3.0])
    assert t.dt == pytest.approx(1.5) and not t.uniform
    np.testing.assert_allclose(t.velocities(), [[1, 1], [0.5, 0.5]])
    np.testing.assert_allclose(t.accelerations(), [[-1 / 3, -1 / 3]])  # (0.5-1) / ((3-0)/2)
    single = Trajectory([[0.5, 0.5]])
    assert single.T == 1 and single.velocities().shape == (0, 2)
    assert single.accelerations().shape == (0, 2)


@pytest.mark.parametrize("fragment, kwargs", [
    ("empty trajectory", {"points": np.zeros((0, 2))}),
    ("row 2, coordinate 1: value is not finite", {"points": [[0, 0], [np.nan, 0]]}),
    ("row 1, coordinate 2: value is not finite", {"points": [[0, np.inf]]}),
    ("row 2: ragged rows", {"points": [[0, 0], [1, 1, 1]]}),
    (r"must be a \(T, d\) array", {"points": [1.0, 2.0]}),
    ("dt must be a positive number", {"points": [[0, 0]], "dt": 0.0}),
    ("row 3: time 1 does not increase", {"points": [[0, 0]] * 3, "times": [0, 1, 1]}),
    ("times must have shape", {"points": [[0, 0]] * 3, "times": [0, 1]}),
    ("points must be numbers", {"points": [["a", "b"]]}),
])
def test_bad_trajectories(fragment, kwargs):
    with pytest.raises(TrajectoryError, match=fragment):
        Trajectory(**kwargs)


@pytest.mark.parametrize("suffix", [".csv", ".npz", ".json"])
@pytest.mark.parametrize("dim", [2, 3])
def test_trajectory_round_trip(tmp_path: Path, suffix: str, dim: int):
    rng = np.random.default_rng(dim)
    traj = Trajectory(rng.uniform(0, 1, size=(17, dim)),
                      times=np.cumsum(rng.uniform(0.05, 0.2, 17)))
    back = Trajectory.load(traj.save(tmp_path / f"t{suffix}"))
    assert np.array_equal(back.points, traj.points)   # coordinates are written exactly
    np.testing.assert_allclose(back.times, traj.times, rtol=1e-11)
    assert back.dt == pytest.approx(traj.dt)


def test_csv_without_time_uses_dt(tmp_path: Path):
    path = tmp_path / "a.csv"
    path.write_text("# a comment\nX, Y\n0,0\n\n1,2\n")
    traj = Trajectory.load(path, dt=0.25)
    np.testing.assert_allclose(traj.points, [[0, 0], [1, 2]])
    np.testing.assert_allclose(traj.times, [0, 0.25])
    assert Trajectory.load(path).dt == pytest.approx(0.1)
    with pytest.raises(TrajectoryError, match=r"wrong dimension.*expected 3"):
        Trajectory.load(path, dim=3)


BAD_CSV = [
    ("empty file", ""),
    ("no data rows", "x,y\n"),
    ("missing column 'y'", "x,t\n0,0\n"),
    ("unknown column 'w'", "x,y,w\n0,0,0\n"),
    ("duplicate column 't'", "x,y,t,time\n0,0,0,0\n"),
    (r"row 2 \(line 3\): ragged row: expected 2 values, got 3", "x,y\n0,0\n1,1,1\n"),
    (r"row 1 \(line 2\), column 'y': not a number: 'abc'", "x,y\n0,abc\n"),
    (r"row 1 \(line 2\), column 'x': not a number: ''", "x,y\n,1\n"),
    (r"row 2 \(line 3\), column 'x': value is not finite \(nan\)", "x,y\n0,0\nnan,1\n"),
    (r"row 1 \(line 2\), column 'z': value is not finite \(inf\)", "x,y,z\n0,0,inf\n"),
    (r"row 3 \(line 4\), column 't': time 0.1 does not increase \(previous 0.2\)",
     "x,y,t\n0,0,0\n1,1,0.2\n2,2,0.1\n"),
]


@pytest.mark.parametrize("fragment, text", BAD_CSV)
def test_bad_csv(tmp_path: Path, fragment: str, text: str):
    path = tmp_path / "bad.csv"
    path.write_text(text)
    with pytest.raises(TrajectoryError, match=fragment) as info:
        Trajectory.load(path)
    assert str(info.value).startswith(str(path))


BAD_JSON = [
    ("missing field 'points'", {"dt": 0.1}),
    ("unknown field 'pts'", {"points": [[0, 0]], "pts": 1}),
    ("empty trajectory", {"points": []}),
    ("row 2: ragged rows: expected 2 coordinates, got 1", [[0, 0], [1]]),
    ("row 1, coordinate 2: not a number: 'a'", [[0, "a"]]),
    ("wrong dimension: 4 coordinates", [[0, 0, 0, 0]]),
    ("row 2: time 0 does not increase", {"points": [[0, 0], [1, 1]], "times": [0, 0]}),
    ("field 'dt' must be a number", {"points": [[0, 0]], "dt": "fast"}),
    ("row 1: expected a list of coordinates", [1, 2]),
    ("row 2, coordinate 1: value is not finite", [[0, 0], [float("nan"), 0]]),  # NaN in JSON
    ("row 1, coordinate 2: value is not finite", {"points": [[0, float("-inf")]]}),
]


@pytest.mark.parametrize("fragment, doc", BAD_JSON)
def test_bad_json(tmp_path: Path, fragment: str, doc):
    path = tmp_path / "bad.json"
    path.write_text(json.dumps(doc))
    with pytest.raises(TrajectoryError, match=fragment) as info:
        Trajectory.load(path)
    assert str(path) in str(info.value)


@pytest.mark.parametrize("fragment, arrays", [
    ("missing array 'points'", {"times": np.arange(3.0)}),
    ("row 2, coordinate 1: value is not finite", {"points": np.array([[0, 0], [np.nan, 0]])}),
    ("unknown array 'extra'", {"points": np.zeros((2, 2)), "extra": np.zeros(1)}),
    ("row 2: time 0 does not increase", {"points": np.zeros((2, 2)), "times": np.zeros(2)}),
])
def test_bad_npz(tmp_path: Path, fragment, arrays):
    path = tmp_path / "bad.npz"
    np.savez(path, **arrays)
    with pytest.raises(TrajectoryError, match=fragment):
        Trajectory.load(path)


@pytest.mark.parametrize("fragment, name, content", [
    ("file not found", "nope.csv", None),
    ("unsupported trajectory format '.txt'", "a.txt", "x,y\n0,0\n"),
    ("cannot read NPZ file", "a.npz", "not a zip"),
    ("invalid JSON at line 1", "a.json", "[[0, 0],"),
])
def test_bad_files(tmp_path: Path, fragment, name, content):
    path = tmp_path / name
    if content is not None:
        path.write_text(content)
    with pytest.raises(TrajectoryError, match=fragment):
        Trajectory.load(path)


# --- traces --------------------------------------------------------------------------------

def test_trace_from_sets_and_columns():
    tr = Trace.from_sets([["b"], [], ["a", "b"]])
    assert tr.aps == ("a", "b") and tr.T == 3 == len(tr)
    assert tr.valuations.tolist() == [[False, True], [False, False], [True, True]]
    assert tr.sets() == [frozenset({"b"}), frozenset(), frozenset({"a", "b"})]
    assert tr.columns(["b", "z"]).tolist() == [[True, False], [False, False], [True, False]]
    with pytest.raises(TraceError, match="proposition 'z' is not in the trace"):
        tr.columns(["z"], missing="error")
    declared = Trace.from_sets([["a"]], aps=["c", "a"])
    assert declared.aps == ("c", "a") and declared.valuations.tolist() == [[False, True]]


def test_trace_from_trajectory_labels_through_workspace():
    ws = Workspace((Region.box("a", (0, 0), (0.5, 1)), Region.disc("b", (0.8, 0.8), 0.2)))
    traj = Trajectory([[0.2, 0.2], [0.5, 0.5], [0.9, 0.9], [0.6, 0.1]])
    tr = Trace.from_trajectory(traj, ws)
    assert tr.aps == ("a", "b") and tr.workspace == "workspace"
    assert tr.sets() == [{"a"}, {"a"}, {"b"}, set()]
    assert np.array_equal(tr.points, traj.points)


@pytest.mark.parametrize("suffix", [".json", ".csv"])
def test_trace_round_trip(tmp_path: Path, suffix: str):
    tr = Trace.from_sets([["a"], [], ["a", "c"]], aps=["a", "b", "c"])
    back = Trace.load(tr.save(tmp_path / f"tr{suffix}"))
    assert back.aps == tr.aps and np.array_equal(back.valuations, tr.valuations)


def test_trace_plain_json_list(tmp_path: Path):
    path = tmp_path / "t.json"
    path.write_text('[["stove"], [], ["bowl", "counter"]]')
    assert Trace.load(path).sets() == [{"stove"}, set(), {"bowl", "counter"}]


@pytest.mark.parametrize("name, content", [
    ("t.json", '[["a"], ["a", "b"]]'),
    ("t.json", '{"aps": ["a", "b", "c"], "trace": [["a"], ["b"]]}'),
    ("t.csv", "a,b\n1,0\n1,1\n"),
])
def test_loaded_trace_remembers_its_file(tmp_path: Path, name, content):
    path = tmp_path / name
    path.write_text(content)
    tr = Trace.load(path)
    assert tr.source == str(path) and tr.workspace is None
    assert tr == Trace(tr.aps, tr.valuations)  # the file is not part of the value
    assert Trace.from_sets([["a"]]).source is None


BAD_TRACES = [
    ("t.json", "[]", "empty trace"),
    ("t.json", '{"trace": [["a"]], "apps": []}', "unknown field 'apps'"),
    ("t.json", '{"aps": ["a"]}', "missing field 'trace'"),
    ("t.json", '[["a"], "b"]', "step 1: expected a list of propositions"),
    ("t.json", '[["a"], [3]]', "step 1: proposition 3 is not a string"),
    ("t.json", '[["a b"]]', "step 0: invalid proposition name 'a b'"),
    ("t.json", '{"aps": ["a"], "trace": [["a"], ["b"]]}', "step 1: proposition 'b' is not one"),
    ("t.json", '{"a": ', "invalid JSON"),
    ("t.csv", "a,b\n1,0\n0,2\n", r"step 1 \(line 3\), proposition 'b': expected 0 or 1, got '2'"),
    ("t.csv", "a,b\n1,0\n0\n", r"step 1 \(line 3\): ragged row: expected 2 values, got 1"),
    ("t.csv", "a,b\n1,\n", r"step 0 \(line 2\), proposition 'b': expected 0 or 1"),
    ("t.csv", "a,1b\n1,0\n", r"header \(line 1\): invalid proposition name '1b'"),
    ("t.csv", "a,a\n1,0\n", "duplicate proposition 'a'"),
    ("t.csv", "a,b\n", "empty trace"),
    ("t.csv", "", "empty file"),
    ("t.txt", "a\n1\n", "unsupported trace format"),
    ("missing.json", None, "file not found"),
]


@pytest.mark.parametrize("name, content, fragment", BAD_TRACES)
def test_bad_traces(tmp_path: Path, name, content, fragment):
    path = tmp_path / name
    if content is not None:
        path.write_text(content)
    with pytest.raises(TraceError, match=fragment) as info:
        Trace.load(path)
    assert str(path) in str(info.value)


@pytest.mark.parametrize("fragment, args", [
    ("valuations must have shape", (("a",), np.zeros((3, 2), bool))),
    ("empty trace", (("a",), np.zeros((0, 1), bool))),
    ("step 1, proposition 'a': expected 0 or 1", (("a",), np.array([[0], [2]]))),
    ("is an LTL keyword", (("X",), np.zeros((1, 1), bool))),
])
def test_bad_trace_objects(fragment, args):
    with pytest.raises(TraceError, match=fragment):
        Trace(*args)


# --- shipped examples ----------------------------------------------------------------------

def _first(trace: Trace, ap: str) -> int | None:
    hits = [t for t, s in enumerate(trace.sets()) if ap in s]
    return hits[0] if hits else None


def test_example_trajectories_behave_as_documented():
    k = Workspace.kitchen()
    ok = Trace.from_trajectory(Trajectory.load(EXAMPLES / "kitchen_ok.csv"), k)
    bad = Trace.from_trajectory(Trajectory.load(EXAMPLES / "kitchen_bad.csv"), k)
    soup = Trace.from_trajectory(Trajectory.load(EXAMPLES / "kitchen_soup.csv"), k)
    for tr in (ok, bad, soup):
        np.testing.assert_allclose(tr.points[0], [0.1, 0.1])
    assert _first(ok, "stove") is None and _first(ok, "bowl") is not None     # G !stove & F bowl
    assert _first(bad, "stove") is not None and _first(bad, "bowl") is not None
    assert _first(soup, "stove") is None
    onion = _first(soup, "onion")
    boards = [t for t, s in enumerate(soup.sets()) if "cutting_board" in s and t > onion]
    pots = [t for t, s in enumerate(soup.sets()) if "pot" in s]
    assert boards and pots and pots[-1] > boards[0]   # F onion & F (board & X F pot)


# --- write errors and byte-order marks ------------------------------------------------------

_TRAJ = Trajectory(np.array([[0.1, 0.1], [0.2, 0.3], [0.4, 0.5]]), dt=0.1)
_TRACE = Trace.from_sets([["a"], [], ["a", "b"]])

UNWRITABLE = [  # (object, where it goes, relative to tmp_path; the error it raises)
    (_TRAJ, "missing/t.csv", TrajectoryError),
    (_TRAJ, "missing/t.npz", TrajectoryError),
    (_TRAJ, "missing/t.json", TrajectoryError),
    (_TRAJ, "folder.csv", TrajectoryError),  # a folder stands where the file should go
    (_TRACE, "missing/t.json", TraceError),
    (_TRACE, "missing/t.csv", TraceError),
    (_TRACE, "folder.json", TraceError),
]


@pytest.mark.parametrize("obj, name, error", UNWRITABLE)
def test_save_where_it_cannot_write_names_the_file(tmp_path: Path, obj, name, error):
    (tmp_path / "folder.csv").mkdir()
    (tmp_path / "folder.json").mkdir()
    path = tmp_path / name
    with pytest.raises(error, match=re.escape(f"{path}: cannot write (")):
        obj.save(path)


BOM = "\ufeff"


@pytest.mark.parametrize("name, text, load, expect", [
    ("t.csv", BOM + "x,y\n0.1,0.1\n0.2,0.2\n", Trajectory.load, 2),
    ("t.json", BOM + '{"points": [[0.1, 0.1], [0.2, 0.2]]}', Trajectory.load, 2),
    ("t.csv", BOM + "a,b\n1,0\n0,1\n", Trace.load, ("a", "b")),
    ("t.json", BOM + '[["a"], ["b"]]', Trace.load, ("a", "b")),
])
def test_utf8_bom_does_not_corrupt_the_first_header(tmp_path: Path, name, text, load, expect):
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    got = load(path)
    assert (got.T if isinstance(got, Trajectory) else got.aps) == expect


# ----------------------------------------------------------------------------- loops

@pytest.mark.parametrize("suffix", [".csv", ".npz", ".json"])
@pytest.mark.parametrize("loop", [None, 0, 3, 6])
def test_trajectory_loop_round_trip(tmp_path: Path, suffix: str, loop):
    traj = Trajectory(np.random.default_rng(1).uniform(0, 1, size=(7, 2)), dt=0.25, loop=loop)
    back = Trajectory.load(traj.save(tmp_path / f"t{suffix}"))
    assert back.loop == loop and np.array_equal(back.points, traj.points)
    assert back == Trajectory(back.points, times=back.times, loop=loop)


@pytest.mark.parametrize("suffix", [".json", ".csv", ".word"])
@pytest.mark.parametrize("loop", [None, 0, 2])
def test_trace_loop_round_trip(tmp_path: Path, suffix: str, loop):
    tr = Trace.from_sets([["a"], [], ["a", "c"]], aps=["a", "b", "c"], loop=loop)
    back = Trace.load(tr.save(tmp_path / f"tr{suffix}"))
    assert back == tr and back.loop == loop and back.aps == tr.aps


def test_loop_attributes_and_copies():
    traj = Trajectory([[0, 0], [1, 0], [1, 1], [0, 1]], dt=0.5, loop=1)
    assert traj.loop == 1 and repr(traj).endswith("loop=1)") and traj.seam_dt == 0.5
    assert np.array_equal(traj.cycle, traj.points[1:])
    assert traj.with_points(traj.points * 2).loop == 1           # same steps: loop kept
    assert traj.with_loop(None).loop is None and traj.with_loop(None) != traj
    assert traj.unrolled(9).loop is None
    assert traj.unrolled(9).points[:, 0].tolist() == [0, 1, 1, 0, 1, 1, 0, 1, 1]
    assert traj.with_loop(None).unrolled(6).points[-1].tolist() == [0, 1]  # stays at the end
    tr = Trace.from_trajectory(traj, Workspace([Region.box("a", (0.5, 0), (1, 1))]))
    assert tr.loop == 1 and tr.lasso_loop == 1 and tr.with_loop(None).lasso_loop == 3
    assert tr.with_loop(0).loop == 0 and tr.with_loop(0) != tr


@pytest.mark.parametrize("loop, fragment", [
    (4, r"loop must be a step index in 0..3"),
    (-1, r"loop must be a step index in 0..3"),
    (True, "loop must be a step index .an int. or None"),
    (1.0, "loop must be a step index .an int. or None"),
    ("1", "loop must be a step index .an int. or None"),
])
def test_bad_loops(loop, fragment):
    with pytest.raises(TrajectoryError, match=fragment):
        Trajectory(np.zeros((4, 2)), loop=loop)
    with pytest.raises(TraceError, match=fragment):
        Trace(("a",), np.zeros((4, 1), dtype=bool), loop=loop)
    assert Trajectory(np.zeros((4, 2)), loop=np.int64(3)).loop == 3


@pytest.mark.parametrize("name, content, fragment", [
    ("t.csv", "# loop: 2\nx,y\n0,0\n1,1\n", "line 1: '# loop: 2' names step 2, but the file "
     "has 2 steps"),
    ("t.csv", "# loop: -1\nx,y\n0,0\n", "'# loop:' needs a step number"),
    ("t.csv", "x,y\n0,0\n# loop: 0\n# loop: 0\n", "line 4: a second '# loop:' comment"),
    ("t.json", '{"points": [[0, 0]], "loop": "0"}', "field 'loop' must be a step number"),
    ("t.json", '{"points": [[0, 0]], "loop": true}', "field 'loop' must be a step number"),
    ("t.json", '{"points": [[0, 0]], "loop": 1}', "loop must be a step index in 0..0"),
])
def test_bad_loops_in_trajectory_files(tmp_path: Path, name, content, fragment):
    path = tmp_path / name
    path.write_text(content)
    with pytest.raises(TrajectoryError, match=re.escape(fragment)):
        Trajectory.load(path)


@pytest.mark.parametrize("loop", [np.float64(1.0), np.array([0, 1])])
def test_bad_loop_arrays_in_npz(tmp_path: Path, loop):
    path = tmp_path / "t.npz"
    np.savez(path, points=np.zeros((3, 2)), loop=loop)
    with pytest.raises(TrajectoryError, match="array 'loop' must be one integer"):
        Trajectory.load(path)


WORDS = [  # (Spot word, sets per step, loop)
    ("a; !a & b; cycle{c; d}", [{"a"}, {"b"}, {"c"}, {"d"}], 2),
    ("cycle{a & b}", [{"a", "b"}], 0),
    ("(a & !b); 1; cycle{true}", [{"a"}, set(), set()], 2),
    ("a; b", [{"a"}, {"b"}], None),                    # no cycle: a finite trace
    ("x1 & !cycle; cycle{!x1 & cycle}", [{"x1"}, {"cycle"}], 1),
]


@pytest.mark.parametrize("text, sets, loop", WORDS)
def test_spot_words_read_and_written(text, sets, loop):
    import spot

    tr = Trace.from_word(text)
    assert tr.sets() == sets and tr.loop == loop
    assert Trace.from_word(tr.to_word(), aps=tr.aps) == tr
    if loop is not None:  # Spot reads what ltlkit writes, and ltlkit what Spot prints
        printed = str(spot.parse_word(tr.to_word()))
        assert Trace.from_word(printed, aps=tr.aps) == tr
        assert Trace.from_word(str(spot.parse_word(text)), aps=tr.aps) == tr


@pytest.mark.parametrize("text, fragment", [
    ("a; b | c; cycle{d}", "column 6: a trace step is one valuation: use & and ! only"),
    ("a; cycle{}", "column 10: expected a proposition, got '}'"),
    ("a;; b", "column 3: expected a proposition"),
    ("a & !a", "column 6: 'a' is both true and false in one step"),
    ("cycle{a}; b", "column 9: nothing may follow cycle{...}"),
    ("0", "column 1: a step cannot be false"),
    ("(a & b", "column 7: expected ')'"),
    ("a b", "column 3: expected ';', got 'b'"),
    ("a; X", "column 4: proposition name 'X' is an LTL keyword"),
    ("a @ b", "column 3: expected ';', got '@'"),
    ("", "empty trace: the Spot word has no steps"),
])
def test_bad_spot_words(text, fragment):
    with pytest.raises(TraceError, match=re.escape(fragment)):
        Trace.from_word(text)


@pytest.mark.parametrize("name, content, fragment", [
    ("t.json", '{"trace": "a; cycle{b}", "loop": 0}', "field 'loop' given with a Spot word"),
    ("t.json", '{"trace": "a; cycle{b}", "aps": ["a"]}', "'b' is not one of the declared"),
    ("t.json", '{"trace": [["a"]], "loop": 1.5}', "field 'loop' must be a step number"),
    ("t.csv", "# loop: 1\na\n1\n", "'# loop: 1' names step 1, but the file has 1 step "),
    ("t.word", "a; cycle{b", "column 11: expected '}'"),
])
def test_bad_loops_in_trace_files(tmp_path: Path, name, content, fragment):
    path = tmp_path / name
    path.write_text(content)
    with pytest.raises(TraceError, match=re.escape(fragment)):
        Trace.load(path)
