"""Verified generation over all 28 kitchen tasks: which formula, and where the trajectory came from.

For each NatSGLD task, its first held-out phrasing goes through ``ltlkit.generate`` with the
cached models (``ltlkit demo`` trains the demo generator; ``--model RUN`` names a run folder;
without a generator every trajectory comes from the planner). The bounds are those of the
README's kitchen table: vmax = 0.8, amax = 6.0 per axis, dt = 0.1 (finite semantics).

Per task it prints where the formula came from (the instruction→LTL decoder, or the zero-shot
template classifier), whether that formula is the task's gold formula (Spot equivalence under
finite semantics, ``Formula.equivalent``), whether the returned trajectory satisfies the gold
formula, where the certified trajectory came from (generator / repaired / planner), the blend
weight when a generator sample was pulled toward the plan (``(1 - w)·sample + w·plan``,
``Generation.counts["blend_weight_pct"]``; a repaired sample without a weight went through
keep-in-cell repair instead), how many of the generator's samples satisfied the formula before
and after smoothing, and the time. Then per-source counts, the formula-correctness rate, the
blend weights, and the share of certified results (100% by construction: ``generate`` never
returns an uncertified trajectory; every certificate is re-verified here independently).
There is no baseline in ../shared/baselines for this: the paper's pipeline checks neither
formula nor bounds, so the raw-sample satisfaction column is the comparison. Last line: JSON.

    python benchmarks/generate.py [--samples 16] [--vmax 0.8] [--amax 6.0] [--dt 0.1]
                                  [--model RUN] [--tasks N]
"""
from __future__ import annotations

import argparse
import json
import statistics
import time
from collections import Counter

from ltlkit.errors import InfeasibleError
from ltlkit.generation import generate
from ltlkit.monitor import check
from ltlkit.neural import TASKS
from ltlkit.workspace import Workspace

VMAX, AMAX, DT = 0.8, 6.0, 0.1  # the README kitchen table's bounds


def run(samples: int = 16, vmax: float = VMAX, amax: float = AMAX, dt: float = DT,
        model: str | None = None, n_tasks: int | None = None) -> dict:
    from ltlkit.neural.bundle import ModelBundle

    kitchen = Workspace.kitchen()
    tasks = TASKS[:n_tasks] if n_tasks else TASKS
    bundle = ModelBundle.open(model) or ModelBundle()  # opened once, shared by every task
    print(f"models: {bundle}")
    sources: Counter[str] = Counter()
    correct: Counter[str] = Counter()  # formula equivalent to the gold one, per source
    weights: list[int] = []
    seconds: list[float] = []
    raw = smoothed = drawn = certified = gold_ok = n_correct = 0
    t_all = time.perf_counter()
    print(f"{'task':<20} {'formula by':<10} {'gold?':>5} {'source':<10} {'w%':>4} "
          f"{'gold sat':>8} {'sat raw':>8} {'smoothed':>9} {'s':>6}")
    for task in tasks:
        t0 = time.perf_counter()
        try:
            g = generate(task.heldout[0], workspace=kitchen, n_samples=samples, vmax=vmax,
                         amax=amax, dt=dt, model=bundle)
        except InfeasibleError as exc:
            sources["none"] += 1
            print(f"{task.label:<20} none: {str(exc).splitlines()[0]}")
            continue
        seconds.append(time.perf_counter() - t0)
        is_gold = g.formula.equivalent(task.formula, semantics="finite")
        sat_gold = check(task.formula, g.trajectory, kitchen).ok
        weight = g.counts.get("blend_weight_pct")
        sources[g.source] += 1
        correct[g.source] += is_gold
        n_correct += is_gold
        gold_ok += sat_gold
        if weight is not None:
            weights.append(int(weight))
        raw, smoothed = raw + g.counts["satisfied_raw"], smoothed + g.counts["satisfied_smoothed"]
        drawn += g.counts["samples"]
        certified += not g.certificate.verify(g.trajectory, kitchen) and g.certificate.ok
        n = g.counts["samples"]
        print(f"{task.label:<20} {g.formula_source:<10} {'yes' if is_gold else 'NO':>5} "
              f"{g.source:<10} {'-' if weight is None else weight:>4} "
              f"{'yes' if sat_gold else 'NO':>8} {g.counts['satisfied_raw']:>4}/{n:<3} "
              f"{g.counts['satisfied_smoothed']:>5}/{n:<3} {seconds[-1]:6.1f}")
    n = len(tasks)
    print(f"bounds: vmax {vmax:g}, amax {amax:g} (per axis), dt {dt:g}; {samples} samples per "
          f"task")
    print("sources: " + ", ".join(f"{k} {v} (formula correct {correct[k]})"
                                  for k, v in sorted(sources.items())))
    print(f"formula correct (Spot-equivalent to the gold formula, finite semantics): "
          f"{n_correct}/{n} = {100 * n_correct / n:.1f}%; trajectory satisfies the gold "
          f"formula: {gold_ok}/{n}; certified for its own formula: {certified}/{n}")
    print(f"blend weights (% toward the plan) of the {len(weights)} blended samples: "
          f"{sorted(weights) if weights else 'none'}")
    if seconds:
        print(f"seconds per task: median {statistics.median(seconds):.2f}, "
              f"max {max(seconds):.2f} (the first task includes loading the speech embedder)")
    return {"benchmark": "generate", "tasks": n, "vmax": vmax, "amax": amax, "dt": dt,
            "samples": samples, "sources": dict(sources),
            "formula_correct_by_source": dict(correct),
            "formula_correct_pct": 100.0 * n_correct / n,
            "satisfies_gold_pct": 100.0 * gold_ok / n,
            "certified_pct": 100.0 * certified / n, "blend_weight_pct": sorted(weights),
            "samples_satisfied_raw_pct": 100.0 * raw / max(drawn, 1),
            "samples_satisfied_smoothed_pct": 100.0 * smoothed / max(drawn, 1),
            "seconds_median": round(statistics.median(seconds), 2) if seconds else None,
            "seconds": round(time.perf_counter() - t_all, 1)}


if __name__ == "__main__":
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--samples", type=int, default=16)
    p.add_argument("--vmax", type=float, default=VMAX)
    p.add_argument("--amax", type=float, default=AMAX)
    p.add_argument("--dt", type=float, default=DT)
    p.add_argument("--model", default=None, help="a trained run folder (default: the cache)")
    p.add_argument("--tasks", type=int, default=None, help="only the first N tasks")
    a = p.parse_args()
    print(json.dumps(run(a.samples, a.vmax, a.amax, a.dt, a.model, a.tasks)))
