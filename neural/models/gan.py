"""Direct (adversarial) pathway: symbolic intent + speech + noise → 50 relative displacements.

Generator: embeddings of the task, action and object ids, the speech embedding, the start point
and a noise vector z become modality tokens; the masked fusion transformer mixes them and the
causal trajectory decoder (shared with the staged model) emits the displacements. Discriminator:
an MLP on the flattened trajectory (optionally concatenated with the intent and start).

Generator loss ``L_G = α·L_adv + β·L_recon + γ·L_consistency`` with ``L_adv`` the
non-saturating BCE, ``L_recon`` the position MSE plus ``endpoint_weight`` times the
final-position MSE and ``L_consistency`` = velocity + acceleration (smoothness) matching
(:func:`~ltlkit.neural.models.traj_decoder.trajectory_loss`); the discriminator sees generator
outputs detached. With ``variety_k`` > 1 the reconstruction terms use, per condition, the best of k
samples (Social GAN's variety loss), so noise is free to spread samples over the unobservable
variation (wobble, time warp) instead of collapsing onto the mean; the adversarial term and the
discriminator see all k. Each call with fresh noise gives another sample per condition.
"""
from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import Tensor, nn

from ltlkit.neural.models.config import GANConfig
from ltlkit.neural.models.encoders import HistoryEncoder, SpeechEncoder, drop_rows
from ltlkit.neural.models.fusion import FusionTransformer
from ltlkit.neural.models.traj_decoder import TrajectoryDecoder, trajectory_loss

__all__ = ["AdversarialModel", "Discriminator", "Generator"]


class Generator(nn.Module):
    """Intent (task, action, object ids) + speech + start + noise → displacements (B, T, 2)."""

    def __init__(self, cfg: GANConfig, n_tasks: int, n_actions: int, n_objects: int,
                 first_step: tuple[float, ...] | None = None,
                 position_scale: tuple[float, ...] | None = None) -> None:
        super().__init__()
        self.cfg = cfg
        d = cfg.d_model
        self.task = nn.Embedding(n_tasks, d)
        self.action = nn.Embedding(n_actions, d)
        self.object = nn.Embedding(n_objects, d)
        self.speech = SpeechEncoder(cfg.speech_dim, d) if cfg.use_speech else None
        self.start = HistoryEncoder(d)
        self.noise = nn.Linear(cfg.noise_dim, d)
        self.fusion = FusionTransformer(6 if cfg.use_speech else 5, d, cfg.n_heads,
                                        cfg.fusion_layers, cfg.ffn_mult, cfg.dropout)
        self.decoder = TrajectoryDecoder(d, cfg.n_heads, cfg.decoder_layers, cfg.ffn_mult,
                                         cfg.dropout, cfg.horizon,
                                         autoregressive=cfg.autoregressive,
                                         first_step=first_step, position_scale=position_scale,
                                         parametrization=cfg.parametrization)

    def sample_noise(self, b: int, device: torch.device | None = None,
                     generator: torch.Generator | None = None) -> Tensor:
        """z ~ N(0, noise_scale² I), (B, noise_dim)."""
        z = torch.randn(b, self.cfg.noise_dim, device=device, generator=generator)
        return z * self.cfg.noise_scale

    def forward(self, batch: dict[str, Tensor], z: Tensor | None = None,
                targets: Tensor | None = None) -> Tensor:
        """Displacements (B, T, 2); fresh noise unless ``z`` (B, noise_dim) is given."""
        b = batch["start"].shape[0]
        if z is None:
            z = torch.randn(b, self.cfg.noise_dim, device=batch["start"].device)
        tokens = [self.task(batch["task_id"]), self.action(batch["action_id"]),
                  self.object(batch["object_id"]), self.start(batch["start"]), self.noise(z)]
        present = [torch.ones(b, dtype=torch.bool, device=z.device)] * 5
        if self.speech is not None:
            tokens.append(self.speech(batch["speech"]))
            present.append(drop_rows(batch["has_speech"].bool(), self.cfg.speech_dropout,
                                     self.training))
        pooled, fused, keep = self.fusion(torch.stack(tokens, 1), torch.stack(present, 1))
        return self.decoder(pooled, fused, ~keep, targets=targets,
                            start=batch["start"])  # (B, T, 2)


class Discriminator(nn.Module):
    """MLP on the flattened trajectory (B, T·2) [+ intent embedding and start] → logit (B,)."""

    def __init__(self, cfg: GANConfig, n_tasks: int, n_actions: int, n_objects: int) -> None:
        super().__init__()
        self.conditional = cfg.conditional_disc
        cond = 0
        if self.conditional:
            self.task = nn.Embedding(n_tasks, 16)
            self.action = nn.Embedding(n_actions, 8)
            self.object = nn.Embedding(n_objects, 8)
            cond = 16 + 8 + 8 + 2
        layers: list[nn.Module] = []
        width = cfg.horizon * 2 + cond
        for h in cfg.disc_hidden:
            layers += [nn.Linear(width, h), nn.LeakyReLU(0.2), nn.Dropout(cfg.disc_dropout)]
            width = h
        layers.append(nn.Linear(width, 1))
        self.mlp = nn.Sequential(*layers)

    def forward(self, traj: Tensor, batch: dict[str, Tensor]) -> Tensor:
        x = traj.flatten(1)  # (B, T * 2)
        if self.conditional:
            x = torch.cat([x, self.task(batch["task_id"]), self.action(batch["action_id"]),
                           self.object(batch["object_id"]), batch["start"]], dim=1)
        return self.mlp(x).squeeze(-1)  # (B,)


class AdversarialModel(nn.Module):
    """Generator and discriminator together, with the paper's losses and one training step."""

    def __init__(self, cfg: GANConfig, n_tasks: int, n_actions: int, n_objects: int,
                 first_step: tuple[float, ...] | None = None,
                 position_scale: tuple[float, ...] | None = None) -> None:
        super().__init__()
        self.cfg = cfg
        self.generator = Generator(cfg, n_tasks, n_actions, n_objects, first_step,
                                   position_scale)
        self.discriminator = Discriminator(cfg, n_tasks, n_actions, n_objects)

    def optimizers(self) -> tuple[torch.optim.Optimizer, torch.optim.Optimizer]:
        """Adam for G (lr_g) and D (lr_d), both with ``adam_betas``."""
        c = self.cfg
        return (torch.optim.Adam(self.generator.parameters(), lr=c.lr_g, betas=c.adam_betas),
                torch.optim.Adam(self.discriminator.parameters(), lr=c.lr_d, betas=c.adam_betas))

    def d_loss(self, fake: Tensor, real: Tensor, batch: dict[str, Tensor]) -> Tensor:
        """BCE of D on real (label 1 - smoothing) and detached fake (label 0)."""
        lr = self.discriminator(real, batch)
        lf = self.discriminator(fake.detach(), batch)
        return (F.binary_cross_entropy_with_logits(
            lr, torch.full_like(lr, 1.0 - self.cfg.label_smoothing))
                + F.binary_cross_entropy_with_logits(lf, torch.zeros_like(lf)))

    def g_losses(self, fake: Tensor, real: Tensor, batch: dict[str, Tensor],
                 adv_on: tuple[Tensor, dict[str, Tensor]] | None = None) -> dict[str, Tensor]:
        """α·adv + β·(recon + endpoint_weight·endpoint) + γ·(velocity + accel), each reported.

        ``adv_on`` (fakes, their batch) gives the adversarial term other samples than the
        reconstruction (the variety loss); by default both use ``fake``.
        """
        c = self.cfg
        terms = trajectory_loss(fake, real, batch.get("traj_mask"))
        adv_fake, adv_batch = adv_on if adv_on is not None else (fake, batch)
        logit = self.discriminator(adv_fake, adv_batch)
        terms["adv"] = F.binary_cross_entropy_with_logits(logit, torch.ones_like(logit))
        terms["consistency"] = terms["velocity"] + terms["accel"]
        terms["loss"] = (c.alpha * terms["adv"]
                         + c.beta * (terms["recon"] + c.endpoint_weight * terms["endpoint"])
                         + c.gamma * terms["consistency"])
        return terms

    def _fakes(self, batch: dict[str, Tensor]) -> tuple[Tensor, Tensor, dict[str, Tensor]]:
        """(fakes, best fakes, batch) with ``variety_k`` samples per condition.

        The fakes (B·k, T, 2) go to the adversarial term and the discriminator; the sample
        closest to the ground truth per condition (B, T, 2) to the reconstruction terms.
        """
        c = self.cfg
        k = c.variety_k
        big = batch if k == 1 else {key: v.repeat_interleave(k, 0) for key, v in batch.items()}
        real = big["traj"]  # (B·k, T, 2)
        fake = self.generator(big, targets=real if c.autoregressive else None)
        if k == 1:
            return fake, fake, big
        err = (fake.cumsum(1) - real.cumsum(1)).pow(2).mean((1, 2)).view(-1, k)  # (B, k)
        best = err.argmin(1) + torch.arange(err.shape[0], device=err.device) * k  # (B,)
        return fake, fake[best], big

    def train_step(self, batch: dict[str, Tensor], opt_g: torch.optim.Optimizer,
                   opt_d: torch.optim.Optimizer) -> dict[str, float]:
        """``d_steps`` discriminator updates on detached fakes, then one generator update."""
        c = self.cfg
        fake_all, fake, big = self._fakes(batch)
        real_all, real = big["traj"], batch["traj"]  # (B·k, T, 2), (B, T, 2)
        for _ in range(c.d_steps):
            loss_d = self.d_loss(fake_all, real_all, big)
            opt_d.zero_grad(set_to_none=True)
            loss_d.backward()
            nn.utils.clip_grad_norm_(self.discriminator.parameters(), c.grad_clip)
            opt_d.step()
        terms = self.g_losses(fake, real, batch, adv_on=(fake_all, big))
        opt_g.zero_grad(set_to_none=True)
        terms["loss"].backward()
        nn.utils.clip_grad_norm_(self.generator.parameters(), c.grad_clip)
        opt_g.step()
        out = {k: float(v.detach()) for k, v in terms.items()}
        out["d_loss"] = float(loss_d.detach())
        return out

    @torch.no_grad()
    def sample(self, batch: dict[str, Tensor], n_samples: int = 1,
               generator: torch.Generator | None = None) -> Tensor:
        """(n_samples, B, T, 2) displacements, one noise draw per sample (eval mode)."""
        was = self.training
        self.eval()
        b = batch["start"].shape[0]
        out = torch.stack([self.generator(batch, z=self.generator.sample_noise(
            b, batch["start"].device, generator)) for _ in range(n_samples)])
        self.train(was)
        return out
