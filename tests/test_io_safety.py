"""Files on disk (issue 12): outputs that name an input, atomic writes, oversized CSV cells,
hostile workspace files (ltlkit/_io.py, ltlkit/cli/_common.py, ltlkit/_workspace_io.py)."""
from __future__ import annotations

import os
import signal
import stat
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from ltlkit import _io
from ltlkit.cli import main
from ltlkit.errors import DataError, TraceError, TrajectoryError, WorkspaceError
from ltlkit.trajectory import Trace, Trajectory
from ltlkit.workspace import Workspace

BIG = 200_000  # characters: over the csv module's 128 KiB field limit


def _traj(path: Path, n: int = 8) -> Path:
    Trajectory(np.linspace((0.1, 0.1), (0.5, 0.21), n), dt=0.1).save(path)
    return path


def _leftovers(folder: Path, *keep: str) -> list[str]:
    return sorted(set(os.listdir(folder)) - set(keep))


# -- 3. an output that names an input -------------------------------------------------------

@pytest.fixture
def d(tmp_path: Path) -> dict[str, str]:
    """A trajectory, a workspace file, links to them, a formula file and a run folder."""
    _traj(tmp_path / "in.csv")
    os.symlink(tmp_path / "in.csv", tmp_path / "link.csv")
    os.link(tmp_path / "in.csv", tmp_path / "hard.csv")
    Workspace.kitchen().save(tmp_path / "ws.json")
    Workspace.kitchen().save(tmp_path / "ws.yaml")
    (tmp_path / "f.json").write_text("F bowl\n")
    (tmp_path / "run").mkdir()
    (tmp_path / "run" / "test.json").write_text("{}\n")
    return {"tmp": str(tmp_path)}


SMOOTH = "smooth {tmp}/in.csv --vmax 1 --amax 5 "
CLASHES = [  # (argv, the error after "ltlkit: error: ")
    (SMOOTH + "--out {tmp}/in.csv",
     "--out {tmp}/in.csv would overwrite the input TRAJ {tmp}/in.csv: give another"),
    (SMOOTH + "--out {tmp}/./in.csv", "--out {tmp}/./in.csv would overwrite the input TRAJ"),
    (SMOOTH + "--out {tmp}/link.csv",
     "--out {tmp}/link.csv would overwrite the input TRAJ {tmp}/in.csv (both are {tmp}/in.csv)"),
    (SMOOTH + "--out {tmp}/hard.csv", "--out {tmp}/hard.csv would overwrite the input TRAJ"),
    (SMOOTH + "--formula 'F bowl' --out {tmp}/o.csv --certificate {tmp}/in.csv",
     "--certificate {tmp}/in.csv would overwrite the input TRAJ {tmp}/in.csv"),
    (SMOOTH + "--formula 'F bowl' --workspace {tmp}/ws.json --out {tmp}/ws.json",
     "--out {tmp}/ws.json would overwrite the input --workspace {tmp}/ws.json"),
    (SMOOTH + "--formula @{tmp}/f.json --out {tmp}/f.json",
     "--out {tmp}/f.json would overwrite the input --formula {tmp}/f.json"),
    (SMOOTH + "--formula 'F bowl' --out {tmp}/o.csv --certificate {tmp}/o.csv",
     "--out and --certificate both name {tmp}/o.csv"),
    ("plan 'F bowl' --start 0.1,0.1 --workspace {tmp}/ws.json --out {tmp}/ws.json",
     "--out {tmp}/ws.json would overwrite the input --workspace {tmp}/ws.json"),
    ("plan @{tmp}/f.json --start 0.1,0.1 --out {tmp}/f.json",
     "--out {tmp}/f.json would overwrite the input FORMULA {tmp}/f.json"),
    ("plan 'F bowl' --start 0.1,0.1 --out {tmp}/in.csv --plot {tmp}/link.csv",
     "--plot {tmp}/link.csv: cannot write (unsupported format '.csv'"),
    ("generate --formula 'F bowl' --workspace {tmp}/ws.yaml --out {tmp}/g.csv "
     "--certificate {tmp}/ws.yaml",
     "--certificate {tmp}/ws.yaml would overwrite the input --workspace {tmp}/ws.yaml"),
    ("generate --formula 'F bowl' --model {tmp}/run --out {tmp}/g.csv "
     "--certificate {tmp}/run/test.json",
     "--certificate {tmp}/run/test.json would overwrite the input --model {tmp}/run"),
    ("generate --formula 'F bowl' --out {tmp}/in.csv --certificate {tmp}/link.csv",
     "--out and --certificate both name {tmp}/link.csv (as {tmp}/in.csv)"),
    ("train gan --config {tmp}/run/test.json --out {tmp}/run",
     "--out (test.json) {tmp}/run/test.json would overwrite the input --config"),
]


@pytest.mark.parametrize("argv, words", CLASHES)
def test_an_output_that_is_an_input_exits_2_and_leaves_it(d, capsys, argv, words):
    import shlex

    before = {p: p.read_bytes() for p in Path(d["tmp"]).rglob("*") if p.is_file()}
    assert main(shlex.split(argv.format(**d))) == 2
    assert capsys.readouterr().err.startswith("ltlkit: error: " + words.format(**d))
    after = {p: p.read_bytes() for p in Path(d["tmp"]).rglob("*") if p.is_file()}
    assert after == before  # nothing written, nothing destroyed
    assert Path(d["tmp"], "link.csv").is_symlink()


def test_a_data_build_file_that_is_a_folder_is_refused_before_the_build(tmp_path, capsys):
    (tmp_path / "d" / "samples.csv").mkdir(parents=True)
    argv = ["data", "build", "--n", "5", "--no-speech", "--out", str(tmp_path / "d")]
    assert main(argv) == 2
    assert f"--out (samples.csv) {tmp_path}/d/samples.csv: cannot write (it is a folder" \
        in capsys.readouterr().err


def test_a_fine_smooth_still_writes(d, capsys):
    out = Path(d["tmp"], "o.csv")
    assert main(["smooth", f"{d['tmp']}/link.csv", "--vmax", "1", "--amax", "5",
                 "--out", str(out)]) == 0
    assert Trajectory.load(out).T == 8 and _leftovers(Path(d["tmp"]), "o.csv") == sorted(
        ["in.csv", "link.csv", "hard.csv", "ws.json", "ws.yaml", "f.json", "run"])


# -- 4. atomic writes -----------------------------------------------------------------------

def test_atomic_write_replaces_and_leaves_nothing_behind(tmp_path):
    path = tmp_path / "a.txt"
    assert _io.atomic_write(path, "one") == path
    _io.atomic_write(path, b"two")
    assert path.read_text() == "two" and os.listdir(tmp_path) == ["a.txt"]


def test_new_files_respect_the_umask_and_replaced_files_keep_their_mode(tmp_path):
    old = os.umask(0o027)
    try:
        _io.atomic_write(tmp_path / "new.txt", "x")
    finally:
        os.umask(old)
    assert stat.S_IMODE((tmp_path / "new.txt").stat().st_mode) == 0o640  # not mkstemp's 0o600
    (tmp_path / "kept.txt").write_text("x")
    (tmp_path / "kept.txt").chmod(0o604)
    _io.atomic_write(tmp_path / "kept.txt", "y")
    assert stat.S_IMODE((tmp_path / "kept.txt").stat().st_mode) == 0o604


def test_a_writer_failing_half_way_keeps_the_old_file(tmp_path):
    path = tmp_path / "t.csv"
    path.write_text("good\n")
    with pytest.raises(RuntimeError, match="disk on fire"), _io.atomic_path(path) as tmp:
        tmp.write_text("half a fi")
        raise RuntimeError("disk on fire")
    assert path.read_text() == "good\n" and os.listdir(tmp_path) == ["t.csv"]


@pytest.mark.parametrize("save", [
    lambda p: Trajectory(np.zeros((5, 2))).save(p.with_suffix(".csv")),
    lambda p: Trajectory(np.zeros((5, 2))).save(p.with_suffix(".npz")),
    lambda p: Trajectory(np.zeros((5, 2))).save(p.with_suffix(".json")),
    lambda p: Trace.from_sets([["a"], []]).save(p.with_suffix(".csv")),
    lambda p: Workspace.kitchen().save(p.with_suffix(".yaml")),
])
def test_savers_keep_the_old_file_when_the_rename_fails(tmp_path, monkeypatch, save):
    save(tmp_path / "f")
    (name,) = os.listdir(tmp_path)
    before = (tmp_path / name).read_bytes()

    def refuse(src, dst):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(os, "replace", refuse)
    with pytest.raises((TrajectoryError, TraceError, WorkspaceError),
                       match=f"{name}: cannot write \\(No space left on device\\)"):
        save(tmp_path / "f")
    assert (tmp_path / name).read_bytes() == before and os.listdir(tmp_path) == [name]


def test_a_figure_that_fails_keeps_the_old_plot(tmp_path, monkeypatch):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from ltlkit.cli._common import save_figure

    path = tmp_path / "p.png"
    save_figure(plt.figure(), path)
    before = path.read_bytes()
    def refuse(src, dst):
        raise OSError(5, "Input/output error")

    monkeypatch.setattr(os, "replace", refuse)
    with pytest.raises(DataError, match=r"p\.png: cannot write \(Input/output error\)"):
        save_figure(plt.figure(), path)
    assert path.read_bytes() == before and os.listdir(tmp_path) == ["p.png"]


def test_symlinks_stay_and_their_target_is_replaced(tmp_path):
    (tmp_path / "real.txt").write_text("old")
    os.symlink("real.txt", tmp_path / "link.txt")
    _io.atomic_write(tmp_path / "link.txt", "new")
    assert (tmp_path / "link.txt").is_symlink() and (tmp_path / "real.txt").read_text() == "new"


@pytest.mark.parametrize("writer", [np.savez, np.save])
def test_numpy_writers_that_append_a_suffix(tmp_path, writer):
    with _io.atomic_path(tmp_path / "data.bin") as tmp:
        writer(tmp, np.arange(3))  # writes tmp + ".npz" / ".npy": that file is the one kept
    loaded = np.load(tmp_path / "data.bin", allow_pickle=False)
    arr = loaded if isinstance(loaded, np.ndarray) else loaded["arr_0"]
    assert arr.tolist() == [0, 1, 2]
    assert os.listdir(tmp_path) == ["data.bin"]


_CHILD = """
import sys
import numpy as np
from ltlkit.trajectory import Trajectory
Trajectory(np.full((int(sys.argv[2]), 2), 0.5), dt=0.1).save(sys.argv[1])
"""


def test_a_save_killed_mid_write_leaves_the_old_file_or_the_new_one(tmp_path):
    path = tmp_path / "t.npz"
    _traj(path, n=10)
    old = path.stat()
    n = 3_000_000  # ~70 MB of arrays: the kill lands while it is written
    child = subprocess.Popen([sys.executable, "-c", _CHILD, str(path), str(n)])
    killed = False
    deadline = time.monotonic() + 120
    while child.poll() is None and time.monotonic() < deadline:
        now = path.stat()
        if len(os.listdir(tmp_path)) > 1 or (now.st_size, now.st_mtime_ns) != (
                old.st_size, old.st_mtime_ns):  # writing has begun
            time.sleep(0.005)
            child.send_signal(signal.SIGKILL)
            killed = True
            break
        time.sleep(0.0005)
    child.wait()
    assert killed, f"the child ended (status {child.returncode}) before it could be killed"
    points = Trajectory.load(path).points  # a truncated or half-replaced file fails here
    assert points.shape in ((10, 2), (n, 2))
    assert all(name.startswith(".t.npz.") for name in _leftovers(tmp_path, "t.npz"))


# -- 6. CSV cells over the csv module's limit -----------------------------------------------

HUGE_CSV = [  # (file name, text, the error after the file name)
    ("t.csv", "x,y\n0.1," + "1" * BIG + "\n",
     "line 2, column 2: field longer than 131,072 characters"),
    ("t.csv", "x,y\n0.1,0.1\n0.2,\"0.2\n" + "0.3,0.3\n" * (BIG // 8),
     "line 3, column 2: field longer than 131,072 characters (a quote opened here is never "
     "closed?)"),
    ("t.csv", '"' + "x" * BIG + '",y\n0.1,0.1\n', "line 1, column 1: field longer"),
    ("trace.csv", "a,b\n1,0\n0," + "0" * BIG + "\n", "line 3, column 2: field longer"),
]


@pytest.mark.parametrize("name, text, words", HUGE_CSV)
def test_check_names_file_line_and_column_of_a_huge_cell(tmp_path, capsys, name, text, words):
    path = tmp_path / name
    path.write_text(text)
    assert main(["check", "F a", str(path)]) == 2
    assert capsys.readouterr().err.startswith(f"ltlkit: error: {path}: {words}")


def test_readers_raise_their_error_class(tmp_path):
    (tmp_path / "t.csv").write_text("x,y\n0," + "0" * BIG + "\n")
    with pytest.raises(TrajectoryError, match=r"t.csv: line 2, column 2: field longer"):
        Trajectory.load(tmp_path / "t.csv")
    (tmp_path / "s.csv").write_text("a\n" + "1" * BIG + "\n")
    with pytest.raises(TraceError, match=r"s.csv: line 2, column 1: field longer"):
        Trace.load(tmp_path / "s.csv")


def test_pairs_and_smooth_name_the_huge_cell(tmp_path, capsys):
    pairs = tmp_path / "p.csv"
    pairs.write_text('formula,trace\nF a,[["a"]]\nF a,"' + "[" * BIG + '"\n')
    assert main(["check", "--pairs", str(pairs)]) == 2
    assert f"ltlkit: error: {pairs}: line 3, column 2: field longer" in capsys.readouterr().err
    traj = tmp_path / "t.csv"
    traj.write_text("x,y\n" + "1" * BIG + ",0\n")
    assert main(["smooth", str(traj), "--vmax", "1", "--amax", "1",
                 "--out", str(tmp_path / "o.csv")]) == 2
    assert f"ltlkit: error: {traj}: line 2, column 1: field longer" in capsys.readouterr().err


def test_a_deeply_nested_inline_trace_is_bad_input(tmp_path, capsys):
    pairs = tmp_path / "p.csv"
    pairs.write_text("formula,trace\nF a," + "[" * 100_000 + "\n")  # under the cell limit
    assert main(["check", "--pairs", str(pairs)]) == 2  # was a RecursionError traceback
    assert "row 1, column 'trace': not valid JSON (invalid JSON: nested too deeply)" \
        in capsys.readouterr().err


def test_pairs_csv_reads_as_before(tmp_path, capsys):
    pairs = tmp_path / "p.csv"
    pairs.write_bytes(b'formula,trace\r\n"F a",[["a"]]\r\n\r\nG a,[[]]\r')
    assert main(["check", "--pairs", str(pairs)]) == 1  # CRLF, a blank line, a lone CR
    lines = capsys.readouterr().out.splitlines()
    assert [line.split(" (")[0] for line in lines] == ["1: satisfied", "2: violated",
                                                      "2 pairs: 1 satisfied, 1 violated, 0 "
                                                      "inconclusive"]


# -- 8. hostile workspace and JSON files ----------------------------------------------------

BOMB = "\n".join(["a: &a [lol, lol, lol, lol, lol, lol, lol, lol, lol]"]
                 + [f"{c}: &{c} [{', '.join(['*' + p] * 9)}]"
                    for p, c in zip("abcdefgh", "bcdefghi", strict=True)]
                 + ["regions:", "  - {name: *i, kind: box, lo: [0, 0], hi: [1, 1]}"])
REGION = "{name: a, kind: box, lo: [0, 0], hi: [0.5, 0.5]}"
HOSTILE = [  # (file name, text, words of the error)
    ("bomb.yaml", BOMB, "invalid YAML at line 1, column 4: aliases (*name) are not allowed"),
    ("alias.yaml", f"regions:\n  - &r {REGION}\n  - *r\n", "aliases (*name) are not allowed"),
    ("merge.yaml", "base: &b {kind: box}\nregions:\n  - {<<: *b, name: a}\n", "aliases"),
    ("dup.yaml", "regions:\n  - {name: a, name: b, kind: box, lo: [0, 0], hi: [1, 1]}\n",
     "invalid YAML at line 2, column 15: key 'name' given twice in one mapping"),
    ("dup.yaml", f"name: one\nname: two\nregions: [{REGION}]\n", "key 'name' given twice"),
    ("dup.json", '{"regions": [{"name": "a", "name": "b", "kind": "box", "lo": [0, 0], '
     '"hi": [1, 1]}]}', "invalid JSON: key 'name' given twice in one object"),
    ("deep.json", "[" * 100_000, "invalid JSON"),
    ("long.yaml", f"regions: [{{name: {'a' * 500}, kind: box, lo: [0, 0], hi: [1, 1]}}]",
     "field 'name': longer than 128 characters ('aaaa"),
    ("list.yaml", "regions: [{name: [[1, 2], [3, 4]], kind: box, lo: [0, 0], hi: [1, 1]}]",
     "field 'name': must be a string, got [[1, 2], [3, 4]]"),
    ("int.yaml", f"regions: [{{name: a, kind: box, lo: [0, 1{'0' * 400}], hi: [1, 1]}}]",
     "lo must be finite, got [0, 1000"),
    ("keys.yaml", f"1: x\nzz: y\nregions: [{REGION}]\n", "unknown field 1"),  # mixed types
    ("big.yaml", "# " + "x" * (5 << 20) + f"\nregions: [{REGION}]\n", "file too large"),
]


@pytest.mark.parametrize("name, text, words", HOSTILE)
def test_hostile_workspace_files_fail_fast_with_short_messages(tmp_path, name, text, words):
    path = tmp_path / name
    path.write_text(text)
    t0 = time.perf_counter()
    with pytest.raises(WorkspaceError) as info:
        Workspace.load(path)
    assert time.perf_counter() - t0 < 5  # the bomb used to hang
    message = str(info.value)
    assert message.startswith(f"{path}: ") and words in message, message
    assert len(message) < 600  # never the expanded or unbounded value


def test_an_anchor_without_alias_and_the_kitchen_still_load(tmp_path):
    path = tmp_path / "ws.yaml"
    path.write_text(f"regions:\n  - &r {REGION}\n")
    assert Workspace.load(path).regions[0].name == "a"
    assert Workspace.kitchen().regions


def test_trajectory_and_trace_json_refuse_repeated_keys(tmp_path):
    (tmp_path / "t.json").write_text('{"points": [[0, 0]], "points": [[1, 1]]}')
    with pytest.raises(TrajectoryError, match="key 'points' given twice"):
        Trajectory.load(tmp_path / "t.json")
    (tmp_path / "s.json").write_text('{"trace": [["a"]], "trace": []}')
    with pytest.raises(TraceError, match="key 'trace' given twice"):
        Trace.load(tmp_path / "s.json")


def test_short_reprs_are_bounded():
    bomb: list = ["lol"] * 9
    for _ in range(9):
        bomb = [bomb] * 9  # 9**10 leaves, shared: repr() would not finish
    assert len(_io.short(bomb)) < 200 and len(_io.short("x" * 10**6)) < 100
