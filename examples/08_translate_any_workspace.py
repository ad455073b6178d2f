"""Example 8: an instruction in your own words, over your own workspace, to a certified plan.

The kitchen's 28 task templates know nothing of a warehouse. ``ltlkit.translate`` does: it
finds the spans of the instruction that name places (exact and fuzzy matches of region names
and ``aliases``, then a small tagger), grounds each on a region (a span that grounds nowhere is
an error, never a guess), turns the *lifted* instruction ("go to P1, then P2, never enter P3")
into a formula over placeholders (a formula ranker and a grammar-constrained seq2seq, so the
output always parses) and puts the regions back in. The planner then finds a trajectory that
the monitor certifies, and the smoother keeps it within the speed and acceleration bounds.
"""
import matplotlib.pyplot as plt
from _common import FAST, OUT

import ltlkit
from ltlkit import Region, Workspace
from ltlkit.synthesis import plan, project

warehouse = Workspace((
    Region.box("red_shelf", (0.10, 0.70), (0.30, 0.90), aliases=("red rack",)),
    Region.box("charger", (0.75, 0.75), (0.95, 0.95), aliases=("charging station",)),
    Region.box("loading_dock", (0.40, 0.35), (0.60, 0.55), aliases=("loading bay", "dock")),
    Region.box("office", (0.70, 0.05), (0.95, 0.25), description="where the manager sits"),
), name="warehouse")

model = None  # the default translator: trained once on first use and cached
if FAST:  # CI: a smaller one, trained here in about a minute
    from ltlkit.neural.translation.train import TrainConfig, train_translator

    model = OUT / "translator"
    if not (model / "model.safetensors").is_file():
        train_translator(model, TrainConfig(epochs=3, templates=400, ranker_epochs=6),
                         progress_bar=False)

instructions = ["go to the red rack, then the charging station, and never enter the loading bay",
                "visit the office and the dock in any order",
                "avoid the dock until you reach the red shelf"]
for t in ltlkit.translate(instructions, warehouse, model=model):
    spans = ", ".join(f"{g.span!r}->{g.proposition} ({g.method})" for g in t.groundings)
    print(f"{t.utterance!r}\n  lifted {t.lifted}  ->  {t.formula}\n  groundings: {spans}")

first = ltlkit.translate(instructions[0], warehouse, model=model)
try:
    ltlkit.translate("go to the blue crate", warehouse, model=model)
except ltlkit.errors.GroundingError as err:  # reported, not guessed
    print(f"not translated: {err}")

p = plan(first.formula, warehouse, start=(0.05, 0.05), dt=0.1)
result = project(p.trajectory, first.formula, warehouse, vmax=0.8, amax=4.0, dt=0.1)
cert = result.certificate
print(f"plan: {p.trajectory.T} steps; certificate: {cert.verdict}, max speed "
      f"{cert.max_speed:.2f} <= 0.8, max accel {cert.max_accel:.2f} <= 4.0")

fig, ax = plt.subplots(figsize=(7, 7), constrained_layout=True)
warehouse.plot(ax=ax, trajectories=[result.trajectory], legend=["certified"],
               title=f"{first.formula}")
fig.savefig(OUT / "08_translate.png", dpi=110)
print("plot:", OUT / "08_translate.png")
