"""Kitchen dataset: determinism, splits, verified demonstrations, gestures, torch batches, CLI.

The v2 episodes themselves (layouts, scenes, geometric gestures, leak tests) are in
tests/test_episodes.py."""
from __future__ import annotations

import csv
import json

import numpy as np
import pytest

from ltlkit.errors import ConfigError, DataError
from ltlkit.monitor import check
from ltlkit.neural.data.demonstrations import DemoConfig, DemoGenerator
from ltlkit.neural.data.gestures import pointing_ray, synth_gesture
from ltlkit.neural.data.kitchen import DatasetConfig, KitchenDataset, Sample
from ltlkit.neural.data.tasks import TASK_LABELS, task
from ltlkit.workspace import Workspace


@pytest.fixture(scope="module")
def plan_cache(tmp_path_factory):
    return tmp_path_factory.mktemp("plans")


# a few short sessions of six speakers: every split has samples
SMALL = DatasetConfig(participants=6, tasks_per_session=(2, 5))


@pytest.fixture(scope="module")
def data(plan_cache):
    return KitchenDataset.build(60, seed=7, config=SMALL, plan_cache=plan_cache)


def test_build_is_deterministic(data, plan_cache):
    again = KitchenDataset.build(60, seed=7, config=SMALL)  # planned afresh: same as cached
    assert [s.instruction for s in again] == [s.instruction for s in data]
    for a, b in zip(again, data, strict=True):
        np.testing.assert_array_equal(a.trajectory.points, b.trajectory.points)
        assert (a.gesture is None) == (b.gesture is None)
        if a.gesture is not None:
            np.testing.assert_array_equal(a.gesture, b.gesture)
        assert a.layout_id == b.layout_id and a.split == b.split
        np.testing.assert_array_equal(a.scene, b.scene)
    other = KitchenDataset.build(20, seed=8, config=SMALL, plan_cache=plan_cache)
    assert [s.instruction for s in other] != [s.instruction for s in data]
    cached = KitchenDataset.build(20, seed=8, config=SMALL, plan_cache=plan_cache)
    assert cached.stats["plans"] == 0 and cached.stats["plan_cache_hits"] == 20  # keyed by layout


def test_splits_are_by_participant(data):
    parts = {name: set(data.splits[name]) for name in ("train", "val", "test")}
    assert not parts["train"] & parts["val"] and not parts["train"] & parts["test"]
    assert not parts["val"] & parts["test"]
    assert sum(len(p) for p in parts.values()) == data.config.participants
    assert sum(len(data.split(s)) for s in ("train", "val", "test")) == len(data) == 60
    for name, members in parts.items():
        assert {s.participant for s in data.split(name)} <= members
        assert data.split(name) and all(s.split == name for s in data.split(name))
    with pytest.raises(ConfigError, match="split must be one of"):
        data.split("dev")


def test_every_demonstration_satisfies_its_formula(data):
    for s in data:
        ws = s.workspace  # the episode's own layout
        assert s.trajectory.T == 50 and s.trajectory.dim == 2
        verdict = check(s.formula, s.trajectory, ws)
        assert verdict.ok, (s.uid, s.task, verdict.reason)
        assert ws.in_bounds(s.trajectory.points).all()


def test_demonstrations_vary_and_respect_bounds(data):
    cfg = DemoConfig()
    by_task: dict[str, list[np.ndarray]] = {}
    for s in data:
        by_task.setdefault(s.task, []).append(s.trajectory.points)
        v = np.abs(s.trajectory.velocities())
        a = np.abs(s.trajectory.accelerations())
        assert v.max() <= cfg.vmax * (1 + 1e-6) and a.max() <= cfg.amax * (1 + 1e-6)
    spread = [np.ptp(np.stack(p), axis=0).max() for p in by_task.values() if len(p) > 3]
    assert spread and max(spread) > 0.01  # not copies of one plan


def test_samples_fields(data):
    sessions = {}
    for s in data:
        assert s.source == "kitchen" and s.task in TASK_LABELS
        assert (s.action, s.object) == task(s.task).intent
        assert s.formula.equivalent(task(s.task).template)
        assert s.instruction and s.speech is None
        sessions.setdefault(s.session, []).append(task(s.task).index)
        if s.gesture is not None:
            assert s.gesture.shape[1:] == (18, 3) and 18 <= len(s.gesture) <= 60
            assert (s.gesture[..., 2] >= 0).all() and (s.gesture[..., 2] <= 1).all()
    assert sum(s.gesture is not None for s in data) > len(data) / 2
    assert all(s.observed == 10 and s.scene is not None for s in data)
    for order in sessions.values():  # sessions follow the storyline
        assert order == sorted(order)


def test_gesture_points_toward_the_object():
    rng = np.random.default_rng(0)
    for target in ([0.05, 0.88], [0.95, 0.2], [0.5, 0.6]):
        g = synth_gesture(np.array(target), rng, frames=40, noise=0.0)
        elbow, ray = pointing_ray(g)
        to_target = np.array(target) - elbow
        cos = ray @ to_target / np.linalg.norm(to_target)
        assert cos > np.cos(np.deg2rad(2)), (target, cos)
        assert g.shape == (40, 18, 3)


@pytest.mark.parametrize("kwargs, message", [
    ({"task": "MakeCoffee"}, "unknown task"),
    ({"source": "video"}, "source must be"),
    ({"gesture": np.zeros((5, 17, 3))}, "gesture must be"),
    ({"gesture": np.zeros((0, 18, 3))}, "gesture must be"),
    ({"speech": np.zeros((2, 3))}, "speech must be"),
    ({"split": "dev"}, "split must be"),
    ({"scene": np.zeros((64, 64, 3))}, "scene must be"),
    ({"scene": np.zeros((64, 64), np.uint8)}, "scene must be"),
    ({"observed": 0}, "observed must be"),
    ({"referential": "vague"}, "unknown referential kind"),
])
def test_sample_validation(kwargs, message):
    base = {"instruction": "chop it", "task": "CuttingOnion", "action": "cut", "object": "onion",
                "formula": "F onion"}
    with pytest.raises(DataError, match=message):
        Sample(**{**base, **kwargs})


@pytest.mark.parametrize("kwargs, message", [
    ({"participants": 2}, "participants"), ({"p_gesture": 2.0}, "p_gesture"),
    ({"utterances_per_task": (2, 1)}, "utterances_per_task"),
    ({"tasks_per_session": (1, 40)}, "tasks_per_session"),
    ({"version": 3}, "version"), ({"p_deictic": -0.1}, "p_deictic"),
    ({"p_scene": 1.5}, "p_scene"), ({"observed": 50}, "observed"), ({"observed": 0}, "observed"),
    ({"workers": 0}, "workers"),
])
def test_config_validation(kwargs, message):
    with pytest.raises(ConfigError, match=message):
        DatasetConfig(**kwargs)


def test_build_bad_n():
    with pytest.raises(ConfigError, match="n >= 1"):
        KitchenDataset.build(0)


def test_generator_never_returns_unverified(plan_cache):
    from ltlkit.trajectory import Trajectory

    # an aggressive variation: most copies fail, the generator must redraw or fall back
    gen = DemoGenerator(config=DemoConfig(wobble=0.2, warp=0.9, max_tries=1),
                        cache_dir=plan_cache)
    t = task("CuttingCelery")
    pts = gen.variations(t.template, (0.1, 0.08), 12, np.random.default_rng(0))
    ws = gen.workspace
    assert all(check(t.template, Trajectory(p), ws).ok for p in pts)
    assert gen.stats["redrawn"] > 0


def test_torch_batch_contract(data):
    torch = pytest.importorskip("torch")
    from ltlkit.neural.data.loaders import BATCH_KEYS, SampleDataset, make_loader

    speech = np.random.default_rng(0).normal(size=(len(data), 8)).astype(np.float32)
    samples = [s if i % 3 else _with(s, speech=speech[i]) for i, s in enumerate(data)]
    samples = [_with(s, speech=speech[i]) if s.speech is None and i % 2 else s
               for i, s in enumerate(samples)]
    ds = SampleDataset(samples)
    batch = next(iter(make_loader(ds, batch_size=16)))
    assert tuple(batch) == BATCH_KEYS
    shapes = {"speech": (16, 8), "gesture": (16, 30, 18, 3), "gesture_mask": (16, 30),
              "traj": (16, 50, 2), "traj_mask": (16, 50), "start": (16, 2),
              "traj_abs": (16, 50, 2), "task_id": (16,), "has_speech": (16,),
              "scene": (16, 3, 64, 64), "has_scene": (16,), "observed": (16,)}
    for key, shape in shapes.items():
        assert tuple(batch[key].shape) == shape, key
    for key in ("has_speech", "has_gesture", "gesture_mask", "traj_mask", "has_scene"):
        assert batch[key].dtype == torch.bool
    for key in ("ltl_ids", "task_id", "action_id", "object_id", "observed"):
        assert batch[key].dtype == torch.long
    assert batch["scene"].dtype == torch.float32
    assert 0 <= float(batch["scene"].min()) and float(batch["scene"].max()) <= 1
    assert batch["has_scene"].all() and (batch["observed"] == 10).all()
    first = torch.from_numpy(samples[0].scene).permute(2, 0, 1).float() / 255
    assert torch.allclose(batch["scene"][0], first)
    assert (batch["ltl_ids"][:, 0] == ds.tokenizer.sos_id).all()
    assert batch["has_gesture"].tolist() == [s.gesture is not None for s in samples[:16]]
    assert batch["has_speech"].tolist() == [s.speech is not None for s in samples[:16]]
    # outputs map back to workspace coordinates
    back = ds.scaler.to_absolute(batch["traj"].numpy(), batch["start"].numpy())
    np.testing.assert_allclose(back, batch["traj_abs"].numpy(), atol=1e-5)
    decoded = ds.tokenizer.decode(batch["ltl_ids"][0].tolist())
    assert decoded.equivalent(samples[0].formula)


def _with(s, **kw):
    from dataclasses import replace

    return replace(s, **kw)


def test_torch_dataset_without_trajectories_needs_scaler(data):
    pytest.importorskip("torch")
    from ltlkit.neural.data.loaders import SampleDataset, collate

    bare = [_with(s, trajectory=None, scene=None) for s in list(data)[:4]]
    with pytest.raises(DataError, match="pass scaler"):
        SampleDataset(bare)
    ds = SampleDataset(bare, scaler=SampleDataset(list(data)[:4]).scaler)
    batch = collate([ds[0], ds[1]])
    assert not batch["traj_mask"].any() and not batch["traj"].any()
    assert not batch["has_scene"].any() and not batch["scene"].any()  # missing scene: zeros
    with pytest.raises(DataError, match="empty batch"):
        collate([])


def test_cli_build_writes_readable_files(tmp_path, capsys, plan_cache):
    from ltlkit.cli import main

    out = tmp_path / "ds"
    code = main(["data", "build", "--n", "30", "--seed", "1", "--out", str(out), "--no-speech",
                 "--plan-cache", str(plan_cache), "--plot-samples", "3"])
    assert code == 0
    assert "demonstrations verified by the Monitor: 30/30" in capsys.readouterr().out
    with (out / "samples.csv").open() as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == 30 and {"instruction", "task", "formula", "split", "layout_id",
                                "referential"} <= set(rows[0])
    arrays = np.load(out / "arrays.npz", allow_pickle=False)
    assert arrays["traj"].shape == (30, 50, 2) and "speech" not in arrays
    assert arrays["scene"].shape == (30, 64, 64, 3) and arrays["scene"].dtype == np.uint8
    assert arrays["has_scene"].all() and (arrays["observed"] == 10).all()
    assert [r["layout_id"] for r in rows] == arrays["layout_id"].tolist()
    layouts = json.loads((out / "layouts.json").read_text())
    for row in rows[:3]:  # each layout id names its workspace's geometry
        ws = Workspace.from_dict(layouts[row["layout_id"]])
        assert ws.content_hash().startswith(row["layout_id"])
    summary = json.loads((out / "summary.json").read_text())
    assert summary["monitor_recheck"] == {"checked": 30, "satisfied": 30}
    assert (out / "samples.png").stat().st_size > 10_000
    assert json.loads((out / "scaler.json").read_text())["kind"] == "minmax"


def test_cli_data_needs_an_action(capsys):
    from ltlkit.cli import main

    assert main(["data"]) == 2
    assert "needs an action" in capsys.readouterr().err
