"""Example 2: check a logged trajectory and explain a violation.

A robot must stay away from the stove and reach the bowl: ``G !stove & F bowl``. We check two
logged runs from the kitchen, one good and one that clips the stove, under all three
semantics, and draw both over the workspace with the violating step marked.
"""
import matplotlib.pyplot as plt
import numpy as np
from _common import DATA, OUT

import ltlkit
from ltlkit import Monitor, Trajectory, Workspace

SPEC = "G !stove & F bowl"
kitchen = Workspace.kitchen()
runs = {name: Trajectory.load(DATA / f"kitchen_{name}.csv") for name in ("ok", "bad")}

# 1. The one-call form: formula, trajectory, workspace -> Verdict.
for name, traj in runs.items():
    verdict = ltlkit.check(SPEC, traj, kitchen)
    print(f"{name:>4}: {verdict.verdict:<10} step {verdict.step:>3}  {verdict.reason}")

# 2. The three semantics read the same trace differently. `F bowl` on a prefix that has not
#    reached the bowl yet: finite says violated (the trace is the whole behaviour), lasso
#    says violated too (the robot stays where it stopped), rv says inconclusive (the future
#    could still reach the bowl).
prefix = runs["ok"].points[:10]
for semantics in ("finite", "lasso", "rv"):
    v = Monitor(SPEC, semantics, aps=kitchen.aps).check(kitchen.label(prefix))
    print(f"first 10 steps, {semantics:>6}: {v.verdict}")

# 3. A batch: the monitor is compiled once into numpy tables and checks many traces at once.
#    Traces of different lengths are padded; `lengths` says where each one ends.
monitor = Monitor(SPEC, aps=kitchen.aps)
lengths = np.array([traj.T for traj in runs.values()])
batch = np.zeros((len(runs), lengths.max(), 2))               # (B, T, 2)
for i, traj in enumerate(runs.values()):
    batch[i, :traj.T] = traj.points
result = monitor.check_batch(kitchen.label(batch), lengths)   # labels (B, T, n_ap)
print("batch codes (1 sat, 0 inconclusive, -1 violated):", result.codes, "steps", result.steps)

# 4. Draw both runs; mark where the bad one was decided.
fig, axes = plt.subplots(1, 2, figsize=(12, 6), constrained_layout=True)
for ax, (name, traj) in zip(axes, runs.items(), strict=False):
    verdict = ltlkit.check(SPEC, traj, kitchen)
    kitchen.plot(ax=ax, trajectories=[traj], title=f"{name}: {verdict.verdict}")
    if not verdict.ok:
        x, y = traj.points[verdict.step]
        ax.plot([x], [y], "rx", markersize=14, mew=3)
        ax.annotate(f"step {verdict.step}", (x, y), xytext=(10, 10),
                    textcoords="offset points", color="red")
fig.savefig(OUT / "02_check_trajectory.png", dpi=110)
print("plot:", OUT / "02_check_trajectory.png")
