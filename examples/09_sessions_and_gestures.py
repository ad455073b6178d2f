"""Example 9: what a sentence cannot say -- the arm that points, and the session around it.

"Chop that one" names an action and no object: the speaker's arm does (pose keypoints, 18
joints per frame; the ray from the shoulder through the wrist picks the region). "Put the lid
on the pot" comes twice in the cooking storyline: once on the water (avoid the pan), once on
the soup (avoid the stove). One utterance cannot tell them apart; the session before it can.
The intent classifier multiplies the sentence's likelihood by the pointing likelihood, and in
a session runs an HMM over storyline positions, each utterance read after the earlier ones.
"""
import matplotlib.pyplot as plt
import numpy as np
from _common import OUT

import ltlkit
from ltlkit.neural.data.gestures import Person, point_at
from ltlkit.neural.intent import IntentClassifier, SessionContext
from ltlkit.neural.pointing import arm_ray

kitchen = ltlkit.Workspace.kitchen()
classifier = IntentClassifier()
rng = np.random.default_rng(7)
arm = point_at(kitchen.region("tomato").centroid, rng, person=Person.sample(rng))  # (F, 18, 3)

# 1. A deictic instruction: the text alone guesses, the pointing arm decides.
(alone,) = classifier.predict(["chop that one"])
(seen,) = classifier.predict(["chop that one"], gestures=[arm], workspace=kitchen)
print(f"'chop that one': text alone {alone.task}; pointing at the tomato {seen.task}")

# 2. The same words at two points of the storyline.
text = "now put the lid on the pot"
(one,) = classifier.predict([text])
session = SessionContext(previous_texts=("stir the soup in the pot",), session_start="anywhere")
(after,) = classifier.predict([text], session)
print(f"'{text}': alone {one.task} ({one.formula}); after stirring the soup {after.task} "
      f"({after.formula})")

# 3. generate() reads both: the formula of the last instruction, then a certified trajectory
#    (the cached demo generator when there is one, else the planner proposes).
g = ltlkit.generate(text, session=session, start=(0.1, 0.1), vmax=0.8, amax=6.0)
print(f"generated: {g.task}, source {g.source}, certificate {g.certificate.verdict}")
g_point = ltlkit.generate("chop that one", gesture=arm, start=(0.1, 0.1), vmax=0.8, amax=6.0)
print(f"'chop that one' with the arm: {g_point.task}, {g_point.formula}")

fig, axes = plt.subplots(1, 2, figsize=(12, 6.5), constrained_layout=True)
kitchen.plot(ax=axes[0], trajectories=[g_point.trajectory], legend=[g_point.task],
             title="'chop that one' + the arm pointing at the tomato")
shoulder, direction = arm_ray(arm)
reach = np.linalg.norm(kitchen.region("tomato").centroid - shoulder)
ray = np.stack([shoulder, shoulder + reach * direction])
axes[0].plot(ray[:, 0], ray[:, 1], "r--", lw=2, label="pointing ray")
axes[0].scatter(*arm[-1, :, :2].T, s=12, c="k", label="keypoints (last frame)")
axes[0].legend(loc="lower right")
kitchen.plot(ax=axes[1], trajectories=[g.trajectory], legend=[g.task],
             title=f"'{text}', after stirring the soup:\n{g.formula}")
fig.savefig(OUT / "09_sessions_and_gestures.png", dpi=110)
print("plot:", OUT / "09_sessions_and_gestures.png")
