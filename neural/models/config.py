"""Configuration of the neural models and their training: one frozen dataclass per model.

Every default carries a comment saying what it is and why it has that value (minGPT's
``GPTConfig`` style). Configs load from JSON or YAML with :func:`load_run_config`; an unknown or
invalid field raises :class:`~ltlkit.errors.ConfigError` naming it. A config file looks like::

    model: {d_model: 64, decoder_layers: 2}
    train: {epochs: 20, batch_size: 32}

Neither section is required; fields left out keep their defaults. This module does not import
torch.
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

from ltlkit import _io
from ltlkit.errors import ConfigError

__all__ = [
    "CONTEXT_MODALITIES",
    "MODEL_CONFIGS",
    "GANConfig",
    "InputConfig",
    "LTLConfig",
    "ModelKind",
    "RunConfig",
    "StagedConfig",
    "TrainConfig",
    "TrajectoryConfig",
    "config_from_dict",
    "load_run_config",
]

ModelKind = Literal["ltl", "staged", "gan"]
# the context modalities every model can read besides its own LTL tokens / symbolic intent
CONTEXT_MODALITIES = ("speech", "gesture", "scene", "history")
_PARAMETRIZATIONS = ("displacement", "offset", "position")


def _check_positive(obj: object, *names: str) -> None:
    for name in names:
        value = getattr(obj, name)
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not value > 0:
            raise ConfigError(f"{type(obj).__name__}.{name} must be a positive number, "
                              f"got {value!r}")


def _check_int(obj: object, *names: str) -> None:
    for name in names:
        value = getattr(obj, name)
        if isinstance(value, bool) or not isinstance(value, int) or value < 1:
            raise ConfigError(f"{type(obj).__name__}.{name} must be an integer >= 1, "
                              f"got {value!r}")


def _check_unit(obj: object, *names: str) -> None:
    for name in names:
        value = getattr(obj, name)
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not 0 <= value < 1:
            raise ConfigError(f"{type(obj).__name__}.{name} must be in [0, 1), got {value!r}")


def _check_weights(obj: object, *names: str) -> None:
    for name in names:
        value = getattr(obj, name)
        if isinstance(value, bool) or not isinstance(value, (int, float)) or value < 0 \
                or not math.isfinite(value):
            raise ConfigError(f"{type(obj).__name__}.{name} must be a finite number >= 0, "
                              f"got {value!r}")


def _check_heads(obj: Any) -> None:
    _check_int(obj, "d_model", "n_heads")
    if obj.d_model % obj.n_heads:
        raise ConfigError(f"{type(obj).__name__}.d_model ({obj.d_model}) must be divisible by "
                          f"n_heads ({obj.n_heads})")


@dataclass(frozen=True)
class InputConfig:
    """What the context encoders read (shared by the three model configs, see encoders.py)."""

    speech_dim: int = 384  # sentence-embedding size (all-MiniLM-L6-v2 gives 384)
    gesture_frames: int = 30  # gesture frames after padding/truncation (paper: 30)
    gesture_joints: int = 18  # body keypoints per frame (paper: 18)
    gesture_channels: int = 3  # x, y, confidence per joint
    gesture_layers: int = 1  # temporal transformer layers in the gesture encoder
    scene_channels: int = 16  # width of the scene CNN's first stage (then 2x, trained from scratch)
    # H, observed history steps (the start included) where the batch has no "observed": the
    # decoders predict the other 50 - H steps, the history encoder reads the last H
    observed: int = 10
    modalities: tuple[str, ...] = CONTEXT_MODALITIES  # context encoders that feed the fusion
    modality_dropout: float = 0.1  # training-time chance to mask a present context modality

    def __post_init__(self) -> None:
        _check_int(self, "speech_dim", "gesture_frames", "gesture_joints", "gesture_channels",
                   "gesture_layers", "scene_channels", "observed")
        _check_unit(self, "modality_dropout")
        mods = tuple(self.modalities)
        bad = [m for m in mods if m not in CONTEXT_MODALITIES]
        if bad or len(set(mods)) != len(mods):
            raise ConfigError(f"{type(self).__name__}.modalities must be distinct names of "
                              f"{CONTEXT_MODALITIES}, got {mods!r}")
        object.__setattr__(self, "modalities", mods)


@dataclass(frozen=True)
class LTLConfig(InputConfig):
    """Instruction → LTL: modality encoders, fusion transformer and an autoregressive decoder."""

    d_model: int = 128  # latent size of every encoder, the fusion and the decoder
    n_heads: int = 4  # attention heads (d_model must divide evenly)
    fusion_layers: int = 2  # the paper's 2-layer fusion transformer encoder
    decoder_layers: int = 2  # transformer decoder layers over LTL tokens
    ffn_mult: int = 2  # feed-forward width = ffn_mult * d_model
    dropout: float = 0.1  # dropout inside every transformer layer
    # speech plus what resolves referential utterances ("put it there"): pointing and the scene
    modalities: tuple[str, ...] = ("speech", "gesture", "scene")
    max_len: int = 48  # longest LTL token sequence decoded, <sos> and <eos> included
    label_smoothing: float = 0.0  # cross-entropy label smoothing on LTL tokens
    lr: float = 1e-3  # Adam(W) learning rate
    weight_decay: float = 0.01  # AdamW weight decay
    grad_clip: float = 1.0  # max gradient norm
    # inference: "greedy" or "beam" grammar-constrained search, or "rerank": the greedy output
    # and every task template scored by the decoder times the zero-shot intent prior
    decode: Literal["greedy", "beam", "rerank"] = "rerank"
    beam_size: int = 4  # beams when decode == "beam"
    prior_temperature: float = 0.05  # "rerank": prior = softmax(cosine / T), the classifier's T

    def __post_init__(self) -> None:
        super().__post_init__()
        _check_heads(self)
        if not self.modalities:
            raise ConfigError("LTLConfig.modalities must name at least one modality")
        _check_int(self, "fusion_layers", "decoder_layers", "ffn_mult", "max_len", "beam_size")
        _check_unit(self, "dropout", "label_smoothing")
        _check_positive(self, "lr", "grad_clip", "prior_temperature")
        _check_weights(self, "weight_decay")
        if self.decode not in ("greedy", "beam", "rerank"):
            raise ConfigError(f"LTLConfig.decode must be 'greedy', 'beam' or 'rerank', "
                              f"got {self.decode!r}")


@dataclass(frozen=True)
class TrajectoryConfig(InputConfig):
    """What the staged decoder and the generator share: the autoregressive trajectory decoder.

    Both decode the 50 - H steps after the observed history one relative displacement at a
    time (teacher forcing in training), conditioned on the fusion of the context modalities
    and the LTL tokens (staged) or the symbolic intent (generator). Reconstruction
    ``L_recon`` = position MSE + ``endpoint_weight`` · final-position MSE, consistency
    ``L_consistency`` = velocity + acceleration (smoothness) MSE, on the predicted steps.
    """

    d_model: int = 96  # latent size of the encoders, the fusion and the decoder
    n_heads: int = 4  # attention heads
    fusion_layers: int = 2  # the paper's 2-layer fusion transformer encoder
    decoder_layers: int = 2  # causal transformer decoder layers over the 50 steps
    ffn_mult: int = 2  # feed-forward width = ffn_mult * d_model
    dropout: float = 0.05  # dropout inside every transformer layer
    horizon: int = 50  # steps of the whole trajectory, observed ones included (paper: 50)
    # training-time chance that a row observes its start only (H = 1), so that the model also
    # generates from a start point alone (ltlkit generate and the demo have no history)
    history_dropout: float = 0.1
    # what the head predicts at each step: "displacement" (the paper's relative motion),
    # "offset" (position relative to the start) or "position" (absolute, the ablation of the
    # earlier one-shot heads); always differenced into displacements
    parametrization: Literal["displacement", "offset", "position"] = "displacement"
    # training passes that feed the decoder its own teacher-forced output (parallel scheduled
    # sampling); 0 = pure teacher forcing, which learns to copy the last displacement and
    # drifts at inference (synthetic scene task, tiny model: 0.8-1.0x the constant-velocity
    # ADE with 0 passes, 0.10-0.12x with 2; each pass costs one forward without gradients)
    rollout_passes: int = 2
    beta: float = 1.0  # weight of L_recon (paper: 1.0)
    gamma: float = 0.1  # weight of L_consistency (paper: 0.1)
    endpoint_weight: float = 1.0  # final-position MSE inside L_recon (what FDE measures)
    # weight of L_spec, the differentiable satisfaction surrogate of each sample's formula in
    # its own layout (mean hinge max(0, spec_margin - robustness), workspace units); a small
    # default (ltlkit.neural.evaluation.surrogate); 0 turns it off. Default GAN on val (issue
    # 14, round 2): weight 1 with margin 0.03 gave 8.3% raw satisfaction against 21.3% and
    # 12.2% for two seeds of these defaults, so they stay
    spec_weight: float = 0.5
    spec_margin: float = 0.01  # robustness asked for (inside by 1 cm; demonstrations: median 3 mm)
    spec_temperature: float = 0.005  # the surrogate's soft min/max temperature
    # grounded proposition tokens: each region of the formula's propositions in the sample's
    # own layout (centroid - start, half-extents, polarity; neural/data/grounding.py) as a
    # fusion token, so samples go where this layout has things, not where training layouts
    # usually had them. A run saved before this field existed loads with it False
    grounding: bool = True
    # a pointer head (needs grounding): each decoded step attends over the region tokens and
    # moves g * sum_r alpha_r (centroid_r - position) with a gate g in (0, 1), the head's
    # displacement a residual on it, so "go into region r" is one attention weight and the
    # gate near 1, the centroids exact (traj_decoder.py). A run saved before this field
    # existed loads with it False
    pointer: bool = False
    grad_clip: float = 1.0  # max gradient norm

    def __post_init__(self) -> None:
        super().__post_init__()
        _check_heads(self)
        _check_int(self, "fusion_layers", "decoder_layers", "ffn_mult", "horizon")
        _check_unit(self, "dropout", "history_dropout")
        _check_positive(self, "grad_clip")
        _check_weights(self, "beta", "gamma", "endpoint_weight", "spec_weight", "spec_margin",
                       "spec_temperature")
        if isinstance(self.rollout_passes, bool) or not isinstance(self.rollout_passes, int) \
                or self.rollout_passes < 0:
            raise ConfigError(f"{type(self).__name__}.rollout_passes must be an integer >= 0, "
                              f"got {self.rollout_passes!r}")
        if self.observed >= self.horizon:
            raise ConfigError(f"{type(self).__name__}.observed ({self.observed}) must be below "
                              f"horizon ({self.horizon}): at least one step is predicted")
        for name in ("grounding", "pointer"):
            if not isinstance(getattr(self, name), bool):
                raise ConfigError(f"{type(self).__name__}.{name} must be true or false, "
                                  f"got {getattr(self, name)!r}")
        if self.pointer and not self.grounding:
            raise ConfigError(f"{type(self).__name__}.pointer needs grounding: it points at "
                              "the grounded region tokens")
        if self.parametrization not in _PARAMETRIZATIONS:
            raise ConfigError(f"{type(self).__name__}.parametrization must be one of "
                              f"{_PARAMETRIZATIONS}, got {self.parametrization!r}")


@dataclass(frozen=True)
class StagedConfig(TrajectoryConfig):
    """Staged LTL → trajectory decoder: ``L = β·L_recon + γ·L_consistency`` (no adversary)."""

    ltl_layers: int = 2  # transformer encoder layers over LTL tokens before pooling
    max_ltl_len: int = 48  # longest LTL token sequence the encoder reads
    lr: float = 1e-3  # AdamW learning rate
    weight_decay: float = 0.01  # AdamW weight decay

    def __post_init__(self) -> None:
        super().__post_init__()
        _check_int(self, "ltl_layers", "max_ltl_len")
        _check_positive(self, "lr")
        _check_weights(self, "weight_decay")


@dataclass(frozen=True)
class GANConfig(TrajectoryConfig):
    """Direct (adversarial) generator from symbolic intent + context + noise, MLP discriminator.

    Generator loss: the paper's ``alpha`` · adversarial + ``beta`` · reconstruction + ``gamma`` ·
    consistency; with ``variety_k`` > 1 the reconstruction is taken on the best of k samples
    per condition (Social GAN's variety loss; training cost grows k-fold).
    """

    noise_dim: int = 16  # latent noise z ~ N(0, I) per sample
    noise_scale: float = 1.0  # std of z at inference (0 gives the deterministic mean sample)
    disc_hidden: tuple[int, ...] = (256, 128)  # MLP discriminator hidden widths
    disc_dropout: float = 0.2  # dropout in the discriminator
    conditional_disc: bool = True  # the discriminator also sees the intent and start
    alpha: float = 0.3  # weight of the adversarial term in L_G (paper: 0.3)
    lr_g: float = 2e-3  # generator Adam learning rate (paper: 1e-4; higher converges in budget)
    lr_d: float = 1e-4  # discriminator Adam learning rate (paper: 1e-4, also mentions 2e-4)
    adam_betas: tuple[float, float] = (0.5, 0.999)  # Adam betas usual for GANs
    d_steps: int = 1  # discriminator updates per generator update
    label_smoothing: float = 0.1  # real label = 1 - label_smoothing in the D loss
    # > 1: reconstruction on the best of k samples (Social GAN's variety loss), so the noise
    # spreads samples over what the inputs leave open instead of collapsing onto the mean
    variety_k: int = 2
    # L_spec on samples decoded step by step from the start alone (as generate draws them,
    # with gradients through the whole rollout) instead of on the teacher-forced fakes;
    # each training step then costs one more free-running decoding
    spec_free: bool = False
    # weight of L_reach (neural/models/grounding.py reach_loss) on one sample per row decoded
    # step by step from the start alone, as generate draws them: the squared closest approach
    # (scaled units, like the position MSE) to each goal region in the formula's order, plus
    # the squared depth inside avoided regions. Raw samples that miss their formula mostly
    # never enter its first goal and stop a few cm short (benchmarks/generate_diagnose.py);
    # 0 turns it off. A run saved before this field existed loads with it 0. Default 3
    # (issue 14, sixth pass; the highest mean over seeds on val, 40 episodes x 16 samples):
    # default-size runs gave 70.2% / 47.2% raw satisfaction at 3 (seeds 0, 1), 63.6% / 55.5% /
    # 53.4% at 2 with reach_margin 0.03 (seeds 0-2), 53.3% / 46.9% at 1 and 28.9% / 16.2% at
    # 0 (seeds 0, 2), for about 3x the training time of 0 and a larger ADE to the
    # demonstrations (generator outputs 0.17-0.18 at 3, 0.11 at 1, 0.07 at 0); the demo's
    # fast GAN keeps 0
    reach_weight: float = 3.0
    reach_margin: float = 0.01  # goal boxes shrunk by this much (workspace units) for L_reach

    def __post_init__(self) -> None:
        super().__post_init__()
        _check_int(self, "noise_dim", "d_steps", "variety_k")
        _check_weights(self, "reach_weight", "reach_margin")
        if not isinstance(self.spec_free, bool):
            raise ConfigError(f"GANConfig.spec_free must be true or false, "
                              f"got {self.spec_free!r}")
        _check_unit(self, "disc_dropout", "label_smoothing")
        _check_positive(self, "lr_g", "lr_d")
        _check_weights(self, "alpha", "noise_scale")
        hidden = tuple(self.disc_hidden)
        if not hidden or any(isinstance(h, bool) or not isinstance(h, int) or h < 1
                             for h in hidden):
            raise ConfigError(f"GANConfig.disc_hidden must be positive integers, got {hidden!r}")
        betas = tuple(self.adam_betas)
        if len(betas) != 2 or not all(0 <= b < 1 for b in betas):
            raise ConfigError(f"GANConfig.adam_betas must be two numbers in [0, 1), "
                              f"got {betas!r}")
        object.__setattr__(self, "disc_hidden", hidden)
        object.__setattr__(self, "adam_betas", betas)


@dataclass(frozen=True)
class TrainConfig:
    """The training loop and its data: shared by the three model kinds."""

    epochs: int = 30  # passes over the training split
    batch_size: int = 32  # samples per optimizer step
    n_samples: int = 1500  # size of the generated kitchen dataset (train + val + test)
    val_fraction: float = 0.1  # share of the dataset held out for per-epoch validation
    test_fraction: float = 0.15  # share held out for the final test
    participants: int = 20  # synthetic speakers, split by speaker into train / val / test
    data_seed: int = 0  # seed of KitchenDataset.build
    seed: int = 0  # seed of weights, dropout, noise and shuffling
    schedule: Literal["cosine", "step", "none"] = "cosine"  # learning-rate schedule per epoch
    warmup_epochs: int = 1  # linear warm-up before the schedule (0 for none)
    min_lr_ratio: float = 0.05  # the cosine schedule ends at min_lr_ratio * lr
    num_threads: int = 2  # torch intra-op threads (the project's CPU budget)
    # samples per condition for the GAN's test metrics: the mean over them and the best of
    # them (K of best-of-K, minADE_K; 20 as in Social GAN's minADE_20)
    eval_samples: int = 20
    plot: bool = True  # write loss / ADE-FDE / trajectory plots into the run directory
    n_plot: int = 6  # test trajectories drawn over the workspace

    def __post_init__(self) -> None:
        _check_int(self, "epochs", "batch_size", "n_samples", "num_threads", "eval_samples",
                   "n_plot", "participants")
        if self.participants < 3:
            raise ConfigError(f"TrainConfig.participants must be >= 3 (one per split), "
                              f"got {self.participants}")
        for name in ("val_fraction", "test_fraction"):
            value = getattr(self, name)
            if not isinstance(value, (int, float)) or not 0 < value < 0.5:
                raise ConfigError(f"TrainConfig.{name} must be in (0, 0.5), got {value!r}")
        if self.schedule not in ("cosine", "step", "none"):
            raise ConfigError(f"TrainConfig.schedule must be 'cosine', 'step' or 'none', "
                              f"got {self.schedule!r}")
        if isinstance(self.warmup_epochs, bool) or not isinstance(self.warmup_epochs, int) \
                or self.warmup_epochs < 0:
            raise ConfigError(f"TrainConfig.warmup_epochs must be an integer >= 0, "
                              f"got {self.warmup_epochs!r}")
        _check_unit(self, "min_lr_ratio")


MODEL_CONFIGS: dict[str, type] = {"ltl": LTLConfig, "staged": StagedConfig, "gan": GANConfig}


@dataclass(frozen=True)
class RunConfig:
    """What one ``ltlkit train`` run needs: the model kind, its config and the training config."""

    kind: ModelKind
    model: Any  # LTLConfig | StagedConfig | GANConfig matching ``kind``
    train: TrainConfig = field(default_factory=TrainConfig)

    def __post_init__(self) -> None:
        if self.kind not in MODEL_CONFIGS:
            raise ConfigError(f"unknown model kind {self.kind!r}; expected one of "
                              f"{sorted(MODEL_CONFIGS)}")
        if not isinstance(self.model, MODEL_CONFIGS[self.kind]):
            raise ConfigError(f"RunConfig.model must be a {MODEL_CONFIGS[self.kind].__name__} "
                              f"for kind {self.kind!r}")

    def to_dict(self) -> dict[str, Any]:
        """Plain JSON-ready dict: ``{"kind", "model", "train"}``."""
        return {"kind": self.kind, "model": dataclasses.asdict(self.model),
                "train": dataclasses.asdict(self.train)}

    @classmethod
    def from_dict(cls, data: dict[str, Any], *, where: str = "config") -> RunConfig:
        """Inverse of :meth:`to_dict`; unknown fields raise ConfigError."""
        _no_unknown(data, {"kind", "model", "train"}, where)
        kind = data.get("kind")
        if kind not in MODEL_CONFIGS:
            raise ConfigError(f"{where}: unknown model kind {kind!r}; expected one of "
                              f"{sorted(MODEL_CONFIGS)}")
        model = config_from_dict(MODEL_CONFIGS[kind], data.get("model") or {},
                                 where=f"{where}: model")
        train = config_from_dict(TrainConfig, data.get("train") or {}, where=f"{where}: train")
        return cls(kind=kind, model=model, train=train)


def _no_unknown(data: Any, allowed: set[str], where: str) -> None:
    if not isinstance(data, dict):
        raise ConfigError(f"{where}: expected a mapping, got {type(data).__name__}")
    unknown = sorted(set(data) - allowed)
    if unknown:
        raise ConfigError(f"{where}: unknown field(s) {', '.join(map(repr, unknown))}; "
                          f"valid fields are {', '.join(sorted(allowed))}")


def config_from_dict(cls: type, data: dict[str, Any], *, where: str = "config") -> Any:
    """Build the dataclass ``cls`` from ``data``; unknown or invalid fields raise ConfigError."""
    names = {f.name for f in dataclasses.fields(cls)}
    _no_unknown(data, names, where)
    values = {k: tuple(v) if isinstance(v, list) else v for k, v in data.items()}
    try:
        return cls(**values)
    except ConfigError as exc:
        raise ConfigError(f"{where}: {exc}") from None
    except TypeError as exc:  # e.g. a comparison of a str with a number in validation
        raise ConfigError(f"{where}: invalid value ({exc})") from None


def load_run_config(kind: str, path: str | Path | None = None, *,
                    overrides: dict[str, dict[str, Any]] | None = None) -> RunConfig:
    """The run config for ``kind``: defaults, then the file at ``path``, then ``overrides``.

    ``path`` is JSON (``.json``) or YAML (anything else); ``overrides`` maps a section
    (``"model"`` or ``"train"``) to field values, e.g. ``{"train": {"epochs": 3}}``.
    """
    if kind not in MODEL_CONFIGS:
        raise ConfigError(f"unknown model kind {kind!r}; expected one of {sorted(MODEL_CONFIGS)}")
    data: dict[str, Any] = {}
    where = "config"
    if path is not None:
        where = str(path)
        data = _read_file(Path(path))
        _no_unknown(data, {"model", "train", "kind"}, where)
        if data.get("kind", kind) != kind:
            raise ConfigError(f"{where}: kind {data['kind']!r} does not match {kind!r}")
    sections = {s: dict(data.get(s) or {}) for s in ("model", "train")}
    for section, values in (overrides or {}).items():
        sections[section].update({k: v for k, v in values.items() if v is not None})
    return RunConfig.from_dict({"kind": kind, **sections}, where=where)


def _read_file(path: Path) -> dict[str, Any]:
    try:
        text = path.read_text()
    except OSError as exc:
        raise ConfigError(f"cannot read config {path}: {exc.strerror}") from None
    try:  # both refuse a key given twice; YAML also refuses aliases
        data = (_io.loads_json(text, ConfigError) if path.suffix.lower() == ".json"
                else _io.loads_yaml(text, ConfigError))
    except ConfigError as exc:
        raise ConfigError(f"{path}: {exc}") from None
    return data if data is not None else {}
