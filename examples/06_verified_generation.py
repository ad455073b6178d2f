"""Example 6: verified generation end to end, from an instruction to a certificate.

instruction → intent (zero-shot over speech embeddings) → LTL template → generator samples →
smoothing onto the bounds → monitor → the verified sample closest to the generator's mean;
repair and the planner catch what the generator gets wrong. The certificate is then checked
again, independently, the way `ltlkit check --certificate` does it.
"""
import matplotlib.pyplot as plt
from _common import FAST, OUT

import ltlkit
from ltlkit import Workspace
from ltlkit.neural.models.config import load_run_config
from ltlkit.neural.pretrained import default_run_dir, train_default
from ltlkit.neural.training.experiment import train_run

kitchen = Workspace.kitchen()
# The demo's cached generator, trained now if missing (`ltlkit demo` does the same); under
# LTLKIT_FAST a two-epoch model: the pipeline must certify whatever the generator proposes.
if FAST:
    run = OUT / "06_gan_run"
    train_run(load_run_config("gan", overrides={"train": {"epochs": 2, "n_samples": 600,
                                                                "participants": 8}}),
              run, progress=False)
else:
    run = default_run_dir() / "gan-fast"
    if not (run / "model.safetensors").is_file():
        train_default("gan", run, fast=True, progress=True)

instructions = ["pick up the, pick up the potato", "uh Baxter, put the lid on the pot",
                "now stir the pan"]
fig, axes = plt.subplots(1, 3, figsize=(18, 6), constrained_layout=True)
for ax, text in zip(axes, instructions, strict=False):
    g = ltlkit.generate(text, workspace=kitchen, start=(0.1, 0.1), n_samples=16,
                        vmax=1.0, amax=8.0, model=run)
    cert = g.certificate
    problems = cert.verify(g.trajectory, kitchen)         # recompute every claim
    print(f"{text!r}\n  task {g.task}: {g.formula}\n  {g.source}; "
          f"{g.counts['satisfied_raw']}/{g.counts['samples']} samples satisfied as drawn, "
          f"{g.counts['satisfied_smoothed']} after smoothing\n  certificate: {cert.verdict}, "
          f"max speed {cert.max_speed:.2f}, max accel {cert.max_accel:.2f}, "
          f"independent re-check: {'ok' if not problems else problems}")
    kitchen.plot(ax=ax, trajectories=[g.trajectory],
                 title=f"{text}\n{g.formula}\n{g.source}, {cert.verdict}")
    ax.title.set_fontsize(8)
fig.savefig(OUT / "06_verified_generation.png", dpi=110)
print("plot:", OUT / "06_verified_generation.png")
