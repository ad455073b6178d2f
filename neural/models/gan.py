"""Direct (adversarial) pathway: symbolic intent + context + noise → the 50-step trajectory.

Generator: one token for the symbolic intent (task + action + object embeddings, ``has_intent``
default True), one per context modality (speech, gesture, scene, history: see
:class:`~ltlkit.neural.models.fusion.ContextEncoder`), with ``grounding`` one per region of the
formula's propositions in the sample's layout
(:class:`~ltlkit.neural.models.grounding.GroundingEncoder`), and one for the noise z; the
masked fusion transformer mixes them and the autoregressive trajectory decoder (shared with the
staged model) continues the observed history one relative displacement at a time (teacher
forcing in training, step by step at inference, fresh noise per sample); with ``pointer`` each
step also attends over the region tokens and moves toward the chosen regions' centroids (the
head's displacement a residual on it, :class:`~ltlkit.neural.models.traj_decoder.
TrajectoryDecoder`). Discriminator: an MLP
on the flattened trajectory (optionally concatenated with the intent and start).

Generator loss ``L_G = α·L_adv + β·L_recon + γ·L_consistency`` with ``L_adv`` the
non-saturating BCE, ``L_recon`` the position MSE plus ``endpoint_weight`` times the
final-position MSE and ``L_consistency`` = velocity + acceleration (smoothness) matching, on the
predicted steps (:func:`~ltlkit.neural.models.traj_decoder.trajectory_loss`); the discriminator
sees generator outputs detached. With ``variety_k`` > 1 the reconstruction terms use, per
condition, the best of k samples (Social GAN's variety loss), so noise is free to spread samples
over what the inputs leave open instead of collapsing onto the mean; the adversarial term and
the discriminator see all k. With ``reach_weight`` > 0, ``L_G`` also has that many times
``L_reach`` (:func:`~ltlkit.neural.models.grounding.reach_loss`: the closest approach to each
of the formula's goals in order, the depth inside its avoided regions) of one sample per row
decoded from the start alone, as ``generate`` draws them.
"""
from __future__ import annotations

from collections.abc import Callable, Collection

import torch
import torch.nn.functional as F
from torch import Tensor, nn

from ltlkit.neural.models.config import CONTEXT_MODALITIES, GANConfig
from ltlkit.neural.models.fusion import ContextEncoder, FusionTransformer, drop_inputs
from ltlkit.neural.models.grounding import GroundingEncoder, reach_loss
from ltlkit.neural.models.traj_decoder import (
    TrajectoryDecoder,
    train_observed,
    trajectory_loss,
    weighted_loss,
)

__all__ = ["AdversarialModel", "Discriminator", "Generator"]


class Generator(nn.Module):
    """Intent + context + noise → displacements (B, T, 2) continuing the observed history."""

    modality_names = ("intent", *CONTEXT_MODALITIES)

    def __init__(self, cfg: GANConfig, n_tasks: int, n_actions: int, n_objects: int,
                 first_step: tuple[float, ...] | None = None,
                 position_scale: tuple[float, ...] | None = None) -> None:
        super().__init__()
        self.cfg = cfg
        d = cfg.d_model
        self.task = nn.Embedding(n_tasks, d)
        self.action = nn.Embedding(n_actions, d)
        self.object = nn.Embedding(n_objects, d)
        self.context = ContextEncoder(cfg.modalities, cfg, d, cfg.n_heads, cfg.ffn_mult,
                                      cfg.dropout)
        self.noise = nn.Linear(cfg.noise_dim, d)
        self.grounding = GroundingEncoder(d) if cfg.grounding else None
        n_ground = GroundingEncoder.tokens if cfg.grounding else 0
        n_tok = 2 + len(cfg.modalities) + n_ground  # intent, context..., regions..., noise
        self.fusion = FusionTransformer(n_tok, d, cfg.n_heads, cfg.fusion_layers, cfg.ffn_mult,
                                        cfg.dropout, cfg.modality_dropout)
        droppable = torch.zeros(n_tok, dtype=torch.bool)
        # the context modalities; never the intent, the grounded regions or the noise
        droppable[1:1 + len(cfg.modalities)] = True
        self.register_buffer("droppable", droppable, persistent=False)
        self.decoder = TrajectoryDecoder(d, cfg.n_heads, cfg.decoder_layers, cfg.ffn_mult,
                                         cfg.dropout, cfg.horizon, first_step=first_step,
                                         position_scale=position_scale,
                                         parametrization=cfg.parametrization,
                                         rollout_passes=cfg.rollout_passes,
                                         pointer=cfg.pointer)

    def sample_noise(self, b: int, device: torch.device | None = None,
                     generator: torch.Generator | None = None) -> Tensor:
        """z ~ N(0, noise_scale² I), (B, noise_dim)."""
        z = torch.randn(b, self.cfg.noise_dim, generator=generator).to(device)
        return z * self.cfg.noise_scale

    def observed(self, batch: dict[str, Tensor]) -> Tensor:
        """(B,) H per row (in training, cut to 1 with chance ``history_dropout``)."""
        return train_observed(batch, self.cfg, self.training)

    def forward(self, batch: dict[str, Tensor], z: Tensor | None = None,
                targets: Tensor | None = None, *, observed: Tensor | None = None,
                drop_modalities: Collection[str] = ()) -> Tensor:
        """Displacements (B, T, 2); fresh noise unless ``z`` (B, noise_dim) is given.

        ``z`` (K, B, noise_dim) gives K samples per row, (K, B, T, 2), in one batched decoding
        with the context encoded once. ``targets`` (B, T, 2): teacher forcing; ``observed``
        (B,): H per row (default from the batch, see :meth:`observed`); ``drop_modalities``:
        ``"intent"`` or context names.
        """
        batch = drop_inputs(batch, drop_modalities, self.modality_names)
        start = batch["start"]
        b = start.shape[0]
        if z is None:
            z = torch.randn(b, self.cfg.noise_dim, device=start.device)
        k = z.shape[0] if z.dim() == 3 else 1
        if observed is None:
            observed = self.observed(batch)
        traj = targets if targets is not None else batch.get("traj")
        intent = (self.task(batch["task_id"]) + self.action(batch["action_id"])
                  + self.object(batch["object_id"]))  # (B, d)
        ctx, ctx_present = self.context(batch, observed, traj)  # (B, m, d), (B, m)
        if self.grounding is not None:  # (B, G, d), (B, G) after the context
            ctx, ctx_present = self.grounding.append(batch, ctx, ctx_present)
        tokens = torch.cat([intent.unsqueeze(1), ctx], 1).repeat(k, 1, 1)  # (K·B, 1 + m, d)
        tokens = torch.cat([tokens, self.noise(z.reshape(k * b, -1)).unsqueeze(1)], 1)
        ones = torch.ones(b, 1, dtype=torch.bool, device=start.device)
        has_intent = batch.get("has_intent", ones[:, 0]).bool().unsqueeze(1)  # (B, 1)
        present = torch.cat([has_intent, ctx_present, ones], 1).repeat(k, 1)  # (K·B, 2 + m)
        pooled, fused, keep = self.fusion(tokens, present, self.droppable)
        pointer = None
        if self.grounding is not None and self.cfg.pointer:  # [fuse], intent, context, regions
            big = {"start": start.repeat(k, 1)}
            if "ground" in batch:
                big["ground"] = batch["ground"].repeat(k, 1, 1)
            pointer = self.grounding.regions(big, fused, keep, 2 + len(self.cfg.modalities))
        out = self.decoder(pooled, fused, ~keep, start=start.repeat(k, 1),
                           observed=observed.repeat(k),
                           traj=None if traj is None else traj.repeat(k, 1, 1),
                           teacher_forcing=targets is not None,
                           pointer=pointer)  # (K·B, T, 2)
        return out if z.dim() == 2 else out.view(k, b, *out.shape[1:])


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
                 adv_on: tuple[Tensor, dict[str, Tensor]] | None = None,
                 observed: Tensor | None = None) -> dict[str, Tensor]:
        """α·adv + β·(recon + endpoint_weight·endpoint) + γ·(velocity + accel), each reported.

        ``adv_on`` (fakes, their batch) gives the adversarial term other samples than the
        reconstruction (the variety loss); by default both use ``fake``. ``observed`` (B,): the
        H the fakes were decoded with (default the batch's; only later steps are scored).
        """
        if observed is None:
            observed = train_observed(batch, self.cfg, training=False)
        terms = weighted_loss(trajectory_loss(fake, real, batch.get("traj_mask"), observed),
                              self.cfg)
        adv_fake, adv_batch = adv_on if adv_on is not None else (fake, batch)
        logit = self.discriminator(adv_fake, adv_batch)
        terms["adv"] = F.binary_cross_entropy_with_logits(logit, torch.ones_like(logit))
        terms["loss"] = terms["loss"] + self.cfg.alpha * terms["adv"]
        return terms

    def _fakes(self, batch: dict[str, Tensor]
               ) -> tuple[Tensor, Tensor, dict[str, Tensor], Tensor]:
        """(fakes, best fakes, batch, observed) with ``variety_k`` samples per condition.

        The fakes (B·k, T, 2, condition-major), teacher-forced, go to the adversarial term and
        the discriminator with the batch repeated to match; the sample closest to the ground
        truth per condition (B, T, 2) to the reconstruction terms; ``observed`` (B,) is the H
        they were decoded with.
        """
        k = self.cfg.variety_k
        observed = self.generator.observed(batch)  # (B,): one H per condition
        real = batch["traj"]  # (B, T, 2)
        b = real.shape[0]
        z = torch.randn(k, b, self.cfg.noise_dim, device=real.device)
        fake = self.generator(batch, z=z, targets=real, observed=observed)  # (k, B, T, 2)
        if k == 1:
            return fake[0], fake[0], batch, observed
        fake = fake.transpose(0, 1).reshape(b * k, *real.shape[1:])  # (B·k, T, 2)
        big = {key: v.repeat_interleave(k, 0) for key, v in batch.items()}
        err = (fake.cumsum(1) - big["traj"].cumsum(1)).pow(2).mean((1, 2)).view(b, k)
        best = err.argmin(1) + torch.arange(b, device=err.device) * k  # (B,)
        return fake, fake[best], big, observed

    def train_step(self, batch: dict[str, Tensor], opt_g: torch.optim.Optimizer,
                   opt_d: torch.optim.Optimizer,
                   spec_loss: Callable[[Tensor, dict[str, Tensor]], Tensor] | None = None
                   ) -> dict[str, float]:
        """``d_steps`` discriminator updates on detached fakes, then one generator update.

        ``spec_loss(fakes (N, T, 2), their batch) -> scalar`` (the satisfaction surrogate, from
        the training pathway) adds ``spec_weight`` · its value on all the fakes (``spec_free``:
        on one sample per row decoded step by step from the start alone) to ``L_G``;
        ``reach_weight`` adds that many times :func:`~ltlkit.neural.models.grounding.
        reach_loss` of such a free rollout (one rollout serves both; without ``spec_free``
        the cheaper truncated one, :meth:`_free`)."""
        c = self.cfg
        fake_all, fake, big, observed = self._fakes(batch)
        real_all, real = big["traj"], batch["traj"]  # (B·k, T, 2), (B, T, 2)
        for _ in range(c.d_steps):
            loss_d = self.d_loss(fake_all, real_all, big)
            opt_d.zero_grad(set_to_none=True)
            loss_d.backward()
            nn.utils.clip_grad_norm_(self.discriminator.parameters(), c.grad_clip)
            opt_d.step()
        terms = self.g_losses(fake, real, batch, adv_on=(fake_all, big), observed=observed)
        full = spec_loss is not None and c.spec_weight > 0 and c.spec_free
        free = self._free(batch, full) if full or c.reach_weight > 0 else None
        if spec_loss is not None and c.spec_weight > 0:
            terms["spec"] = spec_loss(free, batch) if c.spec_free and free is not None \
                else spec_loss(fake_all, big)
            terms["loss"] = terms["loss"] + c.spec_weight * terms["spec"]
        if c.reach_weight > 0 and free is not None:  # goals in order, on the free rollout
            decoder = self.generator.decoder
            terms["reach"] = reach_loss(decoder.positions(free, batch["start"]), batch,
                                        decoder.position_scale, c.reach_margin)
            terms["loss"] = terms["loss"] + c.reach_weight * terms["reach"]
        opt_g.zero_grad(set_to_none=True)
        terms["loss"].backward()
        nn.utils.clip_grad_norm_(self.generator.parameters(), c.grad_clip)
        opt_g.step()
        out = {k: float(v.detach()) for k, v in terms.items()}
        out["d_loss"] = float(loss_d.detach())
        return out

    def _free(self, batch: dict[str, Tensor], full: bool = True) -> Tensor:
        """One sample per row (B, T, 2) decoded step by step from the start alone, as
        ``generate`` draws them, with gradients through the whole rollout (``full``), or
        (``full`` False, a few times cheaper) decoded without gradients and then once more in
        parallel, teacher-forced on itself: the same steps (each read the rollout's own
        earlier steps), with gradients through each step's output but not through the
        earlier steps it read (truncated back-propagation)."""
        b = batch["start"].shape[0]
        z = self.generator.sample_noise(b, batch["start"].device)  # as sample() scales it
        ones = torch.ones(b, dtype=torch.long, device=batch["start"].device)
        if full:
            return self.generator(batch, z=z, observed=ones)  # (B, T, 2)
        with torch.no_grad():
            free = self.generator(batch, z=z, observed=ones)  # (B, T, 2)
        return self.generator(batch, z=z, targets=free, observed=ones)

    @torch.no_grad()
    def sample(self, batch: dict[str, Tensor], n_samples: int = 1,
               generator: torch.Generator | None = None, *,
               drop_modalities: Collection[str] = ()) -> Tensor:
        """(n_samples, B, T, 2) displacements, one noise draw per sample (eval mode), decoded
        together in one batch."""
        was = self.training
        self.eval()
        b = batch["start"].shape[0]
        z = torch.randn(n_samples, b, self.cfg.noise_dim, generator=generator)
        z = z.to(batch["start"].device) * self.cfg.noise_scale
        out = self.generator(batch, z=z, drop_modalities=drop_modalities)
        self.train(was)
        return out
