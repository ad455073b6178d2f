"""NatSGLD loader: the real files in ../shared/natsgld, and validation on malformed temp files."""
from __future__ import annotations

import json
import pickle
import shutil
from pathlib import Path

import pytest

from ltlkit.cli import main
from ltlkit.errors import DataError
from ltlkit.neural.data.natsgld import align, is_instruction, load_events, load_natsgld

HEADER = "ID,DBSN,PID,SID,AnnotationID,ST,ET,Speech"
ANN = "0f3f3bbac43c47e7b4faef2e9f3c567f"


@pytest.fixture(scope="module")
def natsgld(shared_dir):
    root = shared_dir / "natsgld"
    if not (root / "natsgld_metadata_v1.1.csv").is_file():
        pytest.skip(f"NatSGLD sample data not found under {root}")
    return root


def test_metadata_report_on_real_data(natsgld):
    samples, report = load_natsgld(natsgld)
    assert report.rows_read == 1204
    assert report.aligned == len(samples) == 153
    assert report.participants == {"40": 39, "49": 114}
    assert report.by_reason() == {"no events file": 1044, "no task in window": 6,
                                  "missing speech": 1}
    assert report.alignment == {"inside": 147, "boundary": 5, "next": 1}
    first = samples[0]
    assert first.instruction == "turn on the burner under the water"
    assert first.task == "PotTurnOnGas" and first.source == "natsgld"
    assert first.trajectory is None and first.gesture is None and first.speech is None
    assert str(first.formula) == "F(pot & F knob_right) & G !knob_left"


def test_events_alignment_matches_the_readme_table(natsgld):
    # README: p40 96 inside / 2 boundary / 1 next / 0 none; p49 139 / 5 / 0 / 7
    samples, report = load_natsgld(natsgld, utterances="events")
    assert report.rows_read == 250 and report.aligned == 243
    assert report.alignment == {"inside": 235, "boundary": 7, "next": 1}
    assert report.by_reason() == {"no task in window": 7}
    assert all(r.file == "events/p49.dat" for r in report.rejected)
    lid = [s for s in samples if s.instruction == "Baxster, pick up the lid"]
    assert lid[0].task == "LidOnWater"  # overlapping segments: the earlier one wins a tie


def test_string_categories_and_counts(natsgld):
    ev = load_events(natsgld / "events" / "p40.dat")
    assert ev.counts[3] == 99 and ev.counts[9] == 28 and ev.counts[2] == 36
    assert len(ev.scenes) == 28 and ev.scenes[2][2] == "PotTurnOnGas"  # "Pot Turn OnGas"


def test_indented_json_loads_the_same(natsgld, tmp_path):
    (tmp_path / "events").mkdir()
    shutil.copy(natsgld / "natsgld_metadata_v1.1.csv", tmp_path)
    doc = json.loads((natsgld / "events" / "p40.dat").read_text())
    (tmp_path / "events" / "p40.dat").write_text(json.dumps(doc, indent=2, sort_keys=True))
    samples, report = load_natsgld(tmp_path)
    assert report.participants == {"40": 39}
    ref, _ = load_natsgld(natsgld)
    assert [(s.instruction, s.task) for s in samples] == [
        (s.instruction, s.task) for s in ref if s.participant == "40"]


def _events(**extra):
    data = {"a" * 32: [9, 1000, 5000, "PickUpOnion"], "b" * 32: ["3", 2000, 3000.5, "grab it"]}
    data.update(extra)
    return {"header": {"labels": {}}, "data": data}


def _root(tmp_path, rows, events=None):
    (tmp_path / "events").mkdir(exist_ok=True)
    (tmp_path / "natsgld_metadata_v1.1.csv").write_text("\r\n".join([HEADER, *rows]))
    text = events if isinstance(events, str) else json.dumps(events or _events())
    (tmp_path / "events" / "p40.dat").write_text(text)
    return tmp_path


@pytest.mark.parametrize("row, reason, detail", [
    (f"1,1,40,0,{ANN},2000,abc,grab it", "malformed row", "field ET"),
    (f"1,1,40,0,{ANN},3000,2000,grab it", "malformed row", "ends (2000) before it starts"),
    ("1,1,40,0,xyz,2000,3000,grab it", "malformed row", "field AnnotationID"),
    (f"1,1,40,0,{ANN},2000,3000", "malformed row", "wrong number of fields"),
    (f"1,1,40,0,{ANN},2000,3000,", "missing speech", "empty"),
    (f"1,1,40,0,{ANN},2000,3000,???", "missing speech", "empty"),
    (f"1,1,41,0,{ANN},2000,3000,grab it", "no events file", "p41.dat"),
    (f"1,1,40,0,{ANN},20000,21000,grab it", "no task in window", "10 s"),
])
def test_malformed_rows_are_rejected_with_reason(tmp_path, row, reason, detail):
    good = f"2,2,40,1,{ANN},2000,3000,pick up the onion"
    samples, report = load_natsgld(_root(tmp_path, [row, good]))
    assert [s.instruction for s in samples] == ["pick up the onion"]
    assert report.rows_read == 2 and len(report.rejected) == 1
    rej = report.rejected[0]
    assert rej.reason == reason and detail in rej.detail and rej.row in ("1", "line2")
    with pytest.raises(DataError, match=f"natsgld_metadata_v1.1.csv: row .*{reason}"):
        load_natsgld(tmp_path, strict=True)


def test_next_task_within_window(tmp_path):
    row = f"1,1,40,0,{ANN},100,900,pick up the onion"
    samples, report = load_natsgld(_root(tmp_path, [row]))
    assert samples[0].task == "PickUpOnion" and report.alignment["next"] == 1


@pytest.mark.parametrize("events, message", [
    ("{not json", "not valid JSON"),
    ({"header": {}}, "'data' object"),
    (_events(**{"c" * 32: [3, 1, 2]}), r"event c{32}: expected \[category"),
    (_events(**{"c" * 32: [3, "soon", 2, "x"]}), "field start_ms"),
    (_events(**{"c" * 32: ["speech", 1, 2, "x"]}), "field category"),
    (_events(**{"c" * 32: [3, 5, 2, "x"]}), "field end_ms"),
    (_events(**{"c" * 32: [9, 1, 2, "MakeCoffee"]}), "unknown NatSGLD task label"),
])
def test_malformed_event_files_raise_naming_the_file(tmp_path, events, message):
    root = _root(tmp_path, [f"1,1,40,0,{ANN},2000,3000,grab it"], events)
    with pytest.raises(DataError, match=message) as info:
        load_natsgld(root)
    assert "p40.dat" in str(info.value)


def test_bad_header_and_missing_files(tmp_path):
    root = _root(tmp_path, [])
    (root / "natsgld_metadata_v1.1.csv").write_text("ID,PID,Speech\r\n1,40,hi")
    with pytest.raises(DataError, match="header must be"):
        load_natsgld(root)
    with pytest.raises(DataError, match="not a directory"):
        load_natsgld(tmp_path / "nowhere")
    (root / "natsgld_metadata_v1.1.csv").unlink()
    with pytest.raises(DataError, match="metadata CSV not found"):
        load_natsgld(root)
    with pytest.raises(DataError, match="utterances must be"):
        load_natsgld(root, utterances="video")


SCENES = ((0.0, 10.0, "PickUpOnion"), (8.0, 20.0, "PickUpCarrot"), (30.0, 40.0, "CuttingOnion"))


@pytest.mark.parametrize("start, end, expected", [
    (1, 2, ("PickUpOnion", "inside")),
    (8.5, 9.5, ("PickUpOnion", "inside")),  # inside both: tie -> earlier segment
    (9, 15, ("PickUpCarrot", "inside")),  # inside the second, more overlap
    (18, 25, ("PickUpCarrot", "boundary")),
    (21, 25, ("CuttingOnion", "next")),
    (21, 25.0, ("CuttingOnion", "next")),
    (41, 42, None),
])
def test_align_by_hand(start, end, expected):
    assert align(SCENES, start, end, window_ms=10) == expected


@pytest.mark.parametrize("text, ok", [
    ("ok", False), ("there you go", False), ("ok yeah alright", False), ("turn around", False),
    ("Baxster turn around", True), ("pick up the onion", True), ("uh, chop it", True),
])
def test_is_instruction(text, ok):
    assert is_instruction(text) is ok


def test_cli_report(natsgld, capsys):
    from ltlkit.cli import main

    assert main(["data", "natsgld", str(natsgld), "--no-intent", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["report"]["aligned"] == 153
    assert out["report"]["rejected_by_reason"]["no events file"] == 1044
    assert main(["data", "natsgld", str(natsgld), "--no-intent", "--utterances", "events"]) == 0
    assert "250 rows read, 243 aligned, 7 rejected" in capsys.readouterr().out
    assert main(["data", "natsgld", str(natsgld / "missing"), "--no-intent"]) == 2
    assert "not a directory" in capsys.readouterr().err


def test_feature_npz_gestures_are_attached(tmp_path):
    import numpy as np

    root = _root(tmp_path, [f"1,1,40,0,{ANN},2000,3000,pick up the onion",
                            f"2,2,40,1,{ANN},2100,3100,grab it"])
    gestures = np.zeros((4, 7, 36), np.float32)  # (N, F, 18*2), zero-padded to F = 7
    np.savez(root / "natsgld_LTL_v1.0_sample.npz", PID=np.array([40, 40, 40, 40]),
             SID=np.array([0, 1, 2, 3]), Gestures=gestures, Gestures_len=np.array([5, 4, 0, 9]),
             LTL=np.array(["F x"] * 4))
    (root / "p40_keypoints.json.zip").write_bytes(b"PK")
    samples, report = load_natsgld(root)
    assert samples[0].gesture.shape == (5, 18, 3) and (samples[0].gesture[..., 2] == 1).all()
    assert samples[1].gesture.shape == (4, 18, 3)
    assert any("row 2: gesture skipped (natsgld_LTL_v1.0_sample.npz row 2: Gestures_len 0"
               in w for w in report.warnings)
    assert any("row 3: gesture skipped" in w and "within 1..7" in w for w in report.warnings)
    assert any("keypoint archive present, not read" in w for w in report.warnings)


class _TouchOnUnpickle:
    """Unpickling this creates the file ``path``: the stand-in for a payload's shell command."""

    def __init__(self, path):
        self.path = path

    def __reduce__(self):
        return (Path.touch, (Path(self.path),))


def _pickled_table(path, marker):  # the loader scripts' layout: data (N, 9) of Python objects
    import numpy as np

    data = np.empty((1, 9), dtype=object)
    data[0] = [1, 40, 0, "hi", _TouchOnUnpickle(marker), 5, "F x", "pick", "onion"]
    np.savez(path, data=data, fields=np.array(["DBSN", "PID", "SID", "Speech", "Gestures",
                                               "Gestures_len", "LTL", "GTA", "GTO"]))


def _plain_pickle(path, marker):  # not an archive at all, just a pickle
    path.write_bytes(pickle.dumps({"data": _TouchOnUnpickle(marker)}))


def _object_column(path, marker):  # the safe layout, but one column holds objects
    import numpy as np

    np.savez(path, PID=np.array([40]), SID=np.array([0]),
             Gestures=np.array([_TouchOnUnpickle(marker)], dtype=object))


@pytest.mark.parametrize("make, words", [
    (_pickled_table, "array 'data' holds Python objects"),
    (_plain_pickle, "the file is a pickle"),
    (_object_column, "array 'Gestures' holds Python objects"),
])
def test_feature_files_are_never_unpickled(tmp_path, make, words):
    import numpy as np

    root = _root(tmp_path, [f"1,1,40,0,{ANN},2000,3000,pick up the onion"])
    marker = tmp_path / "MARKER"
    path = root / "natsgld_LTL_v1.0_sample.npz"
    make(path, marker)
    with pytest.raises(DataError, match=f"natsgld_LTL_v1.0_sample.npz: {words}.*unpickling"):
        load_natsgld(root)
    assert main(["data", "natsgld", str(root), "--no-intent"]) == 2
    assert not marker.exists()  # nothing was unpickled
    if make is not _plain_pickle:  # the payload is live: numpy's unsafe mode would run it
        with np.load(path, allow_pickle=True) as doc:
            doc["data" if make is _pickled_table else "Gestures"]
        assert marker.exists()


@pytest.mark.parametrize("content, words", [
    (b"PK\x03\x04 not really a zip", "cannot read NatSGLD feature file"),
    (b"", "cannot read NatSGLD feature file"),
])
def test_unreadable_feature_files_raise_naming_the_file(tmp_path, content, words):
    root = _root(tmp_path, [f"1,1,40,0,{ANN},2000,3000,pick up the onion"])
    (root / "x_LTL.npz").write_bytes(content)
    with pytest.raises(DataError, match=f"x_LTL.npz: {words}"):
        load_natsgld(root)


def test_feature_files_lacking_arrays_or_of_mismatched_length(tmp_path):
    import numpy as np

    root = _root(tmp_path, [f"1,1,40,0,{ANN},2000,3000,pick up the onion"])
    path = root / "x_LTL.npz"
    np.savez(path, PID=np.array([40]), fields=np.array(["PID"]))
    with pytest.raises(DataError, match=r"x_LTL.npz: .*lacks the array.* SID, Gestures"):
        load_natsgld(root)
    np.savez(path, PID=np.array([40, 41]), SID=np.array([0]), Gestures=np.zeros((1, 3, 18, 2)))
    with pytest.raises(DataError, match=r"x_LTL.npz: .*same N.*PID \(2,\)"):
        load_natsgld(root)
    np.save(root / "y_LTL.npy", np.zeros(3))
    (root / "y_LTL.npy").rename(path)
    with pytest.raises(DataError, match=r"x_LTL.npz: expected an .npz archive"):
        load_natsgld(root)
