"""``ltlkit evaluate``: the benchmark rows the runs' final tests write, the table and --json."""
# ruff: noqa: E402  (imports follow pytest.importorskip: the file skips without torch)
from __future__ import annotations

import json
import os

import pytest

os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")  # no busy-waiting threads on shared CPUs
torch = pytest.importorskip("torch")

from ltlkit.neural.models.config import load_run_config
from ltlkit.neural.reports import benchmark_rows, check_targets, format_targets

torch.set_num_threads(2)

TINY = {"ltl": {"d_model": 32, "n_heads": 2, "fusion_layers": 1, "decoder_layers": 1},
        "staged": {"d_model": 32, "n_heads": 2, "ltl_layers": 1, "fusion_layers": 1,
                   "decoder_layers": 1, "lr": 3e-3, "rollout_passes": 0},
        "gan": {"d_model": 32, "n_heads": 2, "fusion_layers": 1, "decoder_layers": 1,
                "disc_hidden": [32], "lr_g": 3e-3, "rollout_passes": 0, "variety_k": 1}}
TRAIN = {"epochs": 1, "n_samples": 90, "batch_size": 32, "warmup_epochs": 0,
         "eval_samples": 3, "plot": False}
MODEL_ROWS = ["staged", "gan"]
ABLATIONS = ["ablation:no-vision", "ablation:no-gesture", "ablation:no-speech",
             "ablation:no-history"]
BASELINES = ["baseline:cv", "baseline:straight", "baseline:nearest", "reference:planner"]


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """A tiny run of each kind on one shared small dataset (the same test episodes)."""
    from ltlkit.neural.data.kitchen import DatasetConfig
    from ltlkit.neural.training.experiment import train_run
    from ltlkit.neural.training.run_data import build_data
    from ltlkit.neural.training.trainer import seed_everything

    base = tmp_path_factory.mktemp("bench")
    small = DatasetConfig(participants=6, fractions=(0.5, 0.25, 0.25), tasks_per_session=(3, 6),
                          p_deictic=0.3)
    data = build_data(load_run_config("gan", overrides={"train": TRAIN}), progress=False,
                      dataset=small)
    out = {}
    for kind in ("staged", "gan", "ltl"):
        cfg = load_run_config(kind, overrides={"model": TINY[kind], "train": TRAIN})
        seed_everything(0)
        train_run(cfg, base / kind, progress=False, data=data)
        out[kind] = base / kind
    return out


def _json(capsys, *paths):
    from ltlkit.cli import main

    assert main(["evaluate", *map(str, paths), "--no-natsgld", "--json"]) == 0
    return json.loads(capsys.readouterr().out)


def test_json_rows_and_names(runs, capsys):
    doc = _json(capsys, runs["staged"], runs["gan"], runs["ltl"])
    rows = doc["rows"]
    names = [(r["name"], r.get("pathway")) for r in rows]
    assert names[:2] == [("staged", "staged"), ("gan", "gan")]
    for kind, own in (("staged", "ablation:no-ltl"), ("gan", "ablation:no-intent")):
        assert [n for n, p in names if p == kind and n.startswith("ablation:")] == \
            [*ABLATIONS, own]
    assert [n for n, p in names if p is None] == BASELINES  # once: the same episodes
    for r in rows:
        assert {"name", "ade", "fde", "split", "sat", "bounds_violated", "n"} <= set(r)
        assert r["split"] == "test" and r["ade"] > 0 and r["fde"] > 0
    gan = rows[1]
    assert gan["k"] == 3 and gan["ade_best"] <= gan["ade"]  # best-of-K, stated as such
    assert gan["sat_smoothed"] is not None and "best of 3" in gan["note"]
    assert rows[0]["k"] == 1 and rows[0]["ade_best"] == rows[0]["ade"]
    assert len({r["n"] for r in rows}) == 1
    ltl = {r["name"]: r for r in doc["ltl_rows"]}
    assert set(ltl) == {"ltl", "ltl:speech-only", "ltl:greedy", "ltl:speech-only:greedy"}
    assert ltl["ltl:speech-only"]["dropped"] == ["gesture", "scene"]
    assert ltl["ltl"]["n_referential"] > 0 and ltl["ltl"]["semantic_referential"] is not None
    assert "benchmark" not in doc["runs"][0]


def test_ablation_rows_differ_from_the_full_model(runs, capsys):
    rows = _json(capsys, runs["staged"], runs["gan"])["rows"]
    for kind in MODEL_ROWS:
        full = next(r for r in rows if r["name"] == kind)
        for r in rows:
            if r.get("pathway") == kind and r["name"].startswith("ablation:"):
                assert r["dropped"] and r["ade"] != pytest.approx(full["ade"], rel=1e-6), \
                    r["name"]


def test_planner_reference_satisfies_its_formulas(runs, capsys):
    rows = _json(capsys, runs["gan"])["rows"]
    planner = next(r for r in rows if r["name"] == "reference:planner")
    assert planner["sat"] == 1.0 and planner["bounds_violated"] == 0.0
    assert planner["failed"] == 0


def test_table_and_targets(runs, capsys):
    from ltlkit.cli import main

    paths = [str(runs[k]) for k in ("staged", "gan", "ltl")]
    assert main(["evaluate", *paths, "--no-natsgld"]) == 0
    out = capsys.readouterr().out
    assert "Kitchen benchmark" in out and "ablation:no-vision" in out
    assert "reference:planner" in out and "best of K" in out and "speech-only" in out
    from ltlkit.neural.reports import compare_runs

    listed = compare_runs(paths)
    targets = check_targets(benchmark_rows(listed), listed)
    text = format_targets(targets)
    assert all(t["met"] in (True, False, None) for t in targets)
    assert "beats CV and nearest" in text and "paper's 0.040/0.036" in text
    assert "trains within 10 min" in text


def test_runs_without_benchmark_are_named(runs, tmp_path, capsys):
    from ltlkit.cli import main

    old = tmp_path / "old"
    old.mkdir()
    test = json.loads((runs["gan"] / "test.json").read_text())
    test.pop("benchmark")
    (old / "test.json").write_text(json.dumps(test))
    assert main(["evaluate", str(old), "--no-natsgld"]) == 0
    out = capsys.readouterr().out
    assert "Kitchen benchmark" not in out and "ADE@K" in out
    bench = benchmark_rows([{"run": "old", **test}])
    assert bench["missing"] == ["old"] and bench["rows"] == []


def _row(name, ade, pathway=None, **kw):
    return {"name": name, "pathway": pathway, "ade": ade, "fde": ade, "ade_best": ade,
            "fde_best": ade, "k": 1, "split": "test", **kw}


@pytest.mark.parametrize("gan_ade, vision_ref, met", [
    (0.05, 0.30, {"staged beats": True, "gan beats": True, "generator": True,
                  "ablation:no-vision hurts staged": True,
                  "ablation:no-gesture hurts staged": False}),
    (0.09, 0.205, {"gan beats": False, "ablation:no-vision hurts staged": False}),
])
def test_targets_are_marked_met_or_missed(gan_ade, vision_ref, met):
    rows = [_row("staged", 0.06, "staged", ade_referential=0.2),
            _row("gan", gan_ade, "gan", ade_best=gan_ade / 2, k=20, ade_referential=0.2),
            _row("ablation:no-vision", 0.07, "staged", ade_referential=vision_ref),
            _row("ablation:no-gesture", 0.06, "staged", ade_referential=0.2),
            _row("baseline:cv", 0.12), _row("baseline:nearest", 0.10)]
    ltl = [{"name": "ltl", "semantic_referential": 0.8, "n_referential": 10},
           {"name": "ltl:speech-only", "semantic_referential": 0.5, "n_referential": 10}]
    targets = check_targets({"rows": rows, "ltl": ltl, "missing": []},
                            [{"run": "gan", "train_time_s": 700.0, "epochs": 30}])
    by = {t["target"]: t for t in targets}
    for prefix, want in met.items():
        hits = [t for name, t in by.items() if name.startswith(prefix)]
        assert hits and hits[0]["met"] is want, (prefix, hits)
    assert by["instruction→LTL: gesture and scene help on referential"]["met"] is True
    assert by["ablation:no-vision hurts gan on referential"]["met"] is None  # no gan ablation
    assert by["gan trains within 10 min"]["met"] is False
    assert "MISSED" in format_targets(targets) and "MET" in format_targets(targets)
