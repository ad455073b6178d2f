"""Grounded proposition tokens: the features, the same at training and generation time, old
runs, and that they let a tiny generator place its samples in layouts it never saw (the
pointer head: inside small goals)."""
from __future__ import annotations

import itertools
import json

import numpy as np
import pytest
import torch

from ltlkit.region import Region
from ltlkit.trajectory import Trajectory
from ltlkit.workspace import Workspace

FORMULA = "F sink & G !stove"
SMALL = 0.03  # the pointer test's sink half-width (the others' sinks: 0.06)
POINTER_EPOCHS = 30
REACH_WEIGHT = 1.0  # the reach test's L_reach weight
TASK = "PickUpOnion"  # any label: the tiny models only need an intent id


def _layout(rng: np.random.Generator, sink_half: float = 0.06) -> Workspace:
    """A unit-square layout with the sink (half-width ``sink_half``) somewhere and the stove
    elsewhere."""
    while True:
        sink, stove = rng.uniform(0.25, 0.8, (2, 2))
        if np.abs(sink - stove).max() > 0.25:
            break
    return Workspace((Region.box("sink", sink - sink_half, sink + sink_half),
                      Region.box("stove", stove - 0.05, stove + 0.05)), name="tiny")


def _samples(n: int, seed: int, split: str, sink_half: float = 0.06) -> list:
    """Episodes from (0.1, 0.1) to the sink of their own layout (straight, eased; a layout
    whose stove is on that line is drawn again), observing the start only."""
    from ltlkit.neural.data.sample import Sample
    from ltlkit.neural.data.tasks import task

    t = task(TASK)
    rng = np.random.default_rng(seed)
    out = []
    while len(out) < n:
        ws = _layout(rng, sink_half)
        goal = np.asarray(ws.region("sink").centroid)
        s = np.linspace(0, 1, 50)
        s = s * s * (3 - 2 * s)
        pts = np.array([0.1, 0.1]) + (goal - [0.1, 0.1]) * s[:, None]  # (50, 2)
        if ws.region("stove").contains(pts).any():
            continue
        out.append(Sample("go to the sink", TASK, t.action, t.object, FORMULA,
                          trajectory=Trajectory(pts, dt=0.1), workspace=ws, observed=1,
                          split=split, uid=f"{split}{len(out)}"))
    return out


def test_features_describe_each_propositions_regions_nearest_first():
    from ltlkit.neural.data.grounding import GROUND_TOKENS, grounding_features, polarities

    ws = Workspace((Region.box("bowl", (0.6, 0.6), (0.8, 0.7)),
                    Region.box("bowl_2", (0.2, 0.1), (0.3, 0.3), props=("bowl",)),
                    Region.disc("stove", (0.5, 0.5), 0.1)))
    assert polarities("F(bowl & F sink) & G !stove") == {"bowl": 1, "sink": 1, "stove": -1}
    assert polarities("G(bowl -> F stove) & F bowl") == {"bowl": 0, "stove": 1}
    feats, slots, mask = grounding_features("G !stove & F bowl", ws, (0.1, 0.1))
    assert feats.shape == (GROUND_TOKENS, 5) and mask.tolist() == [True] * 3 + [False] * 5
    # stove (slot 0), then bowl's nearest region (bowl_2), then bowl's second
    np.testing.assert_allclose(feats[0], [0.4, 0.4, 0.1, 0.1, -1], atol=1e-6)
    np.testing.assert_allclose(feats[1], [0.15, 0.1, 0.05, 0.1, 1], atol=1e-6)
    np.testing.assert_allclose(feats[2], [0.6, 0.55, 0.1, 0.05, 1], atol=1e-6)
    assert slots[:3].tolist() == [0, 1, 1] and not feats[3:].any()
    # a proposition the layout lacks has no row; a 3-D workspace none at all
    assert grounding_features("F sink", ws, (0.1, 0.1))[2].sum() == 0
    cube = Workspace((Region.box("a", (0, 0, 0), (1, 1, 1)),))
    assert grounding_features("F a", cube, (0.1, 0.1, 0.1))[2].sum() == 0


def _train(tmp_path, grounding: bool, train: list, val: list, epochs: int = 15, *,
           seed: int = 0, **fields):
    """A tiny GAN (no scene, start only) trained on ``train`` (``seed``: the training seed;
    ``fields``: more GANConfig fields), saved as a run folder the way ``train_run`` saves
    one; returns the folder. L_reach is off unless ``fields`` set ``reach_weight`` (the
    default GAN's is 1): each test isolates one feature."""
    fields = {"reach_weight": 0.0, **fields}
    from ltlkit.neural.data.loaders import SampleDataset
    from ltlkit.neural.data.tasks import ACTIONS, KITCHEN_APS, OBJECTS, TASK_LABELS
    from ltlkit.neural.models.config import GANConfig, RunConfig, TrainConfig
    from ltlkit.neural.models.gan import AdversarialModel
    from ltlkit.neural.training.experiment import save_weights, trajectory_meta
    from ltlkit.neural.training.pathways import GANPathway
    from ltlkit.neural.training.trainer import Trainer, seed_everything

    ds = SampleDataset(train, speech_dim=8)
    vds = SampleDataset(val, speech_dim=8, scaler=ds.scaler)
    loaders = {"train": torch.utils.data.DataLoader(ds, batch_size=32, shuffle=True,
                                                    collate_fn=ds.collate),
               "val": torch.utils.data.DataLoader(vds, batch_size=64, collate_fn=vds.collate)}
    first = tuple(float(v) for v in ds.scaler.transform(np.zeros(2)))
    meta = {"aps": list(KITCHEN_APS), "vocab_size": int(ds.tokenizer.vocab_size),
            "pad_id": int(ds.tokenizer.pad_id), "tasks": list(TASK_LABELS),
            "actions": list(ACTIONS), "objects": list(OBJECTS), "speech_dim": 8,
            "first_step": list(first), **trajectory_meta(ds.scaler)}
    cfg = GANConfig(d_model=32, n_heads=2, fusion_layers=1, decoder_layers=1, dropout=0.0,
                    modalities=("history",), modality_dropout=0.0, variety_k=1, lr_g=3e-3,
                    speech_dim=8, spec_weight=0.0, grounding=grounding, disc_hidden=(32,),
                    **fields)
    train_cfg = TrainConfig(epochs=epochs, warmup_epochs=0, schedule="none", plot=False)
    seed_everything(seed)
    model = AdversarialModel(cfg, len(TASK_LABELS), len(ACTIONS), len(OBJECTS), first,
                             tuple(meta["position_scale"]))
    name = "".join(f"{k}{v}" for k, v in sorted(fields.items()))
    out = tmp_path / f"{'grounded' if grounding else 'plain'}{name}{seed}"
    Trainer(GANPathway(model, cfg, loaders, ds.scaler), train_cfg, out, progress=False).fit()
    (out / "config.json").write_text(json.dumps(
        RunConfig(kind="gan", model=cfg, train=train_cfg).to_dict()))
    (out / "meta.json").write_text(json.dumps({**meta, "kind": "gan"}))
    ds.scaler.save(out / "scaler.json")
    save_weights(model, out / "model.safetensors")
    return out, ds


def _satisfied(run, test: list) -> float:
    """Share of 8 raw samples per episode of ``test``, drawn through the trained sampler in the
    episode's layout from (0.1, 0.1), that satisfy :data:`FORMULA` there."""
    from ltlkit.monitor import Monitor
    from ltlkit.neural.pretrained import load_generator

    gen = load_generator(run)
    ok = []
    for s in test:
        pts = gen.sample(TASK, None, (0.1, 0.1), 8, seed=0, workspace=s.workspace,
                         formula=FORMULA)
        monitor = Monitor(FORMULA, "finite", aps=s.workspace.aps)
        ok += monitor.check_batch(s.workspace.label(pts)).satisfied.tolist()
    return float(np.mean(ok))


def test_grounded_tokens_place_a_tiny_generators_samples_in_unseen_layouts(tmp_path):
    """Same data, same tiny GAN, only ``grounding`` differs: drawn through the trained
    sampler in 24 layouts neither saw, the grounded model's raw samples satisfy their formula
    far more often (the plain one can only head for where sinks usually were)."""
    from ltlkit.neural.data.tasks import task
    from ltlkit.neural.pretrained import load_generator

    train, val, test = (_samples(n, seed, s) for n, seed, s in
                        ((192, 0, "train"), (32, 1, "val"), (24, 2, "test")))
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        rates = {}
        for grounding in (True, False):
            run, ds = _train(tmp_path, grounding, train, val)
            gen = load_generator(run)
            assert gen.config.model.grounding is grounding
            rates[grounding] = _satisfied(run, test)
            if grounding:  # the sampler's features are the loader's
                s = test[0]
                item = ds._item(s, ds._traj(s))
                batch = gen._batch(task(TASK), None, np.array([0.1, 0.1]), 1, s.workspace,
                                   FORMULA)
                for key in ("ground", "ground_slot", "ground_mask"):
                    assert torch.equal(batch[key][0], item[key]), key
    finally:
        torch.set_num_threads(threads)
    assert rates[True] >= 0.5 and rates[True] > rates[False] + 0.3, rates


def test_runs_saved_before_grounding_load_without_it(tmp_path):
    """A run whose config predates the field was trained without grounded tokens: it loads
    with ``grounding`` False (its weights fit); a config saying true for such weights is a
    clear CheckpointError, not a silent half-loaded model."""
    from ltlkit.errors import CheckpointError, ConfigError
    from ltlkit.neural.models.config import GANConfig
    from ltlkit.neural.pretrained import load_generator
    from ltlkit.neural.training import experiment

    train, val = _samples(32, 0, "train"), _samples(8, 1, "val")
    run, _ = _train(tmp_path, False, train, val)
    config = json.loads((run / "config.json").read_text())
    for field in ("grounding", "pointer", "reach_weight", "reach_margin"):
        del config["model"][field]
    (run / "config.json").write_text(json.dumps(config))
    cfg, _ = experiment.read_run(run)
    assert cfg.model.grounding is False and cfg.model.pointer is False
    assert cfg.model.reach_weight == 0.0
    gen = load_generator(run)
    assert gen.sample(TASK, None, (0.1, 0.1), 2, seed=0, workspace=train[0].workspace
                      ).shape == (2, 50, 2)
    config["model"]["grounding"] = True
    (run / "config.json").write_text(json.dumps(config))
    with pytest.raises(CheckpointError):
        load_generator(run)
    with pytest.raises(ConfigError, match="grounding"):
        GANConfig(grounding="yes")
    with pytest.raises(ConfigError, match="pointer needs grounding"):
        GANConfig(grounding=False, pointer=True)
    with pytest.raises(ConfigError, match="reach_weight"):
        GANConfig(reach_weight=-1.0)


def test_spec_free_scores_samples_decoded_from_the_start_alone():
    """``spec_free``: L_spec sees one sample per row decoded step by step from the start (as
    generate draws them, observed history ignored) with gradients; by default it sees the
    teacher-forced fakes, which copy each row's observed history."""
    from dataclasses import replace

    from ltlkit.neural.data.loaders import SampleDataset
    from ltlkit.neural.data.tasks import ACTIONS, OBJECTS, TASK_LABELS
    from ltlkit.neural.models.config import GANConfig
    from ltlkit.neural.models.gan import AdversarialModel
    from ltlkit.neural.training.spec_loss import SpecLoss

    samples = [replace(s, observed=10) for s in _samples(8, 3, "train")]
    ds = SampleDataset(samples, speech_dim=8)
    batch = ds.collate([ds[i] for i in range(len(ds))])
    spec = SpecLoss(samples, ds.scaler, samples[0].workspace)
    for free in (True, False):
        cfg = GANConfig(d_model=32, n_heads=2, fusion_layers=1, decoder_layers=1,
                        dropout=0.0, modalities=("history",), variety_k=2, speech_dim=8,
                        history_dropout=0.0, disc_hidden=(32,), spec_free=free)
        torch.manual_seed(0)
        model = AdversarialModel(cfg, len(TASK_LABELS), len(ACTIONS), len(OBJECTS))
        seen = []

        def scored(x, b, seen=seen):
            seen.append((x, b))
            return spec(x, b)

        out = model.train_step(batch, *model.optimizers(), spec_loss=scored)
        (x, b), = seen
        assert "spec" in out and x.requires_grad
        copies = torch.allclose(x[:, 1:10], b["traj"][:, 1:10])
        if free:  # one row per sample, its history decoded, not copied
            assert x.shape[0] == len(samples) and not copies
        else:  # variety_k rows per sample, the observed history kept
            assert x.shape[0] == 2 * len(samples) and copies


def _small_goal_rates(tmp_path, field: str, values: tuple) -> dict:
    """``{(value, seed): satisfied rate}``: the tiny grounded GAN of the small-goal tests
    trained on the same small-sink data (one torch thread) with ``field`` set to each value,
    for training seeds 0 and 1, scored on the test layouts."""
    train, val, test = (_samples(n, seed, s, sink_half=SMALL) for n, seed, s in
                        ((192, 0, "train"), (32, 1, "val"), (24, 2, "test")))
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        return {(v, seed): _satisfied(_train(tmp_path, True, train, val, POINTER_EPOCHS,
                                             **{field: v}, seed=seed)[0], test)
                for seed in (0, 1) for v in values}
    finally:
        torch.set_num_threads(threads)


def test_pointer_head_puts_a_tiny_generators_samples_inside_small_goals(tmp_path):
    """Same data, same grounded tiny GAN, only ``pointer`` differs, for two training seeds:
    with sinks 0.06 wide the plain decoder's samples end near the sink of a layout it never
    saw but often beside it; the pointer's steps move toward the attended centroid, exact in
    every layout, so nearly all of its samples get in (seeds 0 and 1: 100% and 100% against
    34% and 33%)."""
    rates = _small_goal_rates(tmp_path, "pointer", (True, False))
    for seed in (0, 1):
        assert rates[True, seed] >= 0.9, rates
        assert rates[True, seed] > rates[False, seed] + 0.25, rates


def test_pointer_lands_on_the_attended_centroid_and_adds_nothing_without_regions():
    """A displacement head with the gate open and its residual zero moves each step onto the
    one region's centroid (then stays: a fixed point); a row without regions gets no move,
    and its gradients stay finite (the all-masked softmax)."""
    from ltlkit.neural.models.traj_decoder import TrajectoryDecoder

    torch.manual_seed(0)
    dec = TrajectoryDecoder(16, 2, 1, 2, 0.0, horizon=6, first_step=(0.1, -0.2),
                            position_scale=(50.0, 40.0), pointer=True)
    with torch.no_grad():
        dec.head.weight.zero_()
        dec.head.bias.copy_(dec.first_step)  # residual: no motion
        dec.gate.bias.fill_(30.0)  # g = 1
    start = torch.tensor([[0.1, 0.2], [0.3, 0.3]])
    regions = torch.tensor([[[0.7, 0.6]], [[0.5, 0.5]]])  # (B, G=1, 2)
    present = torch.tensor([[True], [False]])
    keys = torch.randn(2, 1, 16, requires_grad=True)
    pooled, memory = torch.randn(2, 16), torch.randn(2, 3, 16)
    out = dec(pooled, memory, torch.zeros(2, 3, dtype=torch.bool), start=start,
              observed=torch.ones(2, dtype=torch.long), pointer=(regions, keys, present))
    pos = dec.positions(out, start)  # (B, T, 2)
    torch.testing.assert_close(pos[0, 1:], regions[0].expand(5, 2), atol=1e-5, rtol=0)
    torch.testing.assert_close(pos[1], start[1].expand(6, 2), atol=1e-5, rtol=0)
    out.sum().backward()
    assert all(p.grad is None or p.grad.isfinite().all() for p in dec.parameters())
    assert keys.grad is not None and keys.grad.isfinite().all()


def _reach_batch() -> dict:
    """One row from (0.1, 0.1): goal slot 0 a disc of radius 0.1 at (0.5, 0.5), goal slot 1
    a box (0.8, 0.2) ± (0.1, 0.05), slot 2 avoided: a box (0.2, 0.8) ± 0.1."""
    rows = [[0.4, 0.4, 0.1, 0.1, 1.0], [0.7, 0.1, 0.1, 0.05, 1.0], [0.1, 0.7, 0.1, 0.1, -1.0]]
    ground = torch.zeros(1, 8, 5)
    ground[0, :3] = torch.tensor(rows)
    return {"start": torch.tensor([[0.1, 0.1]]), "ground": ground,
            "ground_slot": torch.tensor([[0, 1, 2, 0, 0, 0, 0, 0]]),
            "ground_mask": torch.tensor([[True] * 3 + [False] * 5])}


def _path(*points) -> torch.Tensor:
    """(1, 50, 2): straight legs through ``points``, evenly split over the 50 steps."""
    legs = [np.linspace(a, b, 49 // (len(points) - 1) + 1)[:-1]
            for a, b in itertools.pairwise(points)]
    pts = np.concatenate([*legs, np.asarray(points[-1:], float)])
    pts = np.concatenate([pts, np.repeat(pts[-1:], 50 - len(pts), 0)])
    return torch.tensor(pts[None], dtype=torch.float32)


def test_reach_loss_is_zero_for_goals_in_order_and_grows_with_each_violation():
    """L_reach: 0 for a path through both goals in order that avoids the avoided box; the
    wrong order, stopping short of the first goal, entering the avoided box or leaving the
    workspace each cost; stopping short costs the squared gap (scaled), with finite gradients
    that pull the closest point toward the goal."""
    from ltlkit.neural.models.grounding import reach_loss

    batch, one = _reach_batch(), torch.ones(2)
    start, g1, g2 = (0.1, 0.1), (0.5, 0.5), (0.8, 0.2)
    assert float(reach_loss(_path(start, g1, g2), batch, one)) == 0.0
    assert float(reach_loss(_path(start, g2, g1), batch, one)) > 0.01  # g2 only before g1
    assert float(reach_loss(_path(start, (0.2, 0.8), g1, g2), batch, one)) > 0.005  # avoid
    assert float(reach_loss(_path(start, g1, g2, (1.2, 0.2)), batch, one)) > 0.03  # outside
    short = _path(start, (0.4, 0.4)).requires_grad_()  # stops 0.141 from g1's centre
    batch["ground_mask"][0, 1] = False  # g1 the only goal
    loss = reach_loss(short, batch, torch.full((2,), 10.0))  # scaled: 10 units per unit
    gap = (np.hypot(0.1, 0.1) - 0.09) * 10  # radius 0.1 shrunk by the margin 0.01
    assert float(loss.detach()) == pytest.approx(gap ** 2, rel=1e-3)
    loss.backward()
    assert torch.isfinite(short.grad).all() and short.grad.abs().sum() > 0
    nearest = int(short.grad.abs().sum(-1)[0].argmax())
    assert (short.grad[0, nearest] < 0).all()  # descending moves it up and right, to g1
    assert float(reach_loss(short.detach(), {"start": batch["start"]}, one)) == 0.0


@pytest.mark.slow
def test_reach_loss_puts_a_tiny_generators_samples_inside_small_goals(tmp_path):
    """Same data and tiny grounded GAN as the pointer test, only ``reach_weight`` differs, for
    two training seeds: L_reach on rollouts from the start pulls their closest approach into
    the small sink, so more raw samples satisfy the formula in layouts never seen. The gain
    depends on the seed (measured: seeds 0 and 1, 92% and 39% against 34% and 33%; at weight
    3, 35% and 80%), so the test asks for a gain on the mean and no loss on either seed."""
    rates = _small_goal_rates(tmp_path, "reach_weight", (REACH_WEIGHT, 0.0))
    gain = [rates[REACH_WEIGHT, seed] - rates[0.0, seed] for seed in (0, 1)]
    assert np.mean(gain) > 0.15 and min(gain) >= 0.0, rates
