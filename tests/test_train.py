"""The training loop, checkpoints, run folders, pretrained loaders and the train/evaluate CLIs."""
# ruff: noqa: E402  (imports follow pytest.importorskip: the file skips without torch)
from __future__ import annotations

import json
import os
import pickle

import numpy as np
import pytest

os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")  # no busy-waiting threads on shared CPUs
torch = pytest.importorskip("torch")

from ltlkit.errors import CheckpointError, ConfigError, LtlkitError
from ltlkit.neural.models.config import TrainConfig, load_run_config
from ltlkit.neural.training.trainer import (
    Trainer,
    load_checkpoint,
    lr_factor,
    read_metrics,
    save_checkpoint,
    seed_everything,
)

torch.set_num_threads(2)


class LinearTask:
    """A real (tiny) regression task: y = x @ w + noise, for the generic trainer."""

    def __init__(self) -> None:
        g = torch.Generator().manual_seed(1)
        self.x = torch.randn(64, 4, generator=g)
        self.y = self.x @ torch.tensor([1.0, -2.0, 0.5, 3.0]) + 0.01 * torch.randn(64, generator=g)
        self.model = torch.nn.Sequential(torch.nn.Linear(4, 8), torch.nn.Dropout(0.1),
                                         torch.nn.Linear(8, 1))
        self.opt = torch.optim.Adam(self.model.parameters(), lr=0.05)

    def modules(self):
        return {"model": self.model}

    def optimizers(self):
        return {"opt": self.opt}

    def train_loader(self):
        perm = torch.randperm(64)  # global RNG: restored by checkpoints
        return [{"x": self.x[perm[i:i + 16]], "y": self.y[perm[i:i + 16]]}
                for i in range(0, 64, 16)]

    def train_batch(self, batch):
        loss = (self.model(batch["x"]).squeeze(-1) - batch["y"]).pow(2).mean()
        self.opt.zero_grad()
        loss.backward()
        self.opt.step()
        return {"loss": float(loss.detach())}

    def validate(self):
        return {"val_loss": float((self.model(self.x).squeeze(-1) - self.y).pow(2).mean())}


def _weights(task):
    return torch.cat([p.detach().flatten() for p in task.model.parameters()])


@pytest.mark.parametrize("schedule, progress, expected", [
    ("none", 5.0, 1.0),
    ("cosine", 1.0, 1.0),
    ("cosine", 10.0, 0.05),
    ("cosine", 5.5, 0.05 + 0.95 * 0.5),
    ("step", 2.0, 1.0),
    ("step", 5.0, 0.5),
    ("step", 9.9, 0.25),
])
def test_lr_schedule(schedule, progress, expected):
    cfg = TrainConfig(epochs=10, schedule=schedule, warmup_epochs=1)
    assert lr_factor(progress, cfg) == pytest.approx(expected, abs=1e-6)
    assert lr_factor(0.5, cfg) == pytest.approx(0.501)  # linear warm-up


def test_trainer_loss_falls_and_writes_metrics(tmp_path):
    seed_everything(0)
    task = LinearTask()
    rows = Trainer(task, TrainConfig(epochs=6, warmup_epochs=0), tmp_path,
                   progress=False).fit()
    assert rows[-1]["train_loss"] < 0.2 * rows[0]["train_loss"]
    saved = read_metrics(tmp_path / "metrics.csv")
    assert [r["epoch"] for r in saved] == list(range(1, 7))
    assert {"train_loss", "val_loss", "lr_factor", "time_s"} <= set(saved[0])
    assert not list(tmp_path.glob("*.tmp"))  # atomic writes leave no temporaries


def test_resumed_run_repeats_the_uninterrupted_run(tmp_path):
    seed_everything(0)
    full = LinearTask()
    Trainer(full, TrainConfig(epochs=4), tmp_path / "full", progress=False).fit()
    seed_everything(0)
    part = LinearTask()
    Trainer(part, TrainConfig(epochs=4), tmp_path / "part", progress=False).fit(until=2)
    assert len(read_metrics(tmp_path / "part" / "metrics.csv")) == 2
    seed_everything(123)  # a different RNG state: the checkpoint must restore it
    resumed = LinearTask()
    trainer = Trainer(resumed, TrainConfig(epochs=4), tmp_path / "part", progress=False)
    rows = trainer.fit(resume=True)
    assert [r["epoch"] for r in rows] == [1, 2, 3, 4]
    assert torch.allclose(_weights(full), _weights(resumed))
    assert resumed.opt.state_dict()["state"]  # optimizer moments restored too


def test_checkpoint_errors(tmp_path):
    task = LinearTask()
    with pytest.raises(CheckpointError, match="no checkpoint"):
        load_checkpoint(tmp_path / "none.pt", modules=task.modules())
    (tmp_path / "junk.pt").write_bytes(b"not a checkpoint")
    with pytest.raises(CheckpointError, match="cannot read"):
        load_checkpoint(tmp_path / "junk.pt", modules=task.modules())
    with open(tmp_path / "evil.pt", "wb") as fh:  # arbitrary objects are refused
        pickle.dump({"epoch": 1, "modules": {}, "payload": LinearTask}, fh)
    with pytest.raises(CheckpointError, match="cannot read"):
        load_checkpoint(tmp_path / "evil.pt", modules=task.modules())
    save_checkpoint(tmp_path / "ok.pt", epoch=3, modules=task.modules(),
                    optimizers=task.optimizers())
    other = torch.nn.Linear(2, 2)
    with pytest.raises(CheckpointError, match="does not match"):
        load_checkpoint(tmp_path / "ok.pt", modules={"model": other})
    assert load_checkpoint(tmp_path / "ok.pt", modules=task.modules()) == 3


# -- every file of a run is written atomically -------------------------------------------

def _run_writers():
    """(file name, writer of that file given its path) for each kind of file a run writes."""
    from ltlkit.neural.data.preprocess import TrajectoryScaler
    from ltlkit.neural.evaluation.plots import plot_losses
    from ltlkit.neural.training import trainer
    from ltlkit.neural.training.experiment import _write_json, save_weights

    task = LinearTask()
    rows = [{"epoch": 1, "train_loss": 1.0, "val_loss": 2.0},
            {"epoch": 2, "train_loss": 0.5, "val_loss": 1.0}]
    return [
        ("checkpoint.pt", lambda p: save_checkpoint(p, epoch=1, modules=task.modules(),
                                                    optimizers=task.optimizers())),
        ("metrics.csv", lambda p: trainer._write_metrics(p, rows)),
        ("meta.json", lambda p: _write_json(p, {"kind": "gan"})),
        ("model.safetensors", lambda p: save_weights(task.model, p)),
        ("scaler.json", lambda p: TrajectoryScaler((0.0, 0.0), (1.0, 1.0)).save(p)),
        ("loss.png", lambda p: plot_losses(rows, p)),
    ]


def test_a_failed_write_leaves_the_previous_file(tmp_path, monkeypatch):
    import ltlkit._io

    for name, write in _run_writers():
        path = tmp_path / name
        write(path)
        before = path.read_bytes()
        assert before

        def fail(*args, **kwargs):  # the new content is written, then the disk fails
            raise OSError(28, "No space left on device")

        monkeypatch.setattr(ltlkit._io, "_fsync", fail)
        with pytest.raises((OSError, LtlkitError), match="No space left"):  # or "cannot write"
            write(path)
        monkeypatch.undo()
        assert path.read_bytes() == before, name
        assert sorted(p.name for p in tmp_path.iterdir()) == sorted(
            n for n, _ in _run_writers() if (tmp_path / n).exists()), name  # no temporaries


def test_a_checkpoint_write_failing_half_way_leaves_the_previous_one(tmp_path, monkeypatch):
    task = LinearTask()
    path = tmp_path / "checkpoint.pt"
    save_checkpoint(path, epoch=1, modules=task.modules(), optimizers=task.optimizers())
    before = path.read_bytes()

    def half(obj, f, *args, **kwargs):
        with open(f, "wb") as fh:
            fh.write(before[: len(before) // 2])
        raise KeyboardInterrupt  # killed half-way through the write

    monkeypatch.setattr(torch, "save", half)
    with pytest.raises(KeyboardInterrupt):
        save_checkpoint(path, epoch=2, modules=task.modules(), optimizers=task.optimizers())
    assert path.read_bytes() == before and [p.name for p in tmp_path.iterdir()] == [path.name]
    assert load_checkpoint(path, modules=task.modules()) == 1
    monkeypatch.undo()
    monkeypatch.setattr("ltlkit._io._fsync", lambda *a, **k: (_ for _ in ()).throw(
        PermissionError(13, "Permission denied")))
    with pytest.raises(CheckpointError, match=r"checkpoint.pt: cannot write \(Permission"):
        save_checkpoint(path, epoch=2, modules=task.modules(), optimizers=task.optimizers())


# -- a tiny synthetic split where the future depends on the scene ---------------------------

def _scene_split(n: int, seed: int, scaler=None):
    """Episodes whose future (steps 10..49) runs to a red square drawn in the scene, after an
    observed history (steps 0..9) heading in a random direction: neither the history nor the
    start tells where the square is; the scene does. Returns (batch, scaler)."""
    from ltlkit.neural.data.preprocess import TrajectoryScaler, displacements

    rng = np.random.default_rng(seed)
    h, t = 10, 50
    target = rng.uniform(0.15, 0.85, (n, 2))
    ang = rng.uniform(0, 2 * np.pi, n)
    pts = np.zeros((n, t, 2))
    pts[:, :h] = rng.uniform(0.2, 0.8, (n, 1, 2)) + 0.01 * np.arange(h)[None, :, None] \
        * np.stack([np.cos(ang), np.sin(ang)], 1)[:, None]
    s = (np.arange(h, t) - (h - 1)) / (t - h)
    s = s * s * (3 - 2 * s)  # a smooth start and stop
    pts[:, h:] = pts[:, h - 1:h] + (target - pts[:, h - 1])[:, None] * s[None, :, None]
    scene = np.zeros((n, 3, 64, 64), np.float32)
    for i, (x, y) in enumerate((target * 64).astype(int)):
        scene[i, 0, max(y - 3, 0):y + 3, max(x - 3, 0):x + 3] = 1.0
    scaler = scaler or TrajectoryScaler.fit(displacements(pts))
    zeros = torch.zeros(n, dtype=torch.long)
    batch = {"traj": torch.from_numpy(scaler.transform(displacements(pts))),
             "traj_mask": torch.ones(n, t, dtype=torch.bool),
             "traj_abs": torch.from_numpy(pts.astype(np.float32)),
             "start": torch.from_numpy(pts[:, 0].astype(np.float32)),
             "scene": torch.from_numpy(scene), "has_scene": torch.ones(n, dtype=torch.bool),
             "observed": torch.full((n,), h), "ltl_ids": torch.ones(n, 3, dtype=torch.long),
             "task_id": zeros, "action_id": zeros, "object_id": zeros}
    return batch, scaler


def _chunks(batch, size):
    n = batch["traj"].shape[0]
    return [{k: v[i:i + size] for k, v in batch.items()} for i in range(0, n, size)]


@pytest.mark.parametrize("kind", ["staged", "gan"])
def test_tiny_models_beat_constant_velocity_on_a_scene_task(kind, tmp_path):
    """Trained through the pathway and the Trainer (tiny config, a few seconds of 2 cores),
    both decoders beat constant velocity (the last observed displacement extrapolated) by far
    on held-out episodes, and lose that when the scene is dropped at test time."""
    from ltlkit.neural.evaluation.metrics import ade
    from ltlkit.neural.models.config import GANConfig, StagedConfig
    from ltlkit.neural.models.gan import AdversarialModel
    from ltlkit.neural.models.traj_decoder import StagedModel
    from ltlkit.neural.training.experiment import trajectory_meta
    from ltlkit.neural.training.pathways import GANPathway, StagedPathway

    train, scaler = _scene_split(256, 0)
    test, _ = _scene_split(64, 1, scaler)
    loaders = {"train": _chunks(train, 32), "val": _chunks(test, 16)[:1],
               "test": _chunks(test, 64)}
    first = tuple(float(v) for v in scaler.transform(np.zeros(2)))
    scale = tuple(trajectory_meta(scaler)["position_scale"])
    kw = dict(d_model=32, n_heads=2, fusion_layers=1, decoder_layers=1, dropout=0.0,
              modalities=("scene", "history"), history_dropout=0.0, modality_dropout=0.0)
    seed_everything(0)
    if kind == "staged":
        cfg = StagedConfig(**kw, ltl_layers=1, lr=3e-3)
        pathway = StagedPathway(StagedModel(cfg, 4, 0, first, scale), cfg, loaders, scaler)
    else:
        cfg = GANConfig(**kw, variety_k=1, lr_g=3e-3)
        pathway = GANPathway(AdversarialModel(cfg, 1, 1, 1, first, scale), cfg, loaders,
                             scaler)
    threads = torch.get_num_threads()
    torch.set_num_threads(1)  # tiny matrices: a second thread only waits (more on busy cores)
    try:
        Trainer(pathway, TrainConfig(epochs=12, warmup_epochs=0, schedule="none"), tmp_path,
                progress=False).fit()
        gen, gt, mask = pathway.predict("test")  # (1, N, T, 2), (N, T, 2), (N, T)
        blind = pathway.predict("test", drop_modalities=("scene",))[0]
    finally:
        torch.set_num_threads(threads)
    assert np.allclose(gen[0, :, :10], gt[:, :10], atol=1e-5)  # the observed steps kept
    assert not mask[:, :10].any() and mask[:, 10:].all()  # scored: the predicted steps
    last = gt[:, 9] - gt[:, 8]  # (N, 2)
    cv = gt[:, 9:10] + np.arange(41)[None, :, None] * last[:, None]  # (N, 41, 2)
    cv = np.concatenate([gt[:, :9], cv], 1)  # (N, T, 2)
    model_ade, cv_ade = ade(gen, gt, mask), ade(cv, gt, mask)
    assert model_ade < 0.5 * cv_ade, (model_ade, cv_ade)
    assert ade(blind, gt, mask) > 1.5 * model_ade  # without the scene the target is unknown


# -- whole runs on a small kitchen dataset -------------------------------------------------

TINY = {"ltl": {"d_model": 32, "n_heads": 2, "fusion_layers": 1, "decoder_layers": 1,
                "lr": 3e-3},
        "staged": {"d_model": 32, "n_heads": 2, "ltl_layers": 1, "fusion_layers": 1,
                   "decoder_layers": 1, "lr": 3e-3},
        # grounded tokens off for the tiny GAN only: after 3 epochs the grounded one's samples
        # all head the same way, too far for guided refinement to certify any (the refinement
        # test below needs samples near satisfying); the staged run keeps them on, and
        # test_grounding.py trains grounded GANs
        "gan": {"d_model": 32, "n_heads": 2, "fusion_layers": 1, "decoder_layers": 1,
                "disc_hidden": [32], "lr_g": 3e-3, "grounding": False}}
TRAIN = {"epochs": 3, "n_samples": 160, "batch_size": 32, "warmup_epochs": 0,
         "eval_samples": 3, "plot": False}


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """Train each kind once on one shared small dataset."""
    from ltlkit.neural.data.kitchen import DatasetConfig
    from ltlkit.neural.training.experiment import train_run
    from ltlkit.neural.training.run_data import build_data

    base = tmp_path_factory.mktemp("runs")
    small = DatasetConfig(participants=6, fractions=(0.5, 0.25, 0.25), tasks_per_session=(3, 6))
    data = build_data(load_run_config("gan", overrides={"train": TRAIN}), progress=False,
                      dataset=small)
    out = {}
    for kind in ("ltl", "staged", "gan"):
        train = dict(TRAIN, plot=kind == "gan")
        cfg = load_run_config(kind, overrides={"model": TINY[kind], "train": train})
        seed_everything(0)
        out[kind] = (base / kind, train_run(cfg, base / kind, progress=False, data=data))
    return out


def test_trajectory_runs_write_metrics_and_test(runs):
    for kind in ("staged", "gan"):
        run = runs[kind][0]
        rows = read_metrics(run / "metrics.csv")
        assert len(rows) == 3 and {"val_ade", "val_fde", "val_loss"} <= set(rows[0])
        assert rows[-1]["train_loss"] < rows[0]["train_loss"]
        assert "train_spec" in rows[0] and rows[0]["train_spec"] >= 0  # L_spec is trained
        test = json.loads((run / "test.json").read_text())
        for key in ("ade", "fde", "ade_best", "fde_best"):
            assert 0 < test[key] < 10, key  # errors of real predictions are never exactly 0
        for when in ("before", "after"):  # shares; both ok = formula and bounds together
            sat, bounds, ok = (test[f"{k}_{when}"] for k in ("sat", "bounds", "ok"))
            assert 0 <= ok <= min(sat, bounds) <= 1, (when, sat, bounds, ok)
        assert test["bounds_after"] == 1.0  # the smoother enforces the bounds
        assert test["ade_best"] <= test["ade"] + 1e-12  # best of K never worse than the mean
        assert test["fde_best"] <= test["fde"] + 1e-12
    assert runs["gan"][1]["n_samples"] == 3
    assert (runs["gan"][0] / "trajectories.png").stat().st_size > 0
    assert (runs["gan"][0] / "ade_fde.png").exists()


def test_ltl_run_decodes_valid_formulas(runs):
    result = runs["ltl"][1]
    assert result["validity"] == 1.0 and result["paren_balance"] == 1.0
    assert result["first_train_loss"] > result["final_train_loss"]
    for key in ("exact_match", "prefix_accuracy", "semantic_accuracy"):
        assert 0 <= result[key] <= 1


def test_load_generator_samples_absolute_trajectories(runs):
    from ltlkit.neural.data.tasks import TASKS
    from ltlkit.neural.pretrained import load_generator

    gen = load_generator(runs["gan"][0])
    start = (0.1, 0.08)
    out = gen.sample("PickUpOnion", np.zeros(384, np.float32), start, n_samples=4, seed=0)
    assert out.shape == (4, 50, 2) and np.isfinite(out).all()
    assert not np.allclose(out[0], out[1])  # noise gives different samples
    assert np.allclose(out[:, 0], start)  # every sample starts at the start point
    again = gen.sample(TASKS[4], None, start, n_samples=4, seed=0)
    assert again.shape == (4, 50, 2)
    staged = load_generator(runs["staged"][0]).sample("AddSalt", None, start, 2)
    assert staged.shape == (2, 50, 2) and np.allclose(staged[0], staged[1])
    with pytest.raises(ConfigError, match="n_samples"):
        gen.sample("AddSalt", None, start, 0)
    with pytest.raises(CheckpointError, match="'ltl' run"):
        load_generator(runs["ltl"][0])


def test_guided_refinement_raises_satisfaction_of_a_tiny_trained_generator(runs):
    """The tiny (3-epoch) generator's samples, smoothed, rarely satisfy their task's formula;
    a few projected-gradient steps on the surrogate make more of them satisfy it, inside the
    bounds, and close to where they were."""
    from ltlkit import Monitor
    from ltlkit.neural.data.tasks import TASKS
    from ltlkit.neural.evaluation.surrogate import Surrogate, refine
    from ltlkit.neural.pretrained import load_generator
    from ltlkit.synthesis import Smoother
    from ltlkit.synthesis.smoother import motion_stats
    from ltlkit.workspace import Workspace

    kitchen = Workspace.kitchen()
    gen = load_generator(runs["gan"][0])
    before = after = total = 0
    moved = []
    for t in TASKS[:8]:
        raw = gen.sample(t.label, None, (0.1, 0.1), n_samples=8, seed=0, workspace=kitchen)
        pts = np.asarray(Smoother(50, 0.1, 1.0, 8.0).project(raw).points)
        monitor = Monitor(t.formula, "finite", aps=kitchen.aps)
        before += int(monitor.check_batch(kitchen.label(pts)).satisfied.sum())
        r = refine(pts, Surrogate(t.formula, kitchen), dt=0.1, vmax=1.0, amax=8.0, steps=40)
        after += int(monitor.check_batch(kitchen.label(r.points)).satisfied.sum())
        total += len(pts)
        speed, accel = motion_stats(r.points, 0.1)
        assert np.all(speed <= 1.0 + 1e-9) and np.all(accel <= 8.0 + 1e-9)
        moved.append(r.displacement)
    moved_all = np.concatenate(moved)
    print(f"tiny generator: satisfied {before}/{total} smoothed, {after}/{total} refined; "
          f"displacement median {np.median(moved_all):.3f}, max {moved_all.max():.3f}")
    assert np.median(moved_all) < 0.1 and moved_all.max() < 1.2  # 40 steps of at most 0.03
    assert after > before


def test_load_ltl_model_translates_to_formulas(runs):
    from ltlkit.formula import Formula
    from ltlkit.neural.pretrained import load_ltl_model

    model = load_ltl_model(runs["ltl"][0])
    out = model.translate(["pick up the onion", "turn on the left burner please"])
    assert len(out) == 2 and all(isinstance(f, Formula) for f in out)
    with pytest.raises(CheckpointError, match="not a trained run"):
        load_ltl_model(runs["ltl"][0].parent / "missing")


def test_evaluate_cli_prints_one_table(runs, capsys):
    from ltlkit.cli import main

    paths = [str(runs[k][0]) for k in ("staged", "gan", "ltl")]
    assert main(["evaluate", *paths, "--no-natsgld"]) == 0
    out = capsys.readouterr().out
    assert "ADE@K" in out and "best of K" in out and "bound viol%" in out
    assert "semantic" in out and "direct (GAN)" in out
    assert main(["evaluate", str(runs["gan"][0].parent / "nope")]) == 2
    assert "no test.json" in capsys.readouterr().err


def test_train_cli_bad_config(tmp_path, capsys):
    from ltlkit.cli import main

    bad = tmp_path / "bad.yaml"
    bad.write_text("model:\n  d_modle: 64\n")
    assert main(["train", "gan", "--config", str(bad), "--out", str(tmp_path / "r")]) == 2
    assert "unknown field(s) 'd_modle'" in capsys.readouterr().err


def test_train_default_reuses_a_finished_run_and_checks_kind(runs, monkeypatch, tmp_path):
    from ltlkit.neural.pretrained import default_run_dir, train_default

    run = runs["gan"][0]
    stamp = (run / "test.json").stat().st_mtime_ns
    assert train_default("gan", run) == run
    assert (run / "test.json").stat().st_mtime_ns == stamp  # not retrained
    with pytest.raises(ConfigError, match="unknown model kind"):
        train_default("diffusion", tmp_path)
    monkeypatch.setenv("LTLKIT_CACHE", str(tmp_path))
    assert default_run_dir() == tmp_path / "runs"


def test_stale_cached_runs_are_refused_or_skipped(runs, monkeypatch, tmp_path):
    """A generator trained by an older ltlkit: a clear CheckpointError, or skipped in the cache."""
    import shutil

    from ltlkit.neural.bundle import ModelBundle
    from ltlkit.neural.pretrained import load_generator, load_ltl_model
    from ltlkit.neural.training.experiment import run_is_current

    cache = tmp_path / "runs"
    old = cache / "gan-fast"
    shutil.copytree(runs["gan"][0], old)
    meta = json.loads((old / "meta.json").read_text())
    for key in ("traj_format", "position_scale"):  # what runs of format 1 lacked
        meta.pop(key)
    (old / "meta.json").write_text(json.dumps(meta))
    partial = cache / "ltl-fast"  # weights without a config: not a finished run
    partial.mkdir()
    shutil.copy(runs["ltl"][0] / "model.safetensors", partial)
    staged = cache / "staged"  # format 2: one-shot heads, a config field since removed
    shutil.copytree(runs["staged"][0], staged)
    config = json.loads((staged / "config.json").read_text())
    config["model"]["speech_dropout"] = 0.5
    (staged / "config.json").write_text(json.dumps(config))
    meta = json.loads((staged / "meta.json").read_text())
    (staged / "meta.json").write_text(json.dumps({**meta, "traj_format": 2}))
    ltl = tmp_path / "ltl-old"  # an LTL run from before the shared context encoders
    shutil.copytree(runs["ltl"][0], ltl)
    meta = json.loads((ltl / "meta.json").read_text())
    meta.pop("ltl_format")
    (ltl / "meta.json").write_text(json.dumps(meta))
    assert run_is_current(runs["gan"][0]) and run_is_current(runs["ltl"][0])
    for stale in (old, partial, staged, ltl):
        assert not run_is_current(stale), stale
    for load, run in ((load_generator, old), (ModelBundle.open, old),
                      (load_generator, staged), (load_ltl_model, ltl)):
        with pytest.raises(CheckpointError, match=r"older ltlkit.*--retrain"):
            load(run)
    monkeypatch.setenv("LTLKIT_CACHE", str(tmp_path))
    assert ModelBundle.open() is None  # the default cache: stale runs are ignored
    shutil.copytree(runs["gan"][0], cache / "gan")
    assert ModelBundle.open().generator is not None
