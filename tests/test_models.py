"""Models on synthetic tensors that follow the batch dict contract: shapes, masks, learning."""
# ruff: noqa: E402  (imports follow pytest.importorskip: the file skips without torch)
from __future__ import annotations

import dataclasses

import pytest

torch = pytest.importorskip("torch")

from ltlkit.errors import ConfigError
from ltlkit.neural.models.config import (
    GANConfig,
    LTLConfig,
    StagedConfig,
    TrainConfig,
    config_from_dict,
    load_run_config,
)
from ltlkit.neural.models.encoders import GestureEncoder
from ltlkit.neural.models.fusion import FusionTransformer
from ltlkit.neural.models.gan import AdversarialModel
from ltlkit.neural.models.ltl_decoder import InstructionToLTL
from ltlkit.neural.models.traj_decoder import StagedModel, trajectory_loss

torch.set_num_threads(2)
V, PAD = 12, 0
TINY = {"d_model": 32, "n_heads": 2}


def make_batch(b: int = 6, seed: int = 0) -> dict:
    """A batch with the shapes and dtypes of ltlkit.neural.data.loaders.collate."""
    g = torch.Generator().manual_seed(seed)
    frames = torch.randint(1, 31, (b, 1), generator=g)
    ids = torch.randint(3, V, (b, 10), generator=g)
    ids[:, 0], ids[:, -3:] = 1, PAD
    ids[:, -4] = 2
    return {
        "speech": torch.randn(b, 384, generator=g), "has_speech": torch.ones(b, dtype=torch.bool),
        "gesture": torch.randn(b, 30, 18, 3, generator=g),
        "gesture_mask": torch.arange(30)[None] < frames,
        "has_gesture": torch.tensor([True, False] * (b // 2)),
        "traj": 0.1 * torch.randn(b, 50, 2, generator=g),
        "traj_mask": torch.ones(b, 50, dtype=torch.bool),
        "start": torch.rand(b, 2, generator=g), "traj_abs": torch.rand(b, 50, 2, generator=g),
        "ltl_ids": ids, "task_id": torch.randint(0, 28, (b,), generator=g),
        "action_id": torch.randint(0, 4, (b,), generator=g),
        "object_id": torch.randint(0, 5, (b,), generator=g),
    }


def test_ltl_model_shapes_and_loss():
    model = InstructionToLTL(LTLConfig(**TINY), V, PAD)
    batch = make_batch()
    logits, loss = model(batch, batch["ltl_ids"])
    assert logits.shape == (6, 9, V) and loss.ndim == 0 and loss.item() > 0
    logits2, none = model(batch)
    assert none is None and logits2.shape == logits.shape


def test_ltl_decoder_is_causal():
    model = InstructionToLTL(LTLConfig(**TINY), V, PAD).eval()
    batch = make_batch()
    step = model.step_fn(batch)
    ids = batch["ltl_ids"][:, :6]
    changed = ids.clone()
    changed[:, 5] = 3 + (ids[:, 5] - 2) % (V - 3)
    a, b = step(ids), step(changed)
    assert torch.allclose(a[:, :5], b[:, :5], atol=1e-5)
    assert not torch.allclose(a[:, 5], b[:, 5])
    beams = step(ids.repeat_interleave(3, 0))  # beams laid out sample-major
    assert torch.allclose(beams[::3], a, atol=1e-5)


def test_padded_frames_and_missing_gesture_are_masked():
    model = InstructionToLTL(LTLConfig(**TINY, modality_dropout=0.0), V, PAD).eval()
    batch = make_batch()
    base, _ = model(batch)
    noisy = dict(batch, gesture=batch["gesture"].clone())
    pad = ~batch["gesture_mask"]  # (B, F): padded frames
    noisy["gesture"][pad] = 100.0
    noisy["gesture"][~batch["has_gesture"]] = -50.0  # whole gesture of absent rows
    out, _ = model(noisy)
    assert torch.allclose(base, out, atol=1e-4)
    present = batch["has_gesture"] & batch["gesture_mask"].any(1)
    real = dict(batch, gesture=batch["gesture"] + 1.0)
    moved, _ = model(real)
    assert not torch.allclose(base[present], moved[present], atol=1e-4)


def test_gesture_encoder_handles_rows_without_frames():
    enc = GestureEncoder(30, 18, 3, 32, 2, 1, 2, 0.0)
    out = enc(torch.randn(2, 30, 18, 3), torch.zeros(2, 30, dtype=torch.bool))
    assert out.shape == (2, 32) and torch.isfinite(out).all()


def test_fusion_modality_dropout_keeps_one_and_is_off_in_eval():
    fusion = FusionTransformer(3, 32, 2, modality_dropout=0.9)
    present = torch.ones(500, 3, dtype=torch.bool)
    dropped = fusion.drop_modalities(present)
    assert dropped.any(1).all() and (~dropped).any()
    fusion.eval()
    assert torch.equal(fusion.drop_modalities(present), present)
    pooled, states, keep = fusion(torch.randn(4, 3, 32), torch.zeros(4, 3, dtype=torch.bool))
    assert torch.isfinite(pooled).all() and states.shape == (4, 4, 32) and keep[:, 0].all()


@pytest.mark.parametrize("autoregressive", [False, True])
def test_staged_decoder_output_at_step_t_ignores_targets_after_t(autoregressive):
    """Teacher forcing is causal: step s reads the true displacement of step s - 1 only
    (autoregressive), or no target at all; so changing the targets from step k on leaves
    steps 0..k as they were, and (autoregressive) changes step k + 1."""
    torch.manual_seed(0)
    model = StagedModel(StagedConfig(**TINY, autoregressive=autoregressive), V, PAD).eval()
    batch = make_batch()
    k = 20
    changed = batch["traj"].clone()
    changed[:, k:] += torch.randn(6, 50 - k, 2)
    with torch.no_grad():
        pred, losses = model(batch, batch["traj"])
        other, _ = model(batch, changed)
    assert pred.shape == (6, 50, 2)
    assert set(losses) == {"recon", "endpoint", "velocity", "accel", "loss"}
    assert torch.allclose(pred[:, :k + 1], other[:, :k + 1], atol=1e-6)
    if autoregressive:
        assert (pred[:, k + 1] - other[:, k + 1]).abs().max() > 1e-4
    else:  # without autoregression the targets are no input at all
        assert torch.allclose(pred, other, atol=1e-6)


def test_teacher_forcing_on_its_own_output_reproduces_autoregressive_decoding():
    """generate() feeds back its own displacements one step at a time; teacher forcing with
    those displacements as targets must give the same trajectory in one pass."""
    torch.manual_seed(0)
    model = StagedModel(StagedConfig(**TINY, autoregressive=True), V, PAD)
    batch = make_batch()
    gen = model.generate(batch)  # (B, T, 2), eval mode inside
    assert model.training  # generate() restores the mode
    model.eval()
    with torch.no_grad():
        forced, _ = model(batch, gen)
        other, _ = model(batch, torch.zeros_like(gen))
    assert torch.allclose(forced, gen, atol=1e-5)
    assert not torch.allclose(other, gen, atol=1e-4)  # the fed-back steps do matter


def test_trajectory_loss_by_hand_and_mask():
    target = torch.zeros(1, 3, 2)
    pred = torch.tensor([[[1.0, 0.0], [0.0, 0.0], [0.0, 0.0]]])  # positions: 1, 1, 1 on x
    out = trajectory_loss(pred, target)
    assert out["recon"].item() == pytest.approx(0.5)  # mean over dims of 1², each step
    assert out["velocity"].item() == pytest.approx(0.5 / 3)
    assert out["accel"].item() == pytest.approx(0.5 / 2)  # diffs -1, 0 on x
    masked = trajectory_loss(pred, target, torch.tensor([[False, True, True]]))
    assert masked["velocity"].item() == 0.0


def test_endpoint_loss_is_taken_at_the_last_real_step():
    target = torch.zeros(2, 3, 2)
    pred = torch.tensor([[[1.0, 0.0], [0.0, 0.0], [1.0, 0.0]]]).repeat(2, 1, 1)  # x: 1, 1, 2
    assert trajectory_loss(pred, target)["endpoint"].item() == pytest.approx(2.0)  # 2² / 2
    mask = torch.tensor([[True, True, False], [True, True, True]])  # last real: step 1, step 2
    out = trajectory_loss(pred, target, mask)
    assert out["endpoint"].item() == pytest.approx((0.5 + 2.0) / 2)


@pytest.mark.parametrize("parametrization", ["displacement", "offset", "position"])
def test_decoder_parametrizations_by_hand(parametrization):
    """A constant head: the decoded trajectory follows from the parametrization by hand."""
    from ltlkit.neural.models.traj_decoder import _CENTRE, _GAIN, TrajectoryDecoder

    first, scale = (-0.1, 0.2), (4.0, 8.0)
    dec = TrajectoryDecoder(16, 2, 1, 2, 0.0, horizon=5, first_step=first,
                            position_scale=scale, parametrization=parametrization).eval()
    with torch.no_grad():
        dec.head.weight.zero_()
        dec.head.bias.copy_(torch.tensor([0.5, -0.25]))
    start = torch.tensor([[0.1, 0.2], [0.7, 0.4]])  # (B, 2)
    disp = dec(torch.randn(2, 16), torch.randn(2, 3, 16), torch.zeros(2, 3, dtype=torch.bool),
               start=start)  # (B, 5, 2) scaled
    assert torch.allclose(disp[:, 0], torch.tensor(first).expand(2, 2))
    raw = (disp - torch.tensor(first)) / torch.tensor(scale)  # workspace displacements
    points = start[:, None] + raw.cumsum(1)  # (B, 5, 2)
    out = torch.tensor([0.5, -0.25]) * _GAIN[parametrization]
    if parametrization == "position":  # every later point at the same absolute place
        expect = (_CENTRE + out / torch.tensor(scale)).expand(2, 4, 2)
    elif parametrization == "offset":  # every later point at the same offset from the start
        expect = start[:, None] + out / torch.tensor(scale)
    else:  # a constant scaled displacement per step
        expect = start[:, None] + (out - torch.tensor(first)) / torch.tensor(scale) \
            * torch.arange(1, 5)[None, :, None]
    assert torch.allclose(points[:, 1:], expect.expand(2, 4, 2), atol=1e-5)

def test_decoder_refuses_bad_parametrization_inputs():
    from ltlkit.neural.models.traj_decoder import TrajectoryDecoder

    with pytest.raises(ValueError, match="parametrization must be one of"):
        TrajectoryDecoder(16, 2, 1, 2, 0.0, horizon=5, parametrization="spline")  # type: ignore
    dec = TrajectoryDecoder(16, 2, 1, 2, 0.0, horizon=5, parametrization="position")
    with pytest.raises(ValueError, match="needs the start point"):
        dec(torch.randn(2, 16), torch.randn(2, 3, 16), torch.zeros(2, 3, dtype=torch.bool))


def _fit(model, batch, steps, lr=3e-3):
    opt = torch.optim.Adam(model.parameters(), lr=lr)
    losses = []
    for _ in range(steps):
        out = model(batch, batch["traj"] if isinstance(model, StagedModel) else batch["ltl_ids"])
        loss = out[1]["loss"] if isinstance(out[1], dict) else out[1]
        opt.zero_grad()
        loss.backward()
        opt.step()
        losses.append(loss.item())
    return losses


def test_models_overfit_a_batch():
    torch.manual_seed(0)
    batch = make_batch()
    ltl = _fit(InstructionToLTL(LTLConfig(**TINY), V, PAD), batch, 40)
    staged = _fit(StagedModel(StagedConfig(**TINY), V, PAD), batch, 40)
    forced = _fit(StagedModel(StagedConfig(**TINY, autoregressive=True), V, PAD), batch, 40)
    assert ltl[-1] < 0.3 * ltl[0]
    assert staged[-1] < 0.5 * staged[0]
    assert forced[-1] < 0.5 * forced[0]  # the teacher-forced loss falls too


def test_gan_step_detaches_generator_for_discriminator_and_samples_vary():
    torch.manual_seed(0)
    model = AdversarialModel(GANConfig(**TINY), 28, 4, 5)
    opt_g, opt_d = model.optimizers()
    batch = make_batch()
    fake = model.generator(batch)
    model.d_loss(fake, batch["traj"], batch).backward()
    assert all(p.grad is None for p in model.generator.parameters())
    first = [model.train_step(batch, opt_g, opt_d)["recon"] for _ in range(30)]
    assert first[-1] < first[0]
    samples = model.sample(batch, n_samples=3)
    assert samples.shape == (3, 6, 50, 2)
    assert not torch.allclose(samples[0], samples[1])
    assert opt_g.param_groups[0]["lr"] == GANConfig().lr_g
    assert opt_d.param_groups[0]["lr"] == GANConfig().lr_d


def test_gan_loss_weights_are_the_papers():
    cfg = GANConfig()
    assert (cfg.alpha, cfg.beta, cfg.gamma) == (0.3, 1.0, 0.1)


def _separable(b: int = 16) -> tuple[dict, torch.Tensor, torch.Tensor]:
    """A batch, real trajectories and fakes a discriminator can tell apart (offset by 1)."""
    batch = make_batch(b, seed=3)
    real = batch["traj"]
    return batch, real, real.flip(0) + 1.0


def test_discriminator_loss_falls_when_d_learns_separable_data():
    torch.manual_seed(0)
    model = AdversarialModel(GANConfig(**TINY, disc_dropout=0.0), 28, 4, 5)
    batch, real, fake = _separable()
    opt = torch.optim.Adam(model.discriminator.parameters(), lr=1e-2)
    losses = []
    for _ in range(40):
        loss = model.d_loss(fake, real, batch)
        opt.zero_grad()
        loss.backward()
        opt.step()
        losses.append(loss.item())
    assert losses[0] == pytest.approx(2 * float(torch.log(torch.tensor(2.0))), abs=0.1)
    assert losses[-1] < 0.5 * losses[0]
    with torch.no_grad():  # D now tells them apart: every real above every fake
        assert model.discriminator(real, batch).min() > model.discriminator(fake, batch).max()


def test_gan_losses_match_torch_reference_values_and_follow_the_discriminator():
    """Against values computed here with torch.nn.functional (not the model's expression):
    d_loss = BCE(real, 1 - smoothing) + BCE(fake, 0); adv = BCE(D(fake), 1) = -log sigmoid.
    Raising D's score for every input by c lowers adv, raises the fake term of d_loss, and
    moves the generator's total loss by exactly alpha times the change in adv."""
    import torch.nn.functional as F

    torch.manual_seed(0)
    cfg = GANConfig(**TINY, disc_dropout=0.0, label_smoothing=0.1)
    model = AdversarialModel(cfg, 28, 4, 5).double().eval()  # float64: exact differences
    batch, real, fake = _separable(8)
    batch = {k: v.double() if v.is_floating_point() else v for k, v in batch.items()}
    real, fake = real.double(), fake.double()
    bias = model.discriminator.mlp[-1].bias
    advs, totals = [], []
    for shift in (0.0, 1.0, 3.0):  # D's output bias: every score raised by the shift
        with torch.no_grad():
            bias.fill_(shift)
            lr, lf = model.discriminator(real, batch), model.discriminator(fake, batch)
            terms = model.g_losses(fake, real, batch)
            d = model.d_loss(fake, real, batch)
        want_adv = -F.logsigmoid(lf).mean()
        want_d = (-(0.9 * F.logsigmoid(lr) + 0.1 * F.logsigmoid(-lr)).mean()
                  - F.logsigmoid(-lf).mean())
        assert terms["adv"].item() == pytest.approx(want_adv.item(), rel=1e-9)
        assert d.item() == pytest.approx(want_d.item(), rel=1e-9)
        advs.append(terms["adv"].item())
        totals.append(terms["loss"].item())
    assert advs[0] > advs[1] > advs[2]  # D scoring fakes higher: the adversarial loss falls
    for i in (1, 2):  # only adv depends on D: the total moves by alpha times its change
        assert totals[i] - totals[0] == pytest.approx(cfg.alpha * (advs[i] - advs[0]),
                                                      rel=1e-9)


def test_generator_adversarial_loss_falls_when_g_trains_against_a_fixed_d():
    """The generator's gradient flows through D: a few steps on adv alone fool a fixed D."""
    torch.manual_seed(0)
    model = AdversarialModel(GANConfig(**TINY, disc_dropout=0.0, dropout=0.0), 28, 4, 5)
    batch = make_batch(8)
    for p in model.discriminator.parameters():
        p.requires_grad_(False)
    opt = torch.optim.Adam(model.generator.parameters(), lr=3e-3)
    z = model.generator.sample_noise(8)
    advs = []
    for _ in range(20):
        adv = model.g_losses(model.generator(batch, z=z), batch["traj"], batch)["adv"]
        opt.zero_grad()
        adv.backward()
        opt.step()
        advs.append(adv.item())
    assert advs[-1] < 0.7 * advs[0]


@pytest.mark.parametrize("cls, values, match", [
    (LTLConfig, {"d_model": 30, "n_heads": 4}, "divisible"),
    (LTLConfig, {"dropout": 1.5}, "dropout"),
    (LTLConfig, {"modalities": ("speech", "smell")}, "modalities"),
    (LTLConfig, {"decode": "sample"}, "decode"),
    (StagedConfig, {"horizon": 0}, "horizon"),
    (StagedConfig, {"accel_weight": -1}, "accel_weight"),
    (StagedConfig, {"endpoint_weight": -1}, "endpoint_weight"),
    (StagedConfig, {"parametrization": "spline"}, "parametrization"),
    (GANConfig, {"parametrization": "absolute"}, "parametrization"),
    (GANConfig, {"endpoint_weight": float("inf")}, "endpoint_weight"),
    (GANConfig, {"lr_d": 0}, "lr_d"),
    (GANConfig, {"disc_hidden": ()}, "disc_hidden"),
    (GANConfig, {"alpha": float("nan")}, "alpha"),
    (TrainConfig, {"epochs": 0}, "epochs"),
    (TrainConfig, {"schedule": "linear"}, "schedule"),
    (TrainConfig, {"val_fraction": 0.7}, "val_fraction"),
    (TrainConfig, {"batch_size": True}, "batch_size"),
])
def test_bad_config_values(cls, values, match):
    with pytest.raises(ConfigError, match=match):
        cls(**values)


def test_config_from_dict_names_unknown_fields():
    with pytest.raises(ConfigError, match=r"unknown field.*'dmodel'"):
        config_from_dict(LTLConfig, {"dmodel": 64})
    cfg = config_from_dict(GANConfig, {"disc_hidden": [64, 32]})
    assert cfg.disc_hidden == (64, 32)


def test_load_run_config_files(tmp_path):
    good = tmp_path / "run.yaml"
    good.write_text("model:\n  d_model: 64\ntrain:\n  epochs: 3\n")
    run = load_run_config("staged", good, overrides={"train": {"epochs": 5, "seed": None}})
    assert run.model.d_model == 64 and run.train.epochs == 5
    assert dataclasses.asdict(run.model)["n_heads"] == 4
    cases = [("bad.json", '{"model": {"d_model": 64}, "optim": {}}', "unknown field.*'optim'"),
             ("bad2.json", '{"model": {"n_heads": "four"}}', "n_heads"),
             ("bad3.json", "{not json", "invalid JSON at line 1"),
             ("bad4.yaml", "model: [1, 2", "invalid YAML at line"),
             ("bad5.json", '{"kind": "gan"}', "does not match")]
    for name, text, match in cases:
        path = tmp_path / name
        path.write_text(text)
        with pytest.raises(ConfigError, match=match):
            load_run_config("staged", path)
    with pytest.raises(ConfigError, match="cannot read"):
        load_run_config("ltl", tmp_path / "missing.yaml")
    with pytest.raises(ConfigError, match="unknown model kind"):
        load_run_config("diffusion")


def test_gan_variety_loss_reconstructs_the_best_of_k():
    torch.manual_seed(0)
    model = AdversarialModel(GANConfig(**TINY, variety_k=3), 28, 4, 5)
    batch = make_batch(4)
    fake_all, best, big = model._fakes(batch)
    assert fake_all.shape == (12, 50, 2) and best.shape == (4, 50, 2)
    assert big["traj"].shape[0] == 12
    err = (fake_all.cumsum(1) - big["traj"].cumsum(1)).pow(2).mean((1, 2)).view(4, 3)
    chosen = (best.cumsum(1) - batch["traj"].cumsum(1)).pow(2).mean((1, 2))
    assert torch.allclose(chosen, err.min(1).values)
    opt_g, opt_d = model.optimizers()
    assert set(model.train_step(batch, opt_g, opt_d)) >= {"adv", "recon", "d_loss"}


def test_first_step_is_pinned_to_the_scaled_zero_displacement():
    first = (-0.25, 0.5)
    staged = StagedModel(StagedConfig(**TINY), V, PAD, first_step=first)
    gan = AdversarialModel(GANConfig(**TINY, autoregressive=True), 28, 4, 5, first_step=first)
    batch = make_batch()
    for out in (staged.generate(batch), staged(batch, batch["traj"])[0],
                gan.sample(batch, 2)[1], gan.generator(batch, targets=batch["traj"])):
        assert torch.allclose(out[:, 0], torch.tensor(first).expand(out.shape[0], 2))
    assert "decoder.first_step" in staged.state_dict()  # saved with the weights


def test_heldout_suite_report_of_an_untrained_ltl_model_is_valid_and_consistent():
    pytest.importorskip("sentence_transformers")
    from ltlkit.grammar.tokenizer import LTLTokenizer
    from ltlkit.neural.data.tasks import KITCHEN_APS
    from ltlkit.neural.evaluation.phrasing import suite_report

    tok = LTLTokenizer(KITCHEN_APS)
    torch.manual_seed(0)
    model = InstructionToLTL(LTLConfig(**TINY, max_len=24), tok.vocab_size, tok.pad_id).eval()
    report = suite_report(model, tok, renderings=1)
    n = report["n_suite"]
    assert n == 196 and report["validity_suite"] == 1.0
    assert len(report["suite"]["errors"]) == round((1 - report["semantic_accuracy_suite"]) * n)
    assert 0 <= report["semantic_accuracy_suite_speech"] <= 1
    assert len(report["suite"]["per_task"]) == 28


def test_sequence_logprobs_match_the_teacher_forced_loss():
    model = InstructionToLTL(LTLConfig(**TINY, dropout=0.0), V, PAD).eval()
    batch = make_batch()
    ids = batch["ltl_ids"]
    with torch.no_grad():
        _, loss = model(batch, ids)
        own = model.sequence_logprobs(batch, ids, per_sample=True)  # (B,)
        cross = model.sequence_logprobs(batch, ids)  # (B, B)
    n_tokens = int((ids[:, 1:] != PAD).sum())
    assert own.shape == (6,) and cross.shape == (6, 6)
    assert torch.allclose(-own.sum() / n_tokens, loss, atol=1e-5)
    assert torch.allclose(torch.diagonal(cross), own, atol=1e-5)
    assert (own < 0).all()


def test_rerank_scores_decoder_likelihood_plus_zero_shot_prior_by_hand():
    pytest.importorskip("sentence_transformers")
    import numpy as np

    from ltlkit.grammar.tokenizer import LTLTokenizer
    from ltlkit.neural.data.embeddings import Embedder
    from ltlkit.neural.data.tasks import KITCHEN_APS, TASKS
    from ltlkit.neural.intent import IntentClassifier
    from ltlkit.neural.models.ltl_decoder import rerank_templates

    tok = LTLTokenizer(KITCHEN_APS)
    model = InstructionToLTL(LTLConfig(**TINY, max_len=24), tok.vocab_size, tok.pad_id).eval()
    torch.nn.init.zeros_(model.head.weight)
    torch.nn.init.zeros_(model.head.bias)  # uniform next-token distribution
    batch = make_batch(28)
    emb = Embedder(progress=False).encode([t.paraphrases[0] for t in TASKS])  # (28, 384)
    batch["speech"] = torch.from_numpy(emb)
    batch["has_speech"][-1] = False
    decoded = [list(tok.encode("F(apple & F(bowl & F(pot & F(pan & F sink))))"))] * 28
    templates = [list(tok.encode(t.formula)) for t in TASKS]
    out = rerank_templates(model, batch, tok, decoded)  # a valid non-template output
    # by hand: log-likelihood = -(tokens after <sos>) * log V, prior = log softmax(cos / 0.05)
    ll = -np.array([len(t) - 1 for t in templates + decoded[:1]]) * np.log(tok.vocab_size)
    prior = IntentClassifier().log_prior(emb, 0.05)
    prior[-1] = -np.log(28)
    for i, o in enumerate(out):
        scores = ll[:28] + prior[i]
        own = ll[28] - np.log(28)
        expected = decoded[0] if own > scores.max() else templates[int(np.argmax(scores))]
        assert o == expected, (i, TASKS[i].label)
    assert sum(o == templates[i] for i, o in enumerate(out)) >= 14  # the prior mostly decides
    assert decoded[0] not in out  # the long non-template output always loses here
