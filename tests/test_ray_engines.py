"""The Ray engines of ``ltlkit data build`` and ``ltlkit generate --batch`` on a real local Ray
cluster (two CPUs): the same output as the local engine for the same seed."""
from __future__ import annotations

import json

import numpy as np

from ltlkit._generate_batch import GenerateOptions, generate_many
from ltlkit.cli import main
from ltlkit.neural.bundle import ModelBundle


def _build(out, engine, plans):
    argv = ["data", "build", "--n", "10", "--seed", "3", "--out", str(out), "--no-speech",
            "--plot-samples", "0", "--plan-cache", str(plans), "--engine", engine]
    assert main(argv) == 0


def test_data_build_on_ray_writes_the_local_files(ray_cluster, tmp_path, capsys):
    # separate plan caches: the Ray build plans every episode itself
    _build(tmp_path / "local", "local", tmp_path / "p1")
    _build(tmp_path / "ray", "ray", tmp_path / "p2")
    assert "verified by the Monitor: 10/10" in capsys.readouterr().out
    for name in ("samples.csv", "layouts.json", "scaler.json"):
        assert (tmp_path / "ray" / name).read_bytes() == (tmp_path / "local" / name).read_bytes()
    local = np.load(tmp_path / "local" / "arrays.npz", allow_pickle=False)
    remote = np.load(tmp_path / "ray" / "arrays.npz", allow_pickle=False)
    assert sorted(local.files) == sorted(remote.files)
    for key in local.files:
        np.testing.assert_array_equal(remote[key], local[key], err_msg=key)
    summary = [json.loads((tmp_path / e / "summary.json").read_text()) for e in ("local", "ray")]
    assert summary[0]["stats"]["plans"] == summary[1]["stats"]["plans"] == 10  # sent back


def test_generate_batch_on_ray_gives_the_local_rows(ray_cluster, tmp_path):
    rows = [{"formula": "F (onion & F cutting_board) & G !stove", "id": "soup"},
            {"formula": "F bowl & G !knife", "start": "0.2,0.2"},
            {"formula": "F stove & G !stove"},  # no verified trajectory: its reason
            "not json",  # a bad row: its error, in its row
            {"formula": "F sink", "seed": 7}]
    path = tmp_path / "batch.jsonl"
    path.write_text("".join((r if isinstance(r, str) else json.dumps(r)) + "\n" for r in rows))
    options = GenerateOptions(amax=8.0, model=ModelBundle())
    local = generate_many(path, options=options, seed=2)
    report = tmp_path / "ray.csv"
    remote = generate_many(path, engine="ray", options=options, seed=2, report=report)
    assert remote.rows == local.rows
    assert remote.counts == {"certified": 3, "uncertified": 1, "error": 1}
    assert "batch.jsonl line 4: not valid JSON" in remote.rows[3]["error"]
    again = generate_many(path, engine="ray", options=options, seed=2, report=report)
    assert again.skipped == 4 and again.rows == local.rows  # resumed: only the bad row redone
