"""Models on synthetic tensors that follow the batch dict contract: shapes, masks, learning."""
# ruff: noqa: E402  (imports follow pytest.importorskip: the file skips without torch)
from __future__ import annotations

import dataclasses

import pytest

torch = pytest.importorskip("torch")

from _model_batch import PAD, V, make_batch

from ltlkit.errors import ConfigError
from ltlkit.neural.models.config import (
    GANConfig,
    LTLConfig,
    StagedConfig,
    TrainConfig,
    config_from_dict,
    load_run_config,
)
from ltlkit.neural.models.gan import AdversarialModel
from ltlkit.neural.models.ltl_decoder import InstructionToLTL
from ltlkit.neural.models.traj_decoder import StagedModel, TrajectoryDecoder, trajectory_loss

torch.set_num_threads(2)
TINY = {"d_model": 32, "n_heads": 2}
H = 10  # the configs' default observed history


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


@pytest.mark.parametrize("passes", [0, 2])
def test_teacher_forcing_is_causal(passes):
    """The prediction at step t reads the targets before t only: changing the targets from
    step k on leaves steps 0..k as they were. With r rollout passes step t is decoded from the
    truth before t - r (parallel scheduled sampling), so the change shows first at k + 1 + r."""
    torch.manual_seed(0)
    cfg = StagedConfig(**TINY, rollout_passes=passes)
    model = StagedModel(cfg, V, PAD).eval()
    batch = make_batch(observed=[10, 10, 4, 1, 10, 20])
    k = 25
    changed = batch["traj"].clone()
    changed[:, k:] += torch.randn(6, 50 - k, 2)
    with torch.no_grad():
        pred, losses = model(batch, batch["traj"])
        other, _ = model(batch, changed)
    assert pred.shape == (6, 50, 2)
    assert set(losses) == {"recon", "endpoint", "velocity", "accel", "consistency", "loss"}
    first = k + 1 + passes  # the first step that reads a changed target
    assert torch.equal(pred[:, :first], other[:, :first])
    assert (pred[:, first] - other[:, first]).abs().max() > 1e-6


def test_autoregressive_decoding_continues_the_observed_history():
    """generate() and sample() give all 50 steps: the first H are the observed ones (step 0 is
    no motion), the rest decoded step by step without reading any target after H."""
    torch.manual_seed(0)
    observed = [10, 10, 4, 1, 10, 20]
    batch = make_batch(observed=observed, scene=True)
    first = (0.0, 0.0)
    staged = StagedModel(StagedConfig(**TINY), V, PAD, first_step=first)
    gan = AdversarialModel(GANConfig(**TINY), 28, 4, 5, first_step=first)
    future = dict(batch, traj=batch["traj"].clone())
    for i, h in enumerate(observed):
        future["traj"][i, h:] = 100.0  # the future is never read
    outs = [staged.generate(batch), staged.generate(future),
            gan.sample(batch, 3, torch.Generator().manual_seed(0)),
            gan.sample(future, 3, torch.Generator().manual_seed(0))]
    assert outs[0].shape == (6, 50, 2) and outs[2].shape == (3, 6, 50, 2)
    assert torch.allclose(outs[0], outs[1]) and torch.allclose(outs[2], outs[3])
    assert not torch.allclose(outs[2][0], outs[2][1])  # noise gives different samples
    for out in (outs[0], *outs[2]):
        for i, h in enumerate(observed):
            assert torch.equal(out[i, 1:h], batch["traj"][i, 1:h])
            assert torch.equal(out[i, 0], torch.zeros(2))
    assert staged.training  # generate() restores the mode
    start_only = {k: v for k, v in batch.items() if k not in ("traj", "observed")}
    assert staged.generate(start_only).shape == (6, 50, 2)  # no history: H = 1


def test_teacher_forcing_on_its_own_output_reproduces_autoregressive_decoding():
    """generate() feeds back its own displacements one step at a time; teacher forcing with
    those displacements as targets must give the same trajectory in one pass."""
    torch.manual_seed(0)
    model = StagedModel(StagedConfig(**TINY), V, PAD)
    batch = make_batch()
    gen = model.generate(batch)  # (B, T, 2), eval mode inside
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
    scored = trajectory_loss(pred, target, observed=torch.tensor([1]))  # step 0 observed
    assert scored["velocity"].item() == 0.0 and scored["recon"].item() == pytest.approx(0.5)
    assert scored["accel"].item() == pytest.approx(0.5 / 2)  # 0 -> 1 still scored (step 1)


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
    from ltlkit.neural.models.traj_decoder import _CENTRE, _GAIN

    first, scale = (-0.1, 0.2), (4.0, 8.0)
    dec = TrajectoryDecoder(16, 2, 1, 2, 0.0, horizon=5, first_step=first,
                            position_scale=scale, parametrization=parametrization).eval()
    with torch.no_grad():
        dec.head.weight.zero_()
        dec.head.bias.copy_(torch.tensor([0.5, -0.25]))
    start = torch.tensor([[0.1, 0.2], [0.7, 0.4]])  # (B, 2)
    disp = dec(torch.randn(2, 16), torch.randn(2, 3, 16), torch.zeros(2, 3, dtype=torch.bool),
               start=start, observed=torch.ones(2, dtype=torch.long))  # (B, 5, 2) scaled
    assert torch.allclose(disp[:, 0], torch.tensor(first).expand(2, 2))
    points = dec.positions(disp, start)  # (B, 5, 2)
    out = torch.tensor([0.5, -0.25]) * _GAIN[parametrization]
    if parametrization == "position":  # every later point at the same absolute place
        expect = (_CENTRE + out / torch.tensor(scale)).expand(2, 4, 2)
    elif parametrization == "offset":  # every later point at the same offset from the start
        expect = start[:, None] + out / torch.tensor(scale)
    else:  # a constant scaled displacement per step
        expect = start[:, None] + (out - torch.tensor(first)) / torch.tensor(scale) \
            * torch.arange(1, 5)[None, :, None]
    assert torch.allclose(points[:, 1:], expect.expand(2, 4, 2), atol=1e-5)
    assert torch.allclose(points[:, 0], start)


def test_decoder_refuses_bad_parametrization_inputs():
    with pytest.raises(ValueError, match="parametrization must be one of"):
        TrajectoryDecoder(16, 2, 1, 2, 0.0, horizon=5, parametrization="spline")  # type: ignore
    dec = TrajectoryDecoder(16, 2, 1, 2, 0.0, horizon=5)
    with pytest.raises(ValueError, match="teacher forcing needs the target"):
        dec(torch.randn(2, 16), torch.randn(2, 3, 16), torch.zeros(2, 3, dtype=torch.bool),
            start=torch.rand(2, 2), observed=torch.ones(2, dtype=torch.long),
            teacher_forcing=True)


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
    batch = make_batch(scene=True)
    ltl = _fit(InstructionToLTL(LTLConfig(**TINY), V, PAD), batch, 40)
    staged = _fit(StagedModel(StagedConfig(**TINY, history_dropout=0.0), V, PAD), batch, 40)
    assert ltl[-1] < 0.3 * ltl[0]
    assert staged[-1] < 0.5 * staged[0]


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
    """The generator's gradient flows through D: steps on adv alone start to fool a fixed D."""
    torch.manual_seed(0)
    cfg = GANConfig(**TINY, disc_dropout=0.0, dropout=0.0, history_dropout=0.0)
    model = AdversarialModel(cfg, 28, 4, 5)
    batch = make_batch(8)
    for p in model.discriminator.parameters():
        p.requires_grad_(False)
    opt = torch.optim.Adam(model.generator.parameters(), lr=3e-3)
    z = model.generator.sample_noise(8)
    advs = []
    for _ in range(30):
        fake = model.generator(batch, z=z, targets=batch["traj"])  # teacher forcing
        adv = model.g_losses(fake, batch["traj"], batch)["adv"]
        opt.zero_grad()
        adv.backward()
        opt.step()
        advs.append(adv.item())
    assert advs[-1] < advs[0] - 0.03  # only the 40 predicted steps can move
    grad = model.generator.decoder.head.weight.grad
    assert grad is not None and grad.abs().sum() > 0


@pytest.mark.parametrize("cls, values, match", [
    (LTLConfig, {"d_model": 30, "n_heads": 4}, "divisible"),
    (LTLConfig, {"dropout": 1.5}, "dropout"),
    (LTLConfig, {"modalities": ("speech", "smell")}, "modalities"),
    (LTLConfig, {"decode": "sample"}, "decode"),
    (StagedConfig, {"horizon": 0}, "horizon"),
    (StagedConfig, {"gamma": -1}, "gamma"),
    (StagedConfig, {"rollout_passes": -1}, "rollout_passes"),
    (StagedConfig, {"observed": 50}, "observed"),
    (StagedConfig, {"modalities": ("speech", "speech")}, "modalities"),
    (GANConfig, {"modalities": ("intent",)}, "modalities"),
    (GANConfig, {"history_dropout": 1.0}, "history_dropout"),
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
             ("bad3.json", "{not json", "invalid JSON"),
             ("bad4.yaml", "model: [1, 2", "invalid YAML"),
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
    fake_all, best, big, observed = model._fakes(batch)
    assert observed.shape == (4,)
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
    gan = AdversarialModel(GANConfig(**TINY), 28, 4, 5, first_step=first)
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
