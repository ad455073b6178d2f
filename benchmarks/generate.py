"""Verified generation over all 28 kitchen tasks: where the certified trajectory came from.

For each NatSGLD task, one held-out phrasing goes through ``ltlkit.generate`` with the cached
demo generator (``ltlkit demo`` trains it; without it every trajectory comes from the planner).
Prints, per task, the source (generator / repaired / planner), how many of the generator's
samples satisfied the formula before and after smoothing, and the time; then the share of
certified results (100% by construction: ``generate`` never returns an uncertified trajectory,
and every certificate is re-verified here independently). There is no baseline in
../shared/baselines for this: the paper's pipeline checks neither formula nor bounds, so the
raw-sample satisfaction column is the comparison. Last line: JSON.

    python benchmarks/generate.py [--samples 16] [--vmax 1.0] [--amax 8.0]
"""
from __future__ import annotations

import argparse
import json
import time
from collections import Counter

from ltlkit.errors import InfeasibleError
from ltlkit.generate import generate
from ltlkit.neural.tasks import TASKS
from ltlkit.workspace import Workspace


def run(samples: int = 16, vmax: float = 1.0, amax: float = 8.0) -> dict:
    kitchen = Workspace.kitchen()
    sources: Counter[str] = Counter()
    raw = smoothed = drawn = certified = 0
    t_all = time.perf_counter()
    print(f"{'task':<20} {'source':<10} {'sat raw':>8} {'smoothed':>9} {'s':>6}")
    for task in TASKS:
        text = task.heldout[0]
        t0 = time.perf_counter()
        try:
            g = generate(text, workspace=kitchen, n_samples=samples, vmax=vmax, amax=amax)
        except InfeasibleError as exc:
            sources["none"] += 1
            print(f"{task.label:<20} none: {str(exc).splitlines()[0]}")
            continue
        sources[g.source] += 1
        raw, smoothed = raw + g.counts["satisfied_raw"], smoothed + g.counts["satisfied_smoothed"]
        drawn += g.counts["samples"]
        certified += not g.certificate.verify(g.trajectory, kitchen) and g.certificate.ok
        print(f"{task.label:<20} {g.source:<10} {g.counts['satisfied_raw']:>4}/{samples:<3} "
              f"{g.counts['satisfied_smoothed']:>5}/{samples:<3} {time.perf_counter() - t0:6.1f}")
    n = len(TASKS)
    return {"benchmark": "generate", "tasks": n, "sources": dict(sources),
            "certified_pct": 100.0 * certified / n,
            "samples_satisfied_raw_pct": 100.0 * raw / max(drawn, 1),
            "samples_satisfied_smoothed_pct": 100.0 * smoothed / max(drawn, 1),
            "seconds": round(time.perf_counter() - t_all, 1)}


if __name__ == "__main__":
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--samples", type=int, default=16)
    p.add_argument("--vmax", type=float, default=1.0)
    p.add_argument("--amax", type=float, default=8.0)
    a = p.parse_args()
    print(json.dumps(run(a.samples, a.vmax, a.amax)))
