"""Example 5: train the adversarial trajectory generator on the kitchen dataset.

The direct pathway of the paper: symbolic intent + context (speech, gesture, scene, the observed
history) + noise → an autoregressive transformer that continues the 10 observed steps one
relative displacement at a time up to 50, judged by an MLP discriminator, with
L_G = 0.3·adversarial + 1.0·reconstruction + 0.1·(velocity + smoothness). Every number here
comes from a real (small) CPU run; then we ask what the paper never did: how many generated
trajectories satisfy their LTL formula and the motion bounds, before and after smoothing.
"""
import csv
import json

import matplotlib.pyplot as plt
from _common import FAST, OUT

from ltlkit.neural.models.config import load_run_config
from ltlkit.neural.training.experiment import train_run

# A small config: fewer samples and epochs than the defaults (`ltlkit train gan`).
train = {"epochs": 3 if FAST else 20, "n_samples": 600 if FAST else 1000, "participants": 8,
         "batch_size": 16}
cfg = load_run_config("gan", overrides={"model": {"d_model": 64, "lr_g": 2e-3},
                                        "train": train})
run = OUT / "05_gan_run"
result = train_run(cfg, run, progress=not FAST)

print(f"trained {result['epochs']} epochs in {result['train_time_s']:.0f} s, "
      f"{result['n_parameters']:,} parameters")
print(f"held-out ADE {result['ade']:.4f}, FDE {result['fde']:.4f} (normalized coordinates, "
      f"mean over steps and samples)")
formal = {k: v for k, v in result.items() if "sat" in k or "bound" in k}
print("formal checks:", json.dumps(formal, indent=1))

# Loss and ADE curves from the run's metrics.csv (one row per epoch).
with open(run / "metrics.csv") as fh:
    rows = list(csv.DictReader(fh))
epochs = [int(r["epoch"]) for r in rows]
fig, axes = plt.subplots(1, 2, figsize=(11, 4), constrained_layout=True)
for key in ("train_loss", "val_loss"):
    if key in rows[0]:
        axes[0].plot(epochs, [float(r[key]) for r in rows], label=key)
axes[0].set(xlabel="epoch", title="losses")
axes[0].legend()
for key in ("val_ade", "val_fde"):
    axes[1].plot(epochs, [float(r[key]) for r in rows], label=key)
axes[1].set(xlabel="epoch", title="validation ADE / FDE")
axes[1].legend()
fig.savefig(OUT / "05_train_generator.png", dpi=110)
print("plots:", OUT / "05_train_generator.png", "and", run)
