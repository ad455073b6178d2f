"""L_spec: the satisfaction surrogate as a training loss over samples in their own layouts."""
from __future__ import annotations

import numpy as np
import torch

from ltlkit import Monitor
from ltlkit.neural.data.layouts import random_layout
from ltlkit.neural.data.preprocess import TrajectoryScaler, displacements
from ltlkit.neural.data.sample import Sample
from ltlkit.neural.data.tasks import TASKS
from ltlkit.neural.evaluation.surrogate import Surrogate
from ltlkit.neural.training.spec_loss import SpecLoss, scaled_to_points, skeleton
from ltlkit.synthesis import plan
from ltlkit.trajectory import Trajectory
from ltlkit.workspace import Workspace


def _samples(n: int = 12, seed: int = 0):
    """Kitchen tasks, each in its own random layout, with the planner's route as the
    demonstration, and those routes shifted off their goals (a batch that mostly fails)."""
    rng = np.random.default_rng(seed)
    samples, pts = [], []
    for k in range(n):
        t = TASKS[k % len(TASKS)]
        ws = random_layout(rng, keep=t.formula.aps)
        route = plan(t.formula, ws, (0.1, 0.1), horizon=50).trajectory.points[:, :2]
        samples.append(Sample(instruction=t.heldout[0], task=t.label, action=t.action,
                              object=t.object, formula=t.formula,
                              trajectory=Trajectory(route, dt=0.1), workspace=ws))
        pts.append(route)
    return samples, np.stack(pts)  # (n, T, 2)


def _batch(samples, pts, scaler):
    return {"traj": torch.as_tensor(scaler.transform(displacements(pts)), dtype=torch.float64),
            "start": torch.as_tensor(pts[:, 0]), "index": torch.arange(len(samples))}


def test_skeleton_shares_one_tree_between_formulas_of_one_shape():
    a, names_a = skeleton("F (onion & F cutting_board) & G !stove")
    b, names_b = skeleton("F (tomato & F knife) & G !sink")
    assert a == b and names_a == ("onion", "cutting_board", "stove")
    assert names_b == ("tomato", "knife", "sink")


def test_batched_robustness_is_each_sample_surrogate_in_its_own_layout():
    samples, pts = _samples()
    scaler = TrajectoryScaler.fit(displacements(pts))
    loss = SpecLoss(samples, scaler, Workspace.kitchen(), temperature=0.0)
    shifted = pts.copy()
    shifted[:, 1:] += 0.12  # most now miss their goals or enter what they must avoid
    for p in (pts, shifted):
        batch = _batch(samples, p, scaler)
        rho = loss.robustness(batch["traj"], batch).numpy()
        points = scaled_to_points(scaler, batch["traj"], batch["start"])
        one = [float(Surrogate(s.formula, s.workspace, temperature=0.0)(points[i:i + 1])[0])
               for i, s in enumerate(samples)]
        assert np.allclose(rho, one)
        verdict = [Monitor(s.formula, "finite", aps=s.workspace.aps).check(
            s.workspace.label(points[i].numpy())).ok for i, s in enumerate(samples)]
        conf = np.abs(rho) > 1e-9
        assert np.array_equal((rho > 0)[conf], np.asarray(verdict)[conf])
    assert (rho < 0).sum() >= len(samples) // 2  # the shifted batch mostly fails


def test_descending_the_loss_makes_decoded_rows_satisfy_their_formulas():
    samples, pts = _samples(seed=1)
    scaler = TrajectoryScaler.fit(displacements(pts))
    shifted = pts.copy()
    shifted[:, 1:] += 0.08
    batch = _batch(samples, shifted, scaler)
    loss = SpecLoss(samples, scaler, Workspace.kitchen())
    x = batch["traj"].clone().requires_grad_(True)
    opt = torch.optim.Adam([x], lr=0.02)
    first = float(loss(x, batch).detach())
    for _ in range(60):
        opt.zero_grad()
        value = loss(x, batch)
        value.backward()
        opt.step()
    points = scaled_to_points(scaler, x.detach(), batch["start"]).numpy()
    sat = np.mean([Monitor(s.formula, "finite", aps=s.workspace.aps).check(
        s.workspace.label(points[i])).ok for i, s in enumerate(samples)])
    print(f"L_spec {first:.4f} -> {float(value.detach()):.4f}; satisfied {sat:.2f}")
    assert float(value.detach()) < 0.5 * first and sat >= 0.75
