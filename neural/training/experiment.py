"""One training run end to end: data, model, :class:`Trainer`, test, files and plots.

A run folder holds ``config.json`` (the :class:`RunConfig`), ``meta.json`` (vocabulary, id
tables, bounds, timings), ``scaler.json`` (the fitted :class:`TrajectoryScaler`),
``metrics.csv``, ``checkpoint.pt`` (resumable), ``model.safetensors`` (final weights, tensors
only), ``test.json`` and the plots. :func:`build_model` rebuilds a model from those files.
"""
from __future__ import annotations

import dataclasses
import json
import logging
import time
from pathlib import Path
from typing import Any

import numpy as np

from ltlkit import _io
from ltlkit._io import atomic_path, atomic_write
from ltlkit.errors import CheckpointError
from ltlkit.neural.models.config import RunConfig

__all__ = [
    "CONVENTION",
    "FAST_OVERRIDES",
    "LTL_FORMAT",
    "TRAJ_FORMAT",
    "build_model",
    "load_weights",
    "read_run",
    "retest_run",
    "run_is_current",
    "save_weights",
    "train_run",
    "trajectory_meta",
]

log = logging.getLogger(__name__)

# versions of the models' weights and meta; read_run (so build_model, the loaders and the demo's
# cache) refuses a run of another version with a CheckpointError that says to retrain it.
# trajectory models: 2 = parametrization and position_scale; 3 = autoregressive decoding of the
# steps after an observed history, context encoders (speech, gesture, scene, history)
TRAJ_FORMAT = 3
# instruction -> LTL: 2 = the context encoders shared with the trajectory models (scene)
LTL_FORMAT = 2

CONVENTION = ("ADE/FDE in normalized workspace coordinates; 'ade'/'fde' = mean over steps, "
              "samples and conditions; 'ade_best'/'fde_best' = best of K samples per condition")

# The demo's quick settings: a small model and few epochs. The fast generator trains in about
# 75 s on 2 busy cores (12 epochs; no dropout: its Bernoulli masks cost a sixth of a step, and
# 20 epochs with dropout took 165 s for a test ADE of 0.076 instead of 0.084).
FAST_OVERRIDES: dict[str, dict[str, dict[str, Any]]] = {
    "ltl": {"model": {"d_model": 96, "lr": 2e-3},
            "train": {"epochs": 20, "n_samples": 900, "participants": 10, "batch_size": 16}},
    "staged": {"model": {"d_model": 64, "ltl_layers": 1, "decoder_layers": 2, "lr": 2e-3,
                         "dropout": 0.0},
               "train": {"epochs": 12, "n_samples": 600, "participants": 8,
                         "batch_size": 16}},
    # spec_weight 0 chosen on the fast run's 40 validation episodes (benchmarks/generate.py
    # --split val, grounded tokens on): raw samples satisfying their formula 4.3% at 0, 0.9%
    # at 0.5, 0.0% at 2 (L_spec on teacher-forced fakes does not carry over to 12 epochs)
    # reach_weight 0: the fast GAN is the demo's, trained on first use (L_reach triples
    # training; at these settings it gave 24.1% / 10.5% raw satisfaction on val, seeds 0 / 1)
    "gan": {"model": {"d_model": 64, "decoder_layers": 2, "lr_g": 2e-3, "variety_k": 1,
                      "dropout": 0.0, "spec_weight": 0.0, "reach_weight": 0.0},
            "train": {"epochs": 12, "n_samples": 600, "participants": 8,
                      "batch_size": 16}},
}


def _write_json(path: Path, doc: Any) -> None:
    text = json.dumps(doc, indent=2, sort_keys=True, default=str) + "\n"
    atomic_write(path, text, error=CheckpointError)


def save_weights(model: Any, path: Path) -> None:
    """Atomically write the model's state dict as safetensors."""
    from safetensors.torch import save_file

    with atomic_path(path, error=CheckpointError) as tmp:
        save_file({k: v.detach().contiguous() for k, v in model.state_dict().items()}, str(tmp))


def load_weights(model: Any, path: Path) -> None:
    """Load safetensors weights into ``model`` (CheckpointError when absent or mismatched)."""
    from safetensors import SafetensorError
    from safetensors.torch import load_file

    try:
        state = load_file(str(path))
    except (FileNotFoundError, SafetensorError, OSError) as exc:
        raise CheckpointError(f"{path}: cannot read weights ({exc})") from None
    try:
        model.load_state_dict(state)
    except RuntimeError as exc:
        raise CheckpointError(f"{path}: weights do not match the model ({exc})") from None


def trajectory_meta(scaler: Any) -> dict[str, Any]:
    """What the models need from the scaler, for ``meta.json``: the formats (``traj_format``,
    ``ltl_format``) and ``position_scale`` (scaled units per workspace unit, per axis)."""
    dim = len(scaler.lo)
    one = scaler.transform(np.ones(dim)) - scaler.transform(np.zeros(dim))  # (dim,)
    return {"traj_format": TRAJ_FORMAT, "ltl_format": LTL_FORMAT,
            "position_scale": [float(v) for v in one]}


def _stale(kind: Any, meta: dict[str, Any]) -> str | None:
    """Why a run of ``kind`` with ``meta`` cannot be loaded by this version, or None."""
    key, want = ("ltl_format", LTL_FORMAT) if kind == "ltl" else ("traj_format", TRAJ_FORMAT)
    have = meta.get(key, 1)
    if have == want:
        return None
    return (f"this {kind!r} run was trained by an older ltlkit (model format {have}, this "
            f"version reads {want}): train it again, e.g. `ltlkit demo --retrain` for the "
            "demo's cached generator")


def build_model(kind: str, model_cfg: Any, meta: dict[str, Any]) -> Any:
    """The untrained model of ``kind`` sized by ``meta`` (vocabulary and id tables)."""
    from ltlkit.neural.models.gan import AdversarialModel
    from ltlkit.neural.models.ltl_decoder import InstructionToLTL
    from ltlkit.neural.models.traj_decoder import StagedModel

    why = _stale(kind, meta)
    if why is not None:
        raise CheckpointError(why)
    if kind == "ltl":
        return InstructionToLTL(model_cfg, meta["vocab_size"], meta["pad_id"])
    first = tuple(meta["first_step"]) if meta.get("first_step") is not None else None
    scale = tuple(meta["position_scale"])
    if kind == "staged":
        return StagedModel(model_cfg, meta["vocab_size"], meta["pad_id"], first, scale)
    return AdversarialModel(model_cfg, len(meta["tasks"]), len(meta["actions"]),
                            len(meta["objects"]), first, scale)


def read_run(run_dir: str | Path) -> tuple[RunConfig, dict[str, Any]]:
    """(config, meta) of a run folder; CheckpointError naming what is missing, or saying to
    retrain a run of an older model format (whose config may not even parse any more)."""
    run = Path(run_dir)
    try:
        raw = _run_json(run / "config.json")
        meta = _run_json(run / "meta.json")
        why = _stale(raw.get("kind") if isinstance(raw, dict) else None, meta)
        if why is not None:
            raise CheckpointError(f"{run}: {why}")
        cfg = RunConfig.from_dict(_before_fields(raw), where=str(run / "config.json"))
    except FileNotFoundError as exc:
        raise CheckpointError(f"{run} is not a trained run folder: {exc.filename} missing") \
            from None
    return cfg, meta


# trajectory model fields added after runs were saved, per kind, with the value such a run was
# trained with (a config always saves every field, so a missing one means an older run)
_ADDED_FIELDS: dict[str, dict[str, Any]] = {
    "staged": {"grounding": False, "pointer": False},
    "gan": {"grounding": False, "pointer": False, "reach_weight": 0.0},
}


def _before_fields(raw: Any) -> Any:
    """A trajectory run saved before ``TrajectoryConfig.grounding`` or ``pointer`` (or
    ``GANConfig.reach_weight``) existed (its model config lacks the field) was trained
    without it: read it with the field off, so its weights load and it runs as trained."""
    if isinstance(raw, dict) and raw.get("kind") in _ADDED_FIELDS \
            and isinstance(raw.get("model"), dict):
        added = _ADDED_FIELDS[raw["kind"]]
        missing = {k: v for k, v in added.items() if k not in raw["model"]}
        if missing:
            return {**raw, "model": {**raw["model"], **missing}}
    return raw


def _run_json(path: Path) -> Any:
    """A run's JSON file: CheckpointError naming it when malformed (or with a key twice)."""
    try:
        return _io.loads_json(path.read_text(), CheckpointError)
    except CheckpointError as exc:
        raise CheckpointError(f"{path}: malformed run file ({exc})") from None


def _pathway(kind: str, model: Any, cfg: RunConfig, data: Any) -> Any:
    from ltlkit.neural.training.pathways import GANPathway, LTLPathway, StagedPathway

    if kind == "ltl":
        return LTLPathway(model, cfg.model, data.loaders, data.tokenizer)
    if kind == "staged":
        return StagedPathway(model, cfg.model, data.loaders, data.scaler)
    return GANPathway(model, cfg.model, data.loaders, data.scaler)


def train_run(cfg: RunConfig, out: str | Path, *, resume: bool = False, progress: bool = True,
              data: Any = None) -> dict[str, Any]:
    """Train ``cfg`` into the folder ``out`` and test it; returns the ``test.json`` content.

    ``data`` (a :class:`~ltlkit.neural.training.run_data.DataBundle` built for the same
    ``cfg.train``) skips building the dataset, e.g. to train several models on one dataset.
    """
    import torch

    from ltlkit.neural.training.run_data import build_data
    from ltlkit.neural.training.trainer import Trainer, seed_everything

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    torch.set_num_threads(cfg.train.num_threads)
    seed_everything(cfg.train.seed)
    t0 = time.perf_counter()
    data = data if data is not None else build_data(cfg, progress=progress)
    data_s = time.perf_counter() - t0
    meta = {**data.meta, "kind": cfg.kind, "data_seconds": round(data_s, 2),
            **trajectory_meta(data.scaler)}
    _write_json(out / "config.json", cfg.to_dict())
    _write_json(out / "meta.json", meta)
    data.scaler.save(out / "scaler.json")
    seed_everything(cfg.train.seed)
    model = build_model(cfg.kind, cfg.model, meta)
    pathway = _pathway(cfg.kind, model, cfg, data)
    rows = Trainer(pathway, cfg.train, out, progress=progress).fit(resume=resume)
    save_weights(model, out / "model.safetensors")
    model.eval()
    result = _test(cfg, pathway, data)
    result.update(kind=cfg.kind, epochs=len(rows),
                  train_time_s=float(sum(float(r["time_s"]) for r in rows)),
                  final_train_loss=float(rows[-1]["train_loss"]),
                  first_train_loss=float(rows[0]["train_loss"]),
                  n_parameters=int(sum(p.numel() for p in model.parameters())),
                  torch_threads=torch.get_num_threads())
    _write_json(out / "test.json", result)
    if cfg.train.plot:
        _plots(cfg, out, rows, pathway, data)
    return result


def retest_run(run_dir: str | Path, *, progress: bool = False) -> dict[str, Any]:
    """Recompute ``test.json`` (and the plots) of a finished run from its saved weights.

    The dataset is rebuilt from the run's config (deterministic); training fields of the old
    ``test.json`` (epochs, times, losses) are kept.
    """
    import torch

    from ltlkit.neural.training.run_data import build_data
    from ltlkit.neural.training.trainer import read_metrics, seed_everything

    run = Path(run_dir)
    cfg, meta = read_run(run)
    torch.set_num_threads(cfg.train.num_threads)
    data = build_data(cfg, progress=progress)
    model = build_model(cfg.kind, cfg.model, meta)
    load_weights(model, run / "model.safetensors")
    model.eval()
    seed_everything(cfg.train.seed)
    pathway = _pathway(cfg.kind, model, cfg, data)
    old = _run_json(run / "test.json") if (run / "test.json").exists() else {}
    result = {**{k: old[k] for k in _TRAIN_FIELDS if k in old}, **_test(cfg, pathway, data)}
    result["kind"] = cfg.kind
    _write_json(run / "test.json", result)
    if cfg.train.plot:
        _plots(cfg, run, read_metrics(run / "metrics.csv"), pathway, data)
    return result


_TRAIN_FIELDS = ("epochs", "train_time_s", "final_train_loss", "first_train_loss",
                 "n_parameters", "torch_threads")


def _test(cfg: RunConfig, pathway: Any, data: Any) -> dict[str, Any]:
    """The final test (the only time the test split is scored): the pathway's own report and
    the benchmark rows (:mod:`.final_test`: ablations, baselines, planner reference)."""
    from ltlkit.neural.training.final_test import benchmark

    if cfg.kind == "ltl":
        out = pathway.test(data.samples["test"])
        out["benchmark"] = benchmark(cfg.kind, pathway, data, bounds={}, n_samples=1)
        return out
    b = data.meta["bounds"]
    k = cfg.train.eval_samples if cfg.kind == "gan" else 1
    out = pathway.test(data.samples["test"], n_samples=k, workspace=data.workspace,
                       dt=b["dt"], vmax=b["vmax"], amax=b["amax"])
    out["convention"] = CONVENTION
    out["benchmark"] = benchmark(cfg.kind, pathway, data, bounds=b, n_samples=k,
                                 full=pathway._last[0], gen=_planner(data))
    return out


def _planner(data: Any) -> Any:
    """A demonstration generator with the run's plan cache (the planner reference's plans are
    the demonstrations' own, so they come from the cache), or None without a dataset config."""
    from ltlkit.neural.data.demonstrations import DemoGenerator
    from ltlkit.neural.training.run_data import plan_cache_dir

    dataset = getattr(data, "dataset", None)
    if dataset is None:
        return None
    return DemoGenerator("kitchen", dataset.demo, cache_dir=plan_cache_dir())


def _plots(cfg: RunConfig, out: Path, rows: list[dict[str, Any]], pathway: Any, data: Any) -> None:
    from ltlkit.neural.evaluation.plots import plot_ade_fde, plot_losses, plot_trajectories

    plot_losses(rows, out / "loss.png", title=f"{cfg.kind}: training and validation loss")
    if cfg.kind == "ltl":
        return
    plot_ade_fde(rows, out / "ade_fde.png", title=f"{cfg.kind}: validation ADE / FDE")
    gen, gt = pathway._last
    n = min(cfg.train.n_plot, gt.shape[0])
    idx = np.linspace(0, gt.shape[0] - 1, n).astype(int)
    titles = [data.samples["test"][i].task for i in idx]
    plot_trajectories(data.workspace, gt[idx], gen[:, idx], out / "trajectories.png", titles)


def config_summary(cfg: RunConfig) -> dict[str, Any]:
    """Flat view of a config (for tables)."""
    return {**{f"model.{k}": v for k, v in dataclasses.asdict(cfg.model).items()},
            **{f"train.{k}": v for k, v in dataclasses.asdict(cfg.train).items()}}


def run_is_current(run_dir: str | Path) -> bool:
    """Whether this ltlkit can load the run folder (False for a trajectory run trained by an
    older version, or for a folder that is not a finished run: retrain it)."""
    run = Path(run_dir)
    if not (run / "model.safetensors").is_file():
        return False
    try:
        read_run(run)
    except CheckpointError:
        return False
    return True
