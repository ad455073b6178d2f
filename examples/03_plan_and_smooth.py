"""Example 3: plan a trajectory from a specification, then smooth it onto motion bounds.

The product-automaton planner finds the shortest route through the kitchen that satisfies
"pick up the onion, bring it to the cutting board, then go to the pot, never touching the
stove". Its path has corners a real arm cannot follow, so we project it onto velocity and
acceleration bounds (OSQP), and let the verify-and-repair loop keep the spec satisfied.
"""
import matplotlib.pyplot as plt
from _common import OUT

from ltlkit import Workspace
from ltlkit.synthesis import Smoother, plan, project

SPEC = "F (onion & F (cutting_board & F pot)) & G !stove"
VMAX, AMAX, DT = 0.6, 3.0, 0.1
kitchen = Workspace.kitchen()

# 1. Plan: grid x automaton product, shortest accepting run, checked by the monitor.
p = plan(SPEC, kitchen, start=(0.1, 0.1), horizon=60, dt=DT)
print(f"plan: {len(p.waypoints)} waypoints, automaton states {list(p.automaton_states)}")

# 2. Plain smoothing: fast, bounded, but blind to the specification.
smoother = Smoother(60, DT, VMAX, AMAX)
plain = smoother.project(p.trajectory.points)
print(f"plain smoothing: {plain.status}, max speed {plain.max_speed:.3f} (<= {VMAX}), "
      f"max accel {plain.max_accel:.3f} (<= {AMAX})")

# 3. Spec-preserving projection: smooth, check, confine offending steps to cells, re-solve.
result = project(p.trajectory.points, SPEC, kitchen, vmax=VMAX, amax=AMAX, dt=DT)
cert = result.certificate
print(f"projection: {cert.verdict} after {result.rounds} repair round(s); "
      f"max speed {cert.max_speed:.3f}, max accel {cert.max_accel:.3f}, bounds ok "
      f"{cert.bounds_ok}")

fig, axes = plt.subplots(1, 2, figsize=(12, 6), constrained_layout=True)
kitchen.plot(ax=axes[0], trajectories=[p.trajectory], title="planned (raw)")
kitchen.plot(ax=axes[1], trajectories=[plain.points, result.trajectory],
             legend=["plain smoothing", "spec-preserving"], title="smoothed")
fig.savefig(OUT / "03_plan_and_smooth.png", dpi=110)
print("plot:", OUT / "03_plan_and_smooth.png")
