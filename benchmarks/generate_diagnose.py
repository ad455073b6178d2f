"""Why raw generator samples miss their formula: a table of failure classes (issue 14).

For each episode of a split (``--split val``, the default: choices are made there) of a trained
``gan`` run, the formula ``generate`` would certify (the zero-shot classifier with the episode's
gesture, as ``benchmarks/generate.py``) and ``--samples`` raw samples drawn as ``generate``
draws them (from the demonstration's start, in the episode's own layout; noise seeded per
episode). The kitchen's formulas are ``F(g1 & F(g2 [& F g3])) & G !a``: goals in order, one
avoided region. Each raw sample that the exact Monitor rejects gets one class:

- ``goal k never entered``: goals before k were reached in order, goal k at no step at all;
- ``goal k out of order``: goal k was entered, but only before goal k-1's (first) entry;
- ``avoid only``: every goal reached in order, the avoided region entered.

and two flags over all failures: ``avoid entered`` and ``left the workspace``. For the first
missed goal: the closest approach (Euclidean distance to the nearest region of that
proposition, workspace units, over the steps after the previous goal's entry) in bins, and how
long the demonstrations and the samples stay in each goal (consecutive steps at the first
entry). The classes are checked against the Monitor (``agree``); ``ade`` is the raw samples'
mean distance to the episode's demonstration over the 50 steps (realism).

    python benchmarks/generate_diagnose.py --model RUN [--episodes 40] [--samples 16]
                                           [--split val]
"""
from __future__ import annotations

import argparse
import itertools
import json
import os
from collections import Counter

import numpy as np

BINS = (0.02, 0.05, 0.1, 0.2)  # closest-approach bins, workspace units (kitchen: unit square)


def region_distance(ws, ap: str, points: np.ndarray) -> np.ndarray:
    """Euclidean distance (N,) of points (N, 2) to the nearest region carrying ``ap`` (0 inside;
    a polygon by its worst violated edge, a lower bound)."""
    best = np.full(len(points), np.inf)
    for r in ws.regions_with(ap):
        if r.kind == "box":
            lo, hi = r.bbox
            gap = np.maximum(np.maximum(lo - points, 0.0), points - hi)
            d = np.linalg.norm(gap, axis=-1)
        elif r.kind == "disc":
            d = np.maximum(np.linalg.norm(points - np.asarray(r.center), axis=-1)
                           - float(r.radius), 0.0)
        else:
            a, b = r.halfspaces()
            d = np.maximum((points @ a.T - b).max(-1), 0.0)
        best = np.minimum(best, d)
    return best


def goals_and_avoids(formula) -> tuple[list[str], list[str]]:
    """Goal propositions in order of first occurrence (only un-negated), avoided ones."""
    from ltlkit.neural.data.grounding import polarities
    from ltlkit.neural.training.spec_loss import skeleton

    order = skeleton(formula)[1]
    pol = polarities(formula)
    return [p for p in order if pol[p] > 0], [p for p in order if pol[p] < 0]


def dwell(inside: np.ndarray) -> int:
    """Consecutive steps inside from the first entry (0 when never inside)."""
    hit = np.flatnonzero(inside)
    if not len(hit):
        return 0
    rest = inside[hit[0]:]
    out = np.flatnonzero(~rest)
    return int(out[0]) if len(out) else len(rest)


def classify(ws, goals: list[str], avoids: list[str], pts: np.ndarray) -> dict:
    """One sample (T, 2): how far it gets through the goals in order, and what else fails."""
    lab = ws.label(pts)  # (T, n_ap)
    col = {ap: i for i, ap in enumerate(ws.aps)}
    t, reached = 0, 0
    for g in goals:
        hit = np.flatnonzero(lab[t:, col[g]])
        if not len(hit):
            break
        t += int(hit[0])
        reached += 1
    avoid = any(lab[:, col[a]].any() for a in avoids)
    out = {"reached": reached, "avoid": bool(avoid),
           "outside": bool(not ws.in_bounds(pts).all()), "ok": reached == len(goals) and not avoid,
           "dwell": [dwell(lab[:, col[g]]) for g in goals]}
    if reached < len(goals):
        g = goals[reached]
        out["missed"] = reached
        out["order"] = bool(lab[:, col[g]].any())  # entered, but not after the previous goal
        out["closest"] = float(region_distance(ws, g, pts[t:]).min())
    return out


def diagnose(model: str, n_episodes: int | None = 40, samples: int = 16,
             split: str = "val") -> dict:
    import torch
    from generate import _episodes  # type: ignore[import-not-found]

    from ltlkit._instruction import formula_for
    from ltlkit.monitor import Monitor
    from ltlkit.neural.bundle import ModelBundle, shared_embedder
    from ltlkit.neural.data.preprocess import fit_trajectory

    torch.set_num_threads(1)
    bundle = ModelBundle.open(model)
    assert bundle is not None
    episodes = _episodes(model, n_episodes, split)
    rows: list[dict] = []
    demo_dwell: list[list[int]] = []
    agree = 0
    for e, ep in enumerate(episodes):
        demo = fit_trajectory(np.asarray(ep.trajectory.points)[:, :2], 50)[0]  # (50, 2)
        spec, task, _ = formula_for(ep.instruction, None, None, ep.workspace,
                                     gesture=ep.gesture)
        if task is None:
            continue
        goals, avoids = goals_and_avoids(spec)
        speech = shared_embedder().encode([ep.instruction])[0]
        drawn = bundle.sample(task, speech, demo[0], samples, workspace=ep.workspace,
                              seed=1000 + e, formula=spec)
        drawn = np.asarray(drawn, dtype=float)
        drawn[:, 0] = demo[0]
        ok = Monitor(spec, "finite", aps=ep.workspace.aps).check_batch(
            ep.workspace.label(drawn)).satisfied
        demo_dwell.append(classify(ep.workspace, *goals_and_avoids(ep.formula), demo)["dwell"])
        for pts, sat in zip(drawn, ok, strict=True):
            r = classify(ep.workspace, goals, avoids, pts)
            agree += r["ok"] == bool(sat)
            r["n_goals"] = len(goals)
            r["ade"] = float(np.linalg.norm(pts - demo, axis=-1).mean())
            rows.append(r)
    return _table(rows, demo_dwell, agree, model, split, len(episodes))


def _table(rows: list[dict], demo_dwell: list[list[int]], agree: int, model: str, split: str,
           n_ep: int) -> dict:
    n = len(rows)
    fails = [r for r in rows if not r["ok"]]
    classes: Counter[str] = Counter()
    for r in fails:
        if "missed" not in r:
            classes["avoid only"] += 1
        else:
            classes[f"goal {r['missed'] + 1} {'out of order' if r['order'] else 'never entered'}"
                    ] += 1
    print(f"{model} ({split}, {n_ep} episodes): {n} raw samples, {n - len(fails)} satisfied "
          f"({100 * (n - len(fails)) / max(n, 1):.1f}%); classes agree with the Monitor on "
          f"{agree}/{n}; raw samples' ADE to the demonstration "
          f"{np.mean([r['ade'] for r in rows]):.3f}")
    print(f"{'failure class':<28} {'n':>5} {'% fails':>8}")
    for name, c in sorted(classes.items()):
        print(f"{name:<28} {c:>5} {100 * c / max(len(fails), 1):>7.1f}%")
    flags = {"avoid entered": sum(r["avoid"] for r in fails),
             "left the workspace": sum(r["outside"] for r in fails)}
    for name, c in flags.items():
        print(f"{'  flag: ' + name:<28} {c:>5} {100 * c / max(len(fails), 1):>7.1f}%")
    missed = [r for r in fails if "missed" in r]
    closest = np.array([r["closest"] for r in missed])
    edges = (0.0, *BINS, np.inf)
    hist = {f"<{hi:g}" if np.isfinite(hi) else f">={lo:g}":
            int(((closest >= lo) & (closest < hi)).sum()) for lo, hi in itertools.pairwise(edges)}
    if len(closest):
        print(f"closest approach to the first missed goal (workspace units): median "
              f"{np.median(closest):.3f}; " + ", ".join(f"{k}: {v}" for k, v in hist.items()))
    dwell_s = [d for r in rows for d in r["dwell"] if d > 0]
    dwell_d = [d for row in demo_dwell for d in row if d > 0]
    if dwell_s and dwell_d:
        print(f"steps inside a goal at its first entry: demonstrations median "
              f"{np.median(dwell_d):.0f} (mean {np.mean(dwell_d):.1f}), samples median "
              f"{np.median(dwell_s):.0f} (mean {np.mean(dwell_s):.1f})")
    return {"benchmark": "generate-diagnose", "model": model, "split": split,
            "samples": n, "ade": round(float(np.mean([r["ade"] for r in rows])), 4),
            "raw_satisfied_pct": round(100 * (n - len(fails)) / max(n, 1), 1),
            "classes": dict(classes), "flags": flags, "closest_median":
            round(float(np.median(closest)), 4) if len(closest) else None,
            "closest_bins": hist, "agree": agree,
            "load_average": round(os.getloadavg()[0], 2)}


if __name__ == "__main__":
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--model", required=True, help="a trained gan run folder")
    p.add_argument("--episodes", type=int, default=40)
    p.add_argument("--samples", type=int, default=16)
    p.add_argument("--split", choices=("val", "test"), default="val")
    a = p.parse_args()
    print(json.dumps(diagnose(a.model, a.episodes, a.samples, a.split)))
