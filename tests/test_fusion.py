"""Context encoders, the fusion transformer and test-time ablation on synthetic batches."""
# ruff: noqa: E402  (imports follow pytest.importorskip: the file skips without torch)
from __future__ import annotations

import pytest

torch = pytest.importorskip("torch")

from _model_batch import PAD, V, make_batch

from ltlkit.errors import ConfigError, DataError
from ltlkit.neural.models.config import GANConfig, LTLConfig, StagedConfig
from ltlkit.neural.models.encoders import (
    GestureEncoder,
    HistoryEncoder,
    SceneEncoder,
    history_window,
)
from ltlkit.neural.models.fusion import FusionTransformer, drop_inputs, observed_steps
from ltlkit.neural.models.gan import AdversarialModel
from ltlkit.neural.models.ltl_decoder import InstructionToLTL
from ltlkit.neural.models.traj_decoder import StagedModel

torch.set_num_threads(2)
TINY = {"d_model": 32, "n_heads": 2}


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
    dropped = fusion.dropout_mask(present)
    assert dropped.any(1).all() and (~dropped).any()
    only = fusion.dropout_mask(present, torch.tensor([False, True, True]))
    assert only[:, 0].all() and (~only[:, 1:]).any()  # a token that is not droppable stays
    fusion.eval()
    assert torch.equal(fusion.dropout_mask(present), present)
    pooled, states, keep = fusion(torch.randn(4, 3, 32), torch.zeros(4, 3, dtype=torch.bool))
    assert torch.isfinite(pooled).all() and states.shape == (4, 4, 32) and keep[:, 0].all()
    tokens = torch.randn(4, 3, 32)
    tokens[:, 1] = float("nan")  # an absent token cannot leak, not even a NaN
    mask = torch.tensor([True, False, True]).expand(4, 3)
    assert torch.isfinite(fusion(tokens, mask)[0]).all()


def test_scene_encoder_shapes_and_any_image_size():
    enc = SceneEncoder(32, channels=8)
    assert enc(torch.rand(5, 3, 64, 64)).shape == (5, 32)  # (B, d)
    assert enc(torch.rand(2, 3, 48, 48)).shape == (2, 32)
    square = torch.zeros(2, 3, 64, 64)
    square[0, 0, 4:12, 4:12] = 1.0  # the same red square, top-left vs bottom-right
    square[1, 0, 50:58, 50:58] = 1.0
    out = enc(square)
    assert not torch.allclose(out[0], out[1], atol=1e-3)  # where things are is kept


def test_history_window_right_aligns_the_last_observed_steps():
    traj = torch.arange(1, 51, dtype=torch.float32)[None, :, None].expand(3, 50, 2)
    disp, valid = history_window(traj, torch.tensor([10, 3, 1]), 4)  # (B, 4, 2), (B, 4)
    assert disp[0, :, 0].tolist() == [7.0, 8.0, 9.0, 10.0]  # steps 6..9 (value = step + 1)
    assert valid[1].tolist() == [False, False, True, True]  # steps 1, 2 only
    assert disp[1, :, 0].tolist() == [0.0, 0.0, 2.0, 3.0]
    assert not valid[2].any() and not disp[2].any()  # H = 1: the start only
    enc = HistoryEncoder(16, 4)
    assert enc(disp, valid, torch.rand(3, 2)).shape == (3, 16)
    with pytest.raises(DataError, match="expects 4 steps"):
        enc(disp[:, :2], valid[:, :2], torch.rand(3, 2))


def test_observed_steps_defaults_and_checks():
    batch = make_batch(4)
    assert observed_steps(batch, 10).tolist() == [10] * 4  # no "observed": the default
    assert observed_steps({"start": batch["start"]}, 10).tolist() == [1] * 4  # no history
    assert observed_steps(dict(batch, observed=torch.tensor([1, 2, 3, 49])), 10, 50).tolist() \
        == [1, 2, 3, 49]
    for bad in ([0, 1, 1, 1], [1, 1, 1, 50]):
        with pytest.raises(DataError, match="observed steps"):
            observed_steps(dict(batch, observed=torch.tensor(bad)), 10, 50)
    with pytest.raises(ConfigError, match="cannot drop modality 'smell'"):
        drop_inputs(batch, ["smell"])


def _perturb(batch: dict, name: str) -> dict:
    """The batch with the values of modality ``name`` changed (its flags kept)."""
    g = torch.Generator().manual_seed(7)
    out = dict(batch)
    if name == "speech":
        out["speech"] = torch.randn(batch["speech"].shape, generator=g)
    elif name == "gesture":
        out["gesture"] = torch.randn(batch["gesture"].shape, generator=g)
        out["gesture_mask"] = torch.ones_like(batch["gesture_mask"])
    elif name == "scene":
        out["scene"] = torch.rand(batch["scene"].shape, generator=g)
    elif name == "history":
        out["traj"] = batch["traj"] + torch.randn(batch["traj"].shape, generator=g)
    elif name == "ltl":
        out["ltl_ids"] = torch.where(batch["ltl_ids"] > 2, 3 + (batch["ltl_ids"] - 2) % (V - 3),
                                     batch["ltl_ids"])
    else:  # intent
        out.update(task_id=(batch["task_id"] + 1) % 28, action_id=(batch["action_id"] + 1) % 4,
                   object_id=(batch["object_id"] + 1) % 5)
    return out


def _models():
    kw = dict(TINY, modality_dropout=0.0, dropout=0.0)
    z = torch.randn(6, 16, generator=torch.Generator().manual_seed(1))
    staged = StagedModel(StagedConfig(**kw), V, PAD).eval()
    gen = AdversarialModel(GANConfig(**kw), 28, 4, 5).generator.eval()
    ltl = InstructionToLTL(LTLConfig(**kw, modalities=("speech", "gesture", "scene", "history")),
                           V, PAD).eval()
    return {
        "staged": (staged, lambda b, d: staged.generate(b, drop_modalities=d)),
        "gan": (gen, lambda b, d: gen(b, z=z, drop_modalities=d)),
        "ltl": (ltl, lambda b, d: ltl.encode(drop_inputs(b, d))[0]),
    }


@pytest.mark.parametrize("kind, name", [
    ("staged", "speech"), ("staged", "gesture"), ("staged", "scene"), ("staged", "history"),
    ("staged", "ltl"), ("gan", "speech"), ("gan", "scene"), ("gan", "history"),
    ("gan", "intent"), ("ltl", "gesture"), ("ltl", "scene"), ("ltl", "history"),
])
def test_ablation_really_drops_the_modality(kind, name):
    """With ``drop_modalities`` the output does not depend on that modality's values at all
    (while without it, it does: the modality is read)."""
    torch.manual_seed(0)
    _, run = _models()[kind]
    batch = make_batch(scene=True)
    batch["has_gesture"][:] = True
    other = _perturb(batch, name)
    with torch.no_grad():
        kept, kept_other = run(batch, ()), run(other, ())
        dropped, dropped_other = run(batch, (name,)), run(other, (name,))
    assert not torch.allclose(kept, kept_other, atol=1e-5)
    assert torch.allclose(dropped, dropped_other, atol=1e-6)
    assert not torch.allclose(kept, dropped, atol=1e-5)


def test_missing_scene_keys_mean_no_scene_and_bad_names_are_refused():
    torch.manual_seed(0)
    models = _models()
    batch = make_batch(scene=True)
    absent = dict(batch, has_scene=torch.zeros(6, dtype=torch.bool))
    today = {k: v for k, v in batch.items() if k not in ("scene", "has_scene")}
    for _, run in models.values():
        with torch.no_grad():
            assert torch.allclose(run(absent, ()), run(today, ()), atol=1e-6)
    staged = models["staged"][0]
    with pytest.raises(ConfigError, match="cannot drop modality 'intent'"):
        staged.generate(batch, drop_modalities=("intent",))
