"""A training loop that knows nothing about the models (minGPT's ``Trainer``).

:class:`Trainer` runs epochs over a :class:`Pathway` (the per-model adapter: its modules,
optimizers, one batch update and a validation pass), with a progress bar per epoch on a
terminal (one line per epoch in a log: :mod:`ltlkit._progress`), a learning-rate schedule, one
row per epoch in ``RUN/metrics.csv`` and an atomic, resumable checkpoint ``RUN/checkpoint.pt``
after every epoch (both written atomically through :mod:`ltlkit._io`). Checkpoints hold
tensors and plain values only and are read back with ``torch.load(weights_only=True)``, so
loading never runs arbitrary pickle code.
"""
from __future__ import annotations

import csv
import io
import logging
import math
import pickle
import random
import time
from collections.abc import Iterable
from pathlib import Path
from typing import Any, Protocol

import numpy as np
import torch
from torch import nn

from ltlkit import _io
from ltlkit._io import atomic_path, atomic_write
from ltlkit._progress import progress
from ltlkit.errors import CheckpointError
from ltlkit.neural.models.config import TrainConfig
from ltlkit.neural.training import distributed

__all__ = [
    "Pathway",
    "Trainer",
    "load_checkpoint",
    "lr_factor",
    "read_metrics",
    "save_checkpoint",
    "seed_everything",
]

log = logging.getLogger(__name__)

CHECKPOINT = "checkpoint.pt"
METRICS = "metrics.csv"


class Pathway(Protocol):
    """What the trainer needs from a model (the three: :mod:`ltlkit.neural.training.pathways`)."""

    def modules(self) -> dict[str, nn.Module]: ...  # saved in checkpoints
    def optimizers(self) -> dict[str, torch.optim.Optimizer]: ...  # saved and scheduled
    def train_batch(self, batch: dict[str, torch.Tensor]) -> dict[str, float]: ...
    def validate(self) -> dict[str, float]: ...  # val_* metrics of the current weights
    def train_loader(self) -> Iterable[dict[str, torch.Tensor]]: ...


def seed_everything(seed: int) -> None:
    """Seed Python, numpy and torch so a run repeats exactly on the same machine."""
    random.seed(seed)
    np.random.seed(seed)
    torch.manual_seed(seed)


def lr_factor(progress: float, cfg: TrainConfig) -> float:
    """Multiplier of the base learning rate at ``progress`` epochs (fractional) into training."""
    if cfg.warmup_epochs and progress < cfg.warmup_epochs:
        return (progress + 1e-3) / cfg.warmup_epochs
    if cfg.schedule == "none":
        return 1.0
    span = max(cfg.epochs - cfg.warmup_epochs, 1)
    frac = min(max((progress - cfg.warmup_epochs) / span, 0.0), 1.0)
    if cfg.schedule == "step":  # halve at each third of training
        return 0.5 ** int(3 * frac if frac < 1 else 2)
    return cfg.min_lr_ratio + (1 - cfg.min_lr_ratio) * 0.5 * (1 + math.cos(math.pi * frac))


def save_checkpoint(path: Path, *, epoch: int, modules: dict[str, nn.Module],
                    optimizers: dict[str, torch.optim.Optimizer]) -> None:
    """Atomically save weights, optimizer states, the epoch and torch's RNG state."""
    state = {"epoch": epoch,
             "modules": {k: m.state_dict() for k, m in modules.items()},
             "optimizers": {k: o.state_dict() for k, o in optimizers.items()},
             "torch_rng": torch.get_rng_state()}
    with atomic_path(path, error=CheckpointError) as tmp:
        torch.save(state, tmp)


def load_checkpoint(path: Path, *, modules: dict[str, nn.Module],
                    optimizers: dict[str, torch.optim.Optimizer] | None = None) -> int:
    """Restore ``modules`` (and ``optimizers``) from ``path``; returns the epochs completed."""
    try:
        state = torch.load(path, map_location="cpu", weights_only=True)
    except FileNotFoundError:
        raise CheckpointError(f"no checkpoint at {path}") from None
    except (RuntimeError, OSError, EOFError, pickle.UnpicklingError) as exc:
        raise CheckpointError(f"{path}: cannot read checkpoint ({exc})") from None
    try:
        for name, module in modules.items():
            module.load_state_dict(state["modules"][name])
        for name, opt in (optimizers or {}).items():
            opt.load_state_dict(state["optimizers"][name])
        torch.set_rng_state(state["torch_rng"])
        return int(state["epoch"])
    except (KeyError, RuntimeError, ValueError) as exc:
        raise CheckpointError(f"{path}: checkpoint does not match the model ({exc})") from None


def read_metrics(path: Path) -> list[dict[str, Any]]:
    """Rows of a ``metrics.csv`` with numbers parsed back (empty list if absent)."""
    if not path.exists():
        return []
    _, rows = _io.read_csv_dicts(path, CheckpointError)
    return [{k: _number(v) for k, v in row.items()} for row in rows]


def _number(text: str) -> Any:
    try:
        value = float(text)
    except (TypeError, ValueError):
        return text
    return int(value) if value.is_integer() and "." not in text and "e" not in text else value


def _write_metrics(path: Path, rows: list[dict[str, Any]]) -> None:
    fields: list[str] = []
    for row in rows:
        fields += [k for k in row if k not in fields]
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=fields, lineterminator="\n")
    writer.writeheader()
    for row in rows:
        writer.writerow({k: (f"{v:.6g}" if isinstance(v, float) else v) for k, v in row.items()})
    atomic_write(path, buf.getvalue(), error=CheckpointError)


class Trainer:
    """Epoch loop over a :class:`Pathway`, writing ``metrics.csv`` and ``checkpoint.pt``."""

    def __init__(self, pathway: Pathway, cfg: TrainConfig, out: str | Path, *,
                 progress: bool = True) -> None:
        self.pathway = pathway
        self.cfg = cfg
        self.out = Path(out)
        self.progress = progress
        self.rows: list[dict[str, Any]] = []
        self._base_lrs = {name: [g["lr"] for g in opt.param_groups]
                          for name, opt in pathway.optimizers().items()}
        # several processes (ltlkit.neural.training.distributed): DDP over slices of each batch
        self._ddp: dict[str, nn.Module] | None = None
        if distributed.world_size() > 1:
            self._ddp = distributed.wrap(pathway.modules())

    def _set_lr(self, progress: float) -> float:
        factor = lr_factor(progress, self.cfg)
        for name, opt in self.pathway.optimizers().items():
            for group, base in zip(opt.param_groups, self._base_lrs[name], strict=False):
                group["lr"] = base * factor
        return factor

    def resume(self) -> int:
        """Load ``RUN/checkpoint.pt`` and the metrics so far; returns the epochs completed."""
        done = load_checkpoint(self.out / CHECKPOINT, modules=self.pathway.modules(),
                               optimizers=self.pathway.optimizers())
        self.rows = [r for r in read_metrics(self.out / METRICS) if int(r["epoch"]) <= done]
        log.info("resumed %s at epoch %d", self.out, done)
        return done

    def _epoch(self, epoch: int) -> dict[str, float]:
        for module in self.pathway.modules().values():
            module.train()
        loader = list(self.pathway.train_loader())
        sums: dict[str, float] = {}
        bar = progress(loader, desc=f"epoch {epoch + 1}/{self.cfg.epochs}", unit="batch",
                       enabled=self.progress, start_line=False)  # a log: one line per epoch
        for i, batch in enumerate(bar):
            self._set_lr(epoch + i / max(len(loader), 1))
            if self._ddp is None:
                logs = self.pathway.train_batch(batch)
            else:  # this rank's slice, through DDP; its logs weighed by its share of the rows
                with distributed.swapped(self.pathway, self._ddp):
                    logs = distributed.weighted(
                        self.pathway.train_batch(distributed.shard(batch)))
            for k, v in logs.items():
                sums[k] = sums.get(k, 0.0) + v
            # the mean of the epoch so far (with DDP: this rank's slices')
            bar.set_postfix(loss=f"{sums['loss'] / (i + 1):.4f}")
        if self._ddp is not None:  # averaged over the ranks once an epoch: one collective
            sums = distributed.mean_logs(sums, weigh=False)
        return {f"train_{k}": v / max(len(loader), 1) for k, v in sums.items()}

    def fit(self, *, resume: bool = False, until: int | None = None) -> list[dict[str, Any]]:
        """Train to ``cfg.epochs`` (continuing from the checkpoint with ``resume``).

        ``until`` stops after that many epochs (the schedule still spans ``cfg.epochs``), as
        an interrupted run would; ``fit(resume=True)`` later finishes it identically.
        """
        self.out.mkdir(parents=True, exist_ok=True)
        start = self.resume() if resume and (self.out / CHECKPOINT).exists() else 0
        for epoch in range(start, min(self.cfg.epochs, until or self.cfg.epochs)):
            t0 = time.perf_counter()
            row: dict[str, Any] = {"epoch": epoch + 1}
            row.update(self._epoch(epoch))
            for module in self.pathway.modules().values():
                module.eval()
            with torch.no_grad():
                row.update(self.pathway.validate())
            row["lr_factor"] = lr_factor(epoch + 1, self.cfg)
            row["time_s"] = time.perf_counter() - t0
            self.rows.append(row)
            _write_metrics(self.out / METRICS, self.rows)
            if distributed.rank() == 0:  # the other ranks resume from rank 0's checkpoint
                save_checkpoint(self.out / CHECKPOINT, epoch=epoch + 1,
                                modules=self.pathway.modules(),
                                optimizers=self.pathway.optimizers())
            log.info("epoch %d: %s", epoch + 1,
                     ", ".join(f"{k}={v:.4g}" for k, v in row.items() if isinstance(v, float)))
        return self.rows
