"""The three trainable pathways as :class:`~ltlkit.neural.training.trainer.Pathway` adapters.

:class:`LTLPathway` (instruction → LTL), :class:`StagedPathway` (LTL → trajectory) and
:class:`GANPathway` (intent → trajectory) each own their model and optimizers, one batch update,
the per-epoch validation (``val_loss``; ``val_ade``/``val_fde`` for trajectories,
``val_exact``/``val_validity`` for LTL) and the held-out test (:meth:`test`). Trajectory errors
are taken on the predicted steps (after the H observed ones); every ``test`` and ``predict``
takes ``drop_modalities``, the names of modalities removed at test time (an ablation). Building
data,
training a whole run folder and the demo's fast settings are in
:mod:`ltlkit.neural.training.experiment`.
"""
from __future__ import annotations

import logging
from collections.abc import Collection, Sequence
from typing import Any

import numpy as np
import torch
from torch import Tensor, nn

from ltlkit.neural.models.config import GANConfig, LTLConfig, StagedConfig
from ltlkit.neural.models.gan import AdversarialModel
from ltlkit.neural.models.ltl_decoder import InstructionToLTL, decode_ltl
from ltlkit.neural.models.traj_decoder import StagedModel

__all__ = ["GANPathway", "LTLPathway", "StagedPathway", "to_absolute"]

log = logging.getLogger(__name__)


def _step(loss: Tensor, model: nn.Module, opt: torch.optim.Optimizer, clip: float) -> None:
    opt.zero_grad(set_to_none=True)
    loss.backward()
    nn.utils.clip_grad_norm_(model.parameters(), clip)
    opt.step()


class _Pathway:
    """What every training pathway shares with the Trainer: one model, its loaders, its optimizers
    (``optimizers()``), and the training split."""

    model: Any  # the pathway's nn.Module (typed precisely by each pathway)
    loaders: dict[str, Any]

    def modules(self) -> dict[str, nn.Module]:
        return {"model": self.model}

    def optimizers(self) -> dict[str, torch.optim.Optimizer]:
        return {"opt": self.opt}

    def train_loader(self) -> Any:
        return self.loaders["train"]

    def _adamw(self, cfg: Any) -> None:
        """One AdamW over the model (the LTL and staged pathways)."""
        self.opt = torch.optim.AdamW(self.model.parameters(), lr=cfg.lr,
                                     weight_decay=cfg.weight_decay)


class LTLPathway(_Pathway):
    """Instruction → LTL: cross-entropy training, constrained decoding for metrics."""

    def __init__(self, model: InstructionToLTL, cfg: LTLConfig, loaders: dict[str, Any],
                 tokenizer: Any) -> None:
        self.model = model
        self.cfg = cfg
        self.loaders = loaders
        self.tokenizer = tokenizer
        self._adamw(cfg)

    def train_batch(self, batch: dict[str, Tensor]) -> dict[str, float]:
        _, loss = self.model(batch, batch["ltl_ids"])
        _step(loss, self.model, self.opt, self.cfg.grad_clip)
        return {"loss": float(loss.detach())}

    def predict(self, split: str, drop_modalities: Collection[str] = ()
                ) -> tuple[list[list[int]], list[list[int]]]:
        """(decoded ids, reference ids) over a split, in loader order."""
        pred, ref = [], []
        for batch in self.loaders[split]:
            pred += decode_ltl(self.model, batch, self.tokenizer,
                               drop_modalities=drop_modalities)
            ref += [[int(t) for t in row if t != self.tokenizer.pad_id]
                    for row in batch["ltl_ids"]]
        return pred, ref

    def validate(self) -> dict[str, float]:
        losses = [float(self.model(b, b["ltl_ids"])[1]) for b in self.loaders["val"]]
        pred, ref = self.predict("val")
        exact = float(np.mean([p == r for p, r in zip(pred, ref, strict=True)]))
        return {"val_loss": float(np.mean(losses)), "val_exact": exact}

    def test(self, samples: Sequence[Any], *, drop_modalities: Collection[str] = ()
             ) -> dict[str, Any]:
        """Exact match, prefix accuracy, balance, validity, semantic accuracy on the test split
        (with ``drop_modalities`` masked, e.g. ``("gesture", "scene")`` for speech only)."""
        from ltlkit.neural.evaluation.metrics import (
            exact_match,
            paren_balance,
            prefix_accuracy,
            semantic_accuracy,
            validity,
        )

        self.model.eval()
        pred, ref = self.predict("test", drop_modalities)
        tok = self.tokenizer
        texts = [_safe_decode(tok, p) for p in pred]
        ref_f = [s.formula for s in samples]
        out: dict[str, Any] = {
            "n": len(pred), "exact_match": exact_match(pred, ref),
            "prefix_accuracy": prefix_accuracy(pred, ref),
            "paren_balance": paren_balance([tok.tokens(p) for p in pred]
                                           if hasattr(tok, "tokens") else texts),
            "validity": validity(texts)}
        out.update(semantic_accuracy(texts, ref_f))
        subsets = _phrasing_subsets(samples)
        for name, idx in subsets.items():
            if idx:
                sub = semantic_accuracy([texts[i] for i in idx], [ref_f[i] for i in idx])
                out[f"semantic_accuracy_{name}"] = sub["semantic_accuracy"]
                out[f"n_{name}"] = len(idx)
        out["examples"] = [{"instruction": s.instruction, "reference": str(s.formula),
                            "predicted": t} for s, t in list(zip(samples, texts, strict=True))[:12]]
        from ltlkit.neural.evaluation.phrasing import (
            suite_report,  # every held-out phrasing, unseen speakers
        )

        out.update(suite_report(self.model, tok))
        return out


def _safe_decode(tokenizer: Any, ids: list[int]) -> str:
    """Formula text of decoded ids, or the raw token text when it does not parse."""
    from ltlkit.errors import LtlkitError

    try:
        return str(tokenizer.decode(ids))
    except LtlkitError:
        return " ".join(str(i) for i in ids)


def _phrasing_subsets(samples: Sequence[Any]) -> dict[str, list[int]]:
    """Indices of test samples using a held-out phrasing, and of referential ones."""
    from ltlkit.neural.data.tasks import task

    heldout, referential = [], []
    for i, s in enumerate(samples):
        t = task(s.task)
        text = s.instruction.lower()
        if any(r.lower() in text for r in t.referential):
            referential.append(i)
        elif any(h.lower() in text for h in t.heldout):
            heldout.append(i)
    return {"heldout": heldout, "referential": referential}


def to_absolute(scaler: Any, scaled: np.ndarray, start: np.ndarray) -> np.ndarray:
    """Scaled displacements (..., T, 2) → workspace points (..., T, 2) starting at ``start``.

    The first displacement is zero by definition (``d[0] = 0``), so it is set to zero rather
    than read from the model: every output starts exactly at its start point.
    """
    from ltlkit.neural.data.preprocess import from_displacements

    d = scaler.inverse(scaled)  # (..., T, 2)
    d[..., 0, :] = 0.0
    return from_displacements(d, start)


class _TrajectoryPathway(_Pathway):
    """Shared by the staged and adversarial pathways: scaled ↔ absolute, ADE/FDE, formal checks."""

    loaders: dict[str, Any]
    scaler: Any
    cfg: Any  # StagedConfig | GANConfig

    def generate(self, batch: dict[str, Tensor], n_samples: int,
                 drop_modalities: Collection[str] = ()) -> Tensor:
        raise NotImplementedError

    def spec_loss(self) -> Any:
        """``L_spec`` over the training samples (:class:`~ltlkit.neural.training.spec_loss.
        SpecLoss`), built once; None when ``spec_weight`` is 0 or the loader has no samples."""
        if self.cfg.spec_weight <= 0:
            return None
        if getattr(self, "_spec", None) is None:
            from ltlkit.neural.training.spec_loss import SpecLoss
            from ltlkit.workspace import Workspace

            samples = getattr(getattr(self.loaders["train"], "dataset", None), "samples", None)
            if samples is None:
                log.warning("spec_weight %g ignored: the training loader has no samples",
                            self.cfg.spec_weight)
                return None
            self._spec = SpecLoss(samples, self.scaler, Workspace.kitchen(),
                                  margin=self.cfg.spec_margin,
                                  temperature=self.cfg.spec_temperature)
        return self._spec

    def predict(self, split: str, n_samples: int = 1, drop_modalities: Collection[str] = ()
                ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(generated (K, N, T, 2), ground truth (N, T, 2), scored (N, T)) in workspace coords.

        The trajectories have all T steps (the first H observed); ``scored`` is True at the
        real steps the decoder predicts (``t >= H``, H of the batch, not of an ablation).
        """
        from ltlkit.neural.models.fusion import observed_steps
        from ltlkit.neural.models.traj_decoder import predicted_mask

        gens, gts, masks = [], [], []
        for batch in self.loaders[split]:
            disp = self.generate(batch, n_samples, drop_modalities)  # (K, B, T, 2)
            start = batch["start"].cpu().numpy()  # (B, 2)
            gens.append(to_absolute(self.scaler, disp.cpu().numpy(), start[None]))
            gts.append(batch["traj_abs"].cpu().numpy())
            observed = observed_steps(batch, self.cfg.observed, self.cfg.horizon)  # (B,)
            masks.append(predicted_mask(batch["traj_mask"], observed,
                                        disp.shape[2]).cpu().numpy())
        return (np.concatenate(gens, axis=1), np.concatenate(gts), np.concatenate(masks))

    def _val_errors(self) -> dict[str, float]:
        from ltlkit.neural.evaluation.metrics import ade, fde

        gen, gt, mask = self.predict("val", 1)
        return {"val_ade": ade(gen, gt, mask), "val_fde": fde(gen, gt, mask)}

    def test(self, samples: Sequence[Any], *, n_samples: int, workspace: Any, dt: float,
             vmax: float, amax: float, drop_modalities: Collection[str] = ()
             ) -> dict[str, Any]:
        """ADE/FDE on the predicted steps (mean and best-of-K) and formula/bound satisfaction of
        the whole trajectories before/after smoothing; ``drop_modalities`` for an ablation."""
        from ltlkit.neural.evaluation.formal import formal_report
        from ltlkit.neural.evaluation.metrics import trajectory_errors

        gen, gt, mask = self.predict("test", n_samples, drop_modalities)
        out: dict[str, Any] = {"n": int(gt.shape[0]), "n_samples": int(gen.shape[0]),
                               "observed": self.cfg.observed, "scored": "steps t >= H",
                               "dropped": sorted(drop_modalities)}
        out.update(trajectory_errors(gen, gt, mask))
        formulas = [s.formula for s in samples]
        # each episode is checked in its own layout (v2), else in the run's workspace
        workspace = [s.workspace if s.workspace is not None else workspace for s in samples]
        out.update(formal_report(gen, formulas, workspace, dt=dt, vmax=vmax, amax=amax))
        from ltlkit.neural.data.preprocess import fit_trajectory

        # the demonstrations themselves, in float64 (float32 rounding alone can break a bound
        # that a smoothed demonstration meets with equality)
        demos = np.stack([fit_trajectory(s.trajectory.points, gt.shape[1])[0] for s in samples])
        gt_formal = formal_report(demos, formulas, workspace, dt=dt, vmax=vmax, amax=amax,
                                  smooth=False)
        out["gt_ok"] = gt_formal["ok_before"]
        out["bounds"] = {"dt": dt, "vmax": vmax, "amax": amax, "norm": "box"}
        self._last = (gen, gt)
        return out


class StagedPathway(_TrajectoryPathway):
    """LTL + context → trajectory: β·(position + endpoint MSE) + γ·(velocity + accel MSE)."""

    def __init__(self, model: StagedModel, cfg: StagedConfig, loaders: dict[str, Any],
                 scaler: Any) -> None:
        self.model = model
        self.cfg = cfg
        self.loaders = loaders
        self.scaler = scaler
        self._adamw(cfg)

    def train_batch(self, batch: dict[str, Tensor]) -> dict[str, float]:
        pred, losses = self.model(batch, batch["traj"])
        assert losses is not None
        spec = self.spec_loss()
        if spec is not None:  # L_spec on the teacher-forced (+ rollout) prediction
            losses["spec"] = spec(pred, batch)
            losses["loss"] = losses["loss"] + self.cfg.spec_weight * losses["spec"]
        _step(losses["loss"], self.model, self.opt, self.cfg.grad_clip)
        return {k: float(v.detach()) for k, v in losses.items()}

    def generate(self, batch: dict[str, Tensor], n_samples: int,
                 drop_modalities: Collection[str] = ()) -> Tensor:
        # (1, B, T, 2): deterministic
        return self.model.generate(batch, drop_modalities=drop_modalities).unsqueeze(0)

    def validate(self) -> dict[str, float]:
        losses = [float(self.model(b, b["traj"])[1]["loss"]) for b in self.loaders["val"]]
        return {"val_loss": float(np.mean(losses)), **self._val_errors()}


class GANPathway(_TrajectoryPathway):
    """Adversarial generator with an MLP discriminator (the paper's direct pathway)."""

    def __init__(self, model: AdversarialModel, cfg: GANConfig, loaders: dict[str, Any],
                 scaler: Any) -> None:
        self.model = model
        self.cfg = cfg
        self.loaders = loaders
        self.scaler = scaler
        self.opt_g, self.opt_d = model.optimizers()

    def optimizers(self) -> dict[str, torch.optim.Optimizer]:
        return {"opt_g": self.opt_g, "opt_d": self.opt_d}

    def train_batch(self, batch: dict[str, Tensor]) -> dict[str, float]:
        return self.model.train_step(batch, self.opt_g, self.opt_d, spec_loss=self.spec_loss())

    def generate(self, batch: dict[str, Tensor], n_samples: int,
                 drop_modalities: Collection[str] = ()) -> Tensor:
        return self.model.sample(batch, n_samples, drop_modalities=drop_modalities)  # (K, B, T, 2)

    def validate(self) -> dict[str, float]:
        losses = []
        for b in self.loaders["val"]:  # the training objective: teacher forcing + rollouts
            fake = self.model.generator(b, targets=b["traj"])
            losses.append(float(self.model.g_losses(fake, b["traj"], b)["loss"]))
        return {"val_loss": float(np.mean(losses)), **self._val_errors()}
