"""Benchmark: Monitor.check_batch against plain Spot word automata (../shared/baselines).

20 random formulas (the baseline's own: ``spot.randltl`` over a, b, c, d, tree size 12) x
``--traces`` random traces x 50 steps, finite semantics, valuations in, verdicts out. ltlkit's
time includes compiling each formula (Spot translation + export to tables) and checking the
whole batch; the check-only figure is printed too. The baseline (one Spot word automaton and
intersection per trace) runs in the same process on ``--baseline-traces`` traces per formula;
both are normalized per step (steps/s). The baseline's own traces are also checked by ltlkit and
the satisfied counts compared; that run (compiling every formula afresh, then checking the
baseline's ``--baseline-traces`` traces per formula) is timed too, so the ``same workload`` row
compares both on identical work with ltlkit's per-formula compilation spread over as few traces
as the baseline's translation is. The per-formula compile time is printed. Each side is timed
``--repeat`` times and the best run kept (load on a shared machine only ever slows a run
down). The last line is JSON.

    python benchmarks/monitor.py [--traces 10000] [--baseline-traces 50] [--repeat 3]
"""
from __future__ import annotations

import argparse
import json
import random
import time

import _baseline
import numpy as np

LENGTH, N_FORMULAS = 50, 20


def load_baseline():
    return _baseline.load("spot_words")


def baseline_inputs(baseline, n_traces: int, seed: int) -> tuple[list[str], np.ndarray]:
    """The formulas and traces ``baseline.run`` draws, traces as valuations (B, T, 4)."""
    rng = random.Random(seed)
    gen = baseline.spot.randltl(baseline.APS, seed=seed, tree_size=12)
    formulas = [str(next(gen)) for _ in range(N_FORMULAS)]
    letters = np.array([[rng.randrange(1 << len(baseline.APS)) for _ in range(LENGTH)]
                        for _ in range(n_traces)])                          # (B, T)
    vals = (letters[..., None] >> np.arange(len(baseline.APS))) & 1 == 1    # (B, T, 4)
    return formulas, vals


def run_ltlkit(formulas: list[str], vals: np.ndarray, aps: list[str]) -> dict:
    from ltlkit.monitor import Monitor

    compile_s = check_s = 0.0
    satisfied = 0
    for f in formulas:
        t0 = time.perf_counter()
        monitor = Monitor(f, "finite", aps=aps)
        t1 = time.perf_counter()
        satisfied += int(monitor.check_batch(vals).satisfied.sum())
        t2 = time.perf_counter()
        compile_s += t1 - t0
        check_s += t2 - t1
    steps = len(formulas) * vals.shape[0] * vals.shape[1]
    return {"steps": steps, "seconds": compile_s + check_s, "compile_s": compile_s,
            "check_s": check_s, "steps_per_s": steps / (compile_s + check_s),
            "check_steps_per_s": steps / check_s, "satisfied": satisfied}


def _clear_caches() -> None:
    """Forget every compiled formula, so the next Monitor pays Spot translation again."""
    from ltlkit._spot import automata
    from ltlkit.monitor import _compile

    automata.compile_tables.cache_clear()
    automata.finite_automaton.cache_clear()
    _compile.cache_clear()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--traces", type=int, default=10_000, help="traces per formula (ltlkit)")
    parser.add_argument("--baseline-traces", type=int, default=50,
                        help="traces per formula for the (slow) baseline")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--repeat", type=int, default=3,
                        help="best of this many runs for each side (shared machines drift)")
    args = parser.parse_args()
    baseline = load_baseline()

    # agreement on the baseline's own inputs
    formulas, small = baseline_inputs(baseline, args.baseline_traces, args.seed)
    runs = [baseline.run(N_FORMULAS, args.baseline_traces, LENGTH, args.seed)
            for _ in range(args.repeat)]
    base = min(runs, key=lambda r: r["seconds"])
    same = []
    for _ in range(args.repeat):  # the baseline's workload, compiling afresh each time
        _clear_caches()
        same.append(run_ltlkit(formulas, small, baseline.APS))
    same_work = min(same, key=lambda r: r["seconds"])
    agree = same_work["satisfied"] == base["satisfied"]

    rng = np.random.default_rng(args.seed)
    vals = rng.random((args.traces, LENGTH, len(baseline.APS))) < 0.5        # (B, T, 4)
    measured = []
    for _ in range(args.repeat):  # caches cleared: every repeat compiles again
        _clear_caches()
        measured.append(run_ltlkit(formulas, vals, baseline.APS))
    ours = min(measured, key=lambda r: r["seconds"])
    ours["check_s"] = min(r["check_s"] for r in measured)
    ours["check_steps_per_s"] = ours["steps"] / ours["check_s"]

    ratio = ours["steps_per_s"] / base["steps_per_s"]
    same_ratio = same_work["steps_per_s"] / base["steps_per_s"]
    rows = [("spot_words (baseline)", base["steps"], base["seconds"], base["steps_per_s"]),
            ("ltlkit same workload", same_work["steps"], same_work["seconds"],
             same_work["steps_per_s"]),
            ("ltlkit compile+check", ours["steps"], ours["seconds"], ours["steps_per_s"]),
            ("ltlkit check only", ours["steps"], ours["check_s"], ours["check_steps_per_s"])]
    print(f"{'':24} {'steps':>10} {'seconds':>9} {'steps/s':>14} {'vs baseline':>12}")
    for name, steps, seconds, rate in rows:
        print(f"{name:24} {steps:>10} {seconds:>9.3f} {rate:>14,.0f} "
              f"{rate / base['steps_per_s']:>11,.0f}x")
    print(f"compile: {ours['compile_s'] / N_FORMULAS * 1e3:.1f} ms per formula "
          f"({ours['compile_s']:.2f} s of {ours['seconds']:.2f} s at {args.traces} traces, "
          f"{same_work['compile_s']:.2f} s of {same_work['seconds']:.2f} s at "
          f"{args.baseline_traces})")
    print(f"ratio (compile+check vs baseline, per step): {ratio:,.0f}x at {args.traces} traces "
          f"per formula, {same_ratio:,.0f}x on the baseline's own {args.baseline_traces}; "
          f"verdicts agree with baseline on its traces: {agree}")
    print(json.dumps({"benchmark": "monitor", "formulas": N_FORMULAS, "traces": args.traces,
                      "length": LENGTH, "baseline_traces": args.baseline_traces,
                      "repeat": args.repeat,
                      "steps_per_s": ours["steps_per_s"],
                      "check_steps_per_s": ours["check_steps_per_s"],
                      "baseline_steps_per_s": base["steps_per_s"], "ratio": ratio,
                      "ratio_check_only": ours["check_steps_per_s"] / base["steps_per_s"],
                      "ratio_same_workload": same_ratio,
                      "compile_ms_per_formula": ours["compile_s"] / N_FORMULAS * 1e3,
                      "agree": agree}))


if __name__ == "__main__":
    main()
