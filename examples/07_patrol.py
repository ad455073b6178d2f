"""Example 7: a patrol -- plan a cycle the robot drives forever, then smooth it periodically.

"Keep going round the sink, the cutting board and the shelf, never touching the stove" is
recurrence: ``G F sink & G F cutting_board & G F shelf & G !stove``. No point lies in all three
places, so a plan that ends and stays put cannot satisfy it: the plan has to be a cycle. With
``semantics="lasso"`` the planner searches the product of the kitchen grid with the formula's
Büchi automaton for the cheapest prefix-then-cycle, cost = prefix + 10 x one lap (as LOMAP and
P_MAS_TG do). The trajectory records where the cycle starts, ``loop=k``: ``points[k:]`` repeat
forever, and the monitor checks the infinite word ``u . v^omega``. Smoothing is periodic too:
the speed and acceleration bounds also hold on the step from the last point back to
``points[k]``, the seam.
"""
import matplotlib.pyplot as plt
import numpy as np
from _common import FAST, OUT

import ltlkit
from ltlkit import Workspace
from ltlkit.synthesis import plan, project

SPEC = "G F sink & G F cutting_board & G F shelf & G !stove"
VMAX, AMAX, DT = 0.8, 4.0, 0.1
kitchen = Workspace.kitchen()

# 1. Plan a lasso: a prefix from the hand to the cycle, then one lap of the cycle.
p = plan(SPEC, kitchen, start=(0.1, 0.1), semantics="lasso", horizon=70 if FAST else 100,
         dt=DT)
traj, k = p.trajectory, p.trajectory.loop
print(f"plan: {traj.T} steps, the cycle is steps {k}..{traj.T - 1}; cost "
      f"{p.prefix_cost:.2f} + {p.suffix_weight:g} x {p.suffix_cost:.2f} (prefix + weight x lap)")
print(f"monitor: {p.verdict.reason}")

# 2. The same points read the old way, "the robot stays where it stopped": that fails, since
#    the last point is in (at most) one of the three places.
stay = ltlkit.check(SPEC, traj.with_loop(None), kitchen, semantics="lasso")
print(f"the same points, staying at the end: {stay.verdict}")

# 3. Periodic smoothing: the bounds hold all the way round, across the seam too.
result = project(traj, SPEC, kitchen, vmax=VMAX, amax=AMAX, dt=DT)
x = result.trajectory.points  # (T, 2), result.trajectory.loop == k
seam_v = np.abs(x[k] - x[-1]).max() / DT
seam_a = max(np.abs(x[k] - 2 * x[-1] + x[-2]).max(),
             np.abs(x[k + 1] - 2 * x[k] + x[-1]).max()) / DT**2
cert = result.certificate
print(f"smoothed: {cert.verdict}, loop {cert.loop}, max speed {cert.max_speed:.3f} <= {VMAX}, "
      f"max accel {cert.max_accel:.3f} <= {AMAX}; at the seam {seam_v:.3f} and {seam_a:.3f}")
raw_v = np.abs(traj.points[k] - traj.points[-1]).max() / DT
print(f"(the raw plan's seam step: speed {raw_v:.3f})")

fig, axes = plt.subplots(1, 2, figsize=(12, 6), constrained_layout=True)
kitchen.plot(ax=axes[0], trajectories=[traj], legend=["plan"],
             title=f"planned lasso: prefix dashed, cycle from step {k}")
kitchen.plot(ax=axes[1], trajectories=[result.trajectory], legend=["smoothed"],
             title=f"periodic smoothing (vmax {VMAX}, amax {AMAX}, seam included)")
fig.savefig(OUT / "07_patrol.png", dpi=110)
print("plot:", OUT / "07_patrol.png")
