"""Output paths are checked before any work (ltlkit/cli/_common.py: check_outputs).

Each command is given an input that would fail *later* (a missing workspace, model, config or
input trajectory): exit 2 with an error about the output path shows the path was checked first.
"""
from __future__ import annotations

import os
import shutil
import subprocess
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import pytest

from ltlkit.cli import main
from ltlkit.cli._common import TRAJECTORY_SUFFIXES, Output, check_outputs
from ltlkit.errors import ConfigError


@pytest.fixture
def where(tmp_path: Path) -> dict[str, str]:
    """Paths for the table: a folder, a plain file, and names inside or beside them."""
    (tmp_path / "folder").mkdir()
    (tmp_path / "file.txt").write_text("not a folder")
    return {"tmp": str(tmp_path), "folder": str(tmp_path / "folder"),
            "file": str(tmp_path / "file.txt"), "missing": str(tmp_path / "nope" / "x")}


# (argv with {placeholders}, words of the error with {placeholders})
PLAN = "plan 'F bowl' --start 0.1,0.1 --workspace {tmp}/gone.yaml "  # the workspace: later
SMOOTH = "smooth {tmp}/gone.csv --vmax 1 --amax 1 --formula 'F bowl' "  # the input: later
GENERATE = "generate --formula 'F bowl' --model {tmp}/no-run "  # the model: later

# (argv with {placeholders}, words of the error with {placeholders})
COMMANDS = [
    (PLAN + "--out {missing}.csv",
     "--out {missing}.csv: cannot write (folder '{tmp}/nope' does not exist)"),
    (PLAN + "--out {folder}", "--out {folder}: cannot write (it is a folder; give a file name)"),
    (PLAN + "--out {file}/t.csv", "--out {file}/t.csv: cannot write ('{file}' is not a folder)"),
    (PLAN + "--out {tmp}/t.txt",
     "--out {tmp}/t.txt: cannot write (unsupported format '.txt'; use .csv, .npz, .json)"),
    (PLAN + "--out {tmp}/t.csv --plot {missing}.png", "--plot {missing}.png: cannot write (folder"),
    (PLAN + "--plot {tmp}/p.csv", "--plot {tmp}/p.csv: cannot write (unsupported format '.csv'"),
    (PLAN + "--out {tmp}/t.json --plot {tmp}/p",
     "--plot {tmp}/p: cannot write (unsupported format (no suffix)"),
    ("smooth {tmp}/gone.csv --vmax 1 --amax 1 --out {missing}.csv",
     "--out {missing}.csv: cannot write (folder"),
    (SMOOTH + "--out {tmp}/o.csv --certificate {folder}",
     "--certificate {folder}: cannot write (it is a folder"),
    (SMOOTH + "--out {tmp}/o.csv --certificate {tmp}/o.csv",
     "--out and --certificate both name {tmp}/o.csv"),
    (GENERATE + "--out {missing}.csv", "--out {missing}.csv: cannot write (folder"),
    (GENERATE + "--out {tmp}/g.csv --plot {folder}",
     "--plot {folder}: cannot write (it is a folder"),
    (GENERATE + "--out {tmp}/g.csv --certificate {missing}.json",
     "--certificate {missing}.json: cannot write (folder"),
    (GENERATE + "--out {tmp}/g.csv --plot {tmp}/g.png --certificate {tmp}/./g.png",
     "--plot and --certificate both name {tmp}/./g.png"),
    ("data build --n 5 --no-speech --out {file}",
     "--out {file}: cannot write (it exists and is not a folder)"),
    ("data build --n 5 --no-speech --out {tmp}/d --plan-cache {file}/cache",
     "--plan-cache {file}/cache: cannot write ('{file}' is not a folder)"),
    ("train gan --config {tmp}/gone.yaml --out {file}/run",
     "--out {file}/run: cannot write ('{file}' is not a folder)"),
    ("demo --no-train --out {file}", "--out {file}: cannot write (it exists and is not a"),
]


@pytest.mark.parametrize("argv, words", COMMANDS)
def test_unwritable_outputs_exit_2_before_any_work(where, capsys, argv, words):
    import shlex

    assert main(shlex.split(argv.format(**where))) == 2
    err = capsys.readouterr().err
    assert err.startswith("ltlkit: error: " + words.format(**where)), err
    assert sorted(os.listdir(where["tmp"])) == ["file.txt", "folder"]  # nothing was created


@contextmanager
def unwritable(path: Path) -> Iterator[Path]:
    """``path`` (a file or folder) made unwritable for this process, root included.

    Mode bits bind ordinary users; root ignores them, so for root the immutable flag
    (``chattr +i``, which binds root too) is set as well, and cleared afterwards. Skips only
    where neither works (root on a file system without the flag, or without ``chattr``).
    """
    mode = path.stat().st_mode & 0o777
    path.chmod(0o555 if path.is_dir() else 0o444)
    chattr = shutil.which("chattr")
    flagged = False
    try:
        if os.access(path, os.W_OK) and chattr:  # root: mode bits do not stop it
            flagged = subprocess.run([chattr, "+i", str(path)],
                                     capture_output=True).returncode == 0
        if os.access(path, os.W_OK):
            pytest.skip(f"cannot make {path} unwritable for uid {os.geteuid()} (mode bits do "
                        "not bind root and chattr +i is unavailable here)")
        yield path
    finally:
        if flagged:
            subprocess.run([chattr, "-i", str(path)], check=True)
        path.chmod(mode)


@pytest.mark.parametrize("target, words", [
    ("{folder}/t.csv", "folder '{folder}' is not writable"),
    ("{folder}", "the folder is not writable"),
    ("{folder}/new/run", "cannot create it: folder '{folder}' is not writable"),
])
def test_read_only_folders(where, target, words):
    with unwritable(Path(where["folder"])) as folder:
        with pytest.raises(OSError):  # the check reports what writing would meet
            (folder / "probe.csv").write_text("x")
        with pytest.raises(ConfigError, match=words.format(**where)):
            check_outputs(Output("--out", target.format(**where), TRAJECTORY_SUFFIXES,
                                 folder=not target.endswith(".csv")))
    assert os.listdir(where["folder"]) == []


def test_read_only_existing_file(where):
    path = Path(where["folder"]) / "old.csv"
    path.write_text("x,y\n0,0\n")
    with unwritable(path):
        with pytest.raises(OSError):
            path.write_text("x,y\n1,1\n")
        with pytest.raises(ConfigError, match="the file is read-only"):
            check_outputs(Output("--out", path, TRAJECTORY_SUFFIXES))
    assert path.read_text() == "x,y\n0,0\n"


@pytest.mark.parametrize("outputs", [
    [Output("--out", "{folder}/t.csv", TRAJECTORY_SUFFIXES)],
    [Output("--out", "{folder}/T.NPZ", TRAJECTORY_SUFFIXES)],  # suffixes ignore case
    [Output("--out", "{file}")],                                # overwrite an existing file
    [Output("--out", "{tmp}/a/b/c", folder=True)],              # creatable folder
    [Output("--out", "{folder}", folder=True), Output("--plot", None)],  # None: not asked
    [Output("--out", "t.csv", TRAJECTORY_SUFFIXES)],            # relative: the current folder
])
def test_writable_outputs_pass_and_create_nothing(where, outputs, monkeypatch):
    monkeypatch.chdir(where["tmp"])
    check_outputs(*[Output(o.option, None if o.path is None else str(o.path).format(**where),
                           o.suffixes, o.folder) for o in outputs])
    assert sorted(os.listdir(where["tmp"])) == ["file.txt", "folder"]
    assert os.listdir(where["folder"]) == []


def test_plan_writes_both_outputs_when_they_are_fine(where, capsys):
    out, plot = Path(where["tmp"]) / "t.csv", Path(where["tmp"]) / "t.png"
    assert main(["plan", "F bowl", "--start", "0.1,0.1", "--out", str(out),
                 "--plot", str(plot)]) == 0
    assert out.stat().st_size > 0 and plot.stat().st_size > 0
    assert f"wrote {out}" in capsys.readouterr().out
