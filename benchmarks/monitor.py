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
down). The last line is JSON. The baseline's own workload is also timed in CPU seconds
(``time.process_time``, best of ``--repeat``), the steadier ratio on a loaded machine.

Rows: the baseline's own workload (``--baseline-traces`` per formula, every formula compiled
afresh) on the numpy path that a fresh process takes (``engine="auto"``), the same plus the
one-time kernel set-up (numba import and load), on the compiled kernel once loaded, with
the tables read from the on-disk cache (``cache_dir``, written by an earlier run), and
verdicts only (``ltlkit.monitor.satisfied_batch``: the formula evaluated directly over the
batch, no automaton, every formula parsed afresh; what the baseline computes); then
``--traces`` per formula at steady state on the compiled kernel (compilation of every formula
included) and check only, and the numpy path for comparison.

    python benchmarks/monitor.py [--traces 10000] [--baseline-traces 50] [--repeat 3]
    python benchmarks/monitor.py --break-even   # satisfied_batch: direct vs automaton by size
"""
from __future__ import annotations

import argparse
import json
import os
import random
import tempfile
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


def run_ltlkit(formulas: list[str], vals: np.ndarray, aps: list[str],
               engine: str = "auto", cache_dir: str | None = None) -> dict:
    from ltlkit.monitor import Monitor

    compile_s = check_s = 0.0
    satisfied = 0
    cpu = time.process_time()
    for f in formulas:
        t0 = time.perf_counter()
        monitor = Monitor(f, "finite", aps=aps, cache_dir=cache_dir)
        t1 = time.perf_counter()
        satisfied += int(monitor.check_batch(vals, engine=engine).satisfied.sum())
        t2 = time.perf_counter()
        compile_s += t1 - t0
        check_s += t2 - t1
    cpu = time.process_time() - cpu
    steps = len(formulas) * vals.shape[0] * vals.shape[1]
    return {"steps": steps, "seconds": compile_s + check_s, "cpu_s": cpu, "compile_s": compile_s,
            "check_s": check_s, "steps_per_s": steps / (compile_s + check_s),
            "check_steps_per_s": steps / check_s, "satisfied": satisfied}


def run_direct(formulas: list[str], vals: np.ndarray, aps: list[str],
               engine: str = "direct") -> dict:
    """``satisfied_batch`` per formula (verdicts only): parsing and evaluation timed."""
    from ltlkit.monitor import satisfied_batch

    satisfied = 0
    cpu = time.process_time()
    start = time.perf_counter()
    for f in formulas:
        satisfied += int(satisfied_batch(f, vals, aps=aps, engine=engine).sum())
    seconds = time.perf_counter() - start
    cpu = time.process_time() - cpu
    steps = len(formulas) * vals.shape[0] * vals.shape[1]
    return {"steps": steps, "seconds": seconds, "cpu_s": cpu, "compile_s": 0.0,
            "check_s": seconds, "steps_per_s": steps / seconds, "check_steps_per_s":
            steps / seconds, "satisfied": satisfied}


def timed_direct(formulas: list[str], vals: np.ndarray, aps: list[str], repeat: int,
                 engine: str = "direct") -> dict:
    """Best of ``repeat`` runs of :func:`run_direct`, every formula parsed afresh."""
    runs = []
    for _ in range(repeat):
        _clear_caches()
        runs.append(run_direct(formulas, vals, aps, engine))
    return best(runs)


def break_even(formulas: list[str], aps: list[str], repeat: int, seed: int) -> None:
    """Per batch size, ``satisfied_batch`` direct against the automaton (compiled afresh, the
    path ``auto`` takes past ``DIRECT_MAX_WORK``), per formula and per node-step."""
    from ltlkit._spot.ltlf_eval import program
    from ltlkit.monitor import DIRECT_MAX_WORK

    nodes = np.mean([len(program(f).code) for f in formulas])
    rng = np.random.default_rng(seed)
    print(f"mean formula size {nodes:.1f} instructions; DIRECT_MAX_WORK = {DIRECT_MAX_WORK:,} "
          f"node-steps")
    print(f"{'traces':>7} {'node-steps':>11} {'direct ms':>10} {'automaton ms':>13} {'winner':>9}")
    for n in (10, 50, 100, 200, 500, 1000, 2000, 5000):
        vals = rng.random((n, LENGTH, len(aps))) < 0.5
        direct = timed_direct(formulas, vals, aps, repeat, "direct")["seconds"]
        auto = timed_direct(formulas, vals, aps, repeat, "automaton")["seconds"]
        winner = "direct" if direct < auto else "automaton"
        print(f"{n:>7} {n * LENGTH * nodes:>11,.0f} {direct / len(formulas) * 1e3:>10.3f} "
              f"{auto / len(formulas) * 1e3:>13.3f} {winner:>9}")


def _clear_caches() -> None:
    """Forget every compiled formula, so the next Monitor pays Spot translation again."""
    from ltlkit import _monitor_run, monitor
    from ltlkit._spot import automata, ltlf_eval

    ltlf_eval.program.cache_clear()

    automata._finite_dfa.cache_clear()
    automata.compile_tables.cache_clear()
    automata._facts.cache_clear()
    automata._finite_automaton.cache_clear()
    monitor._compile.cache_clear()
    monitor._kernel_tables.cache_clear()
    monitor._word_tables.cache_clear()
    _monitor_run.dense_successors.cache_clear()


def kernel_setup_s(aps: list[str]) -> float:
    """Seconds of the first compiled check in this process: importing numba and loading the
    kernel from numba's on-disk cache (compiling it, the very first time on a machine)."""
    from ltlkit.monitor import Monitor

    monitor = Monitor("a U b", aps=aps)
    one = np.zeros((1, 2, len(aps)), dtype=bool)
    start = time.perf_counter()
    monitor.check_batch(one, engine="compiled")
    return time.perf_counter() - start


def best(runs: list[dict]) -> dict:
    """The fastest run, with the fastest check-only time of all runs."""
    out = dict(min(runs, key=lambda r: r["seconds"]))
    out["check_s"] = min(r["check_s"] for r in runs)
    out["check_steps_per_s"] = out["steps"] / out["check_s"]
    out["cpu_s"] = min(r["cpu_s"] for r in runs)
    return out


def baseline_run(baseline, n_traces: int, seed: int) -> dict:
    """One run of the baseline, with its CPU time (``cpu_s``) beside its wall time."""
    cpu = time.process_time()
    out = baseline.run(N_FORMULAS, n_traces, LENGTH, seed)
    return {**out, "cpu_s": time.process_time() - cpu}


def timed(formulas: list[str], vals: np.ndarray, aps: list[str], engine: str,
          repeat: int, cache_dir: str | None = None) -> dict:
    """Best of ``repeat`` runs, each compiling every formula afresh (in-process caches
    cleared; with ``cache_dir`` the tables come from that on-disk cache once written)."""
    runs = []
    for _ in range(repeat):
        _clear_caches()
        runs.append(run_ltlkit(formulas, vals, aps, engine, cache_dir))
    return best(runs)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--traces", type=int, default=10_000, help="traces per formula (ltlkit)")
    parser.add_argument("--baseline-traces", type=int, default=50,
                        help="traces per formula for the (slow) baseline")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--repeat", type=int, default=3,
                        help="best of this many runs for each side (shared machines drift)")
    parser.add_argument("--break-even", action="store_true",
                        help="only time satisfied_batch's direct evaluation against the "
                             "automaton per batch size (where DIRECT_MAX_WORK comes from)")
    args = parser.parse_args()
    baseline = load_baseline()
    aps = baseline.APS
    if args.break_even:
        break_even(baseline_inputs(baseline, 1, args.seed)[0], aps, args.repeat, args.seed)
        return

    formulas, small = baseline_inputs(baseline, args.baseline_traces, args.seed)
    runs = [baseline_run(baseline, args.baseline_traces, args.seed) for _ in range(args.repeat)]
    base = min(runs, key=lambda r: r["seconds"])
    base_cpu = min(r["cpu_s"] for r in runs)
    # the baseline's own workload, nothing loaded yet: engine auto takes the numpy path here
    same = timed(formulas, small, aps, "auto", args.repeat)
    setup = kernel_setup_s(aps)              # numba import + kernel load, once per process
    same_kernel = timed(formulas, small, aps, "compiled", args.repeat)
    with tempfile.TemporaryDirectory() as folder:  # tables translated once, read from disk
        run_ltlkit(formulas, small, aps, "compiled", folder)
        same_disk = timed(formulas, small, aps, "compiled", args.repeat, folder)
    direct = timed_direct(formulas, small, aps, args.repeat)  # verdicts only, no automaton
    agree = (same["satisfied"] == base["satisfied"] == same_kernel["satisfied"]
             == same_disk["satisfied"] == direct["satisfied"])

    rng = np.random.default_rng(args.seed)
    vals = rng.random((args.traces, LENGTH, len(aps))) < 0.5                # (B, T, 4)
    ours = timed(formulas, vals, aps, "compiled", args.repeat)
    numpy_path = timed(formulas, vals, aps, "numpy", args.repeat)
    agree = agree and ours["satisfied"] == numpy_path["satisfied"]

    rate = base["steps_per_s"]
    rows = [("spot_words (baseline)", base["steps"], base["seconds"], rate),
            ("same workload, numpy", same["steps"], same["seconds"], same["steps_per_s"]),
            ("same workload, +kernel", same["steps"], same["seconds"] + setup,
             same["steps"] / (same["seconds"] + setup)),
            ("same workload, compiled", same_kernel["steps"], same_kernel["seconds"],
             same_kernel["steps_per_s"]),
            ("  tables from disk cache", same_disk["steps"], same_disk["seconds"],
             same_disk["steps_per_s"]),
            ("same workload, verdicts only", direct["steps"], direct["seconds"],
             direct["steps_per_s"]),
            (f"{args.traces} traces, compiled", ours["steps"], ours["seconds"],
             ours["steps_per_s"]),
            ("  check only", ours["steps"], ours["check_s"], ours["check_steps_per_s"]),
            (f"{args.traces} traces, numpy", numpy_path["steps"], numpy_path["seconds"],
             numpy_path["steps_per_s"]),
            ("  check only", numpy_path["steps"], numpy_path["check_s"],
             numpy_path["check_steps_per_s"])]
    print(f"{'':28} {'steps':>10} {'seconds':>9} {'steps/s':>14} {'vs baseline':>12}")
    for name, steps, seconds, r in rows:
        print(f"{name:28} {steps:>10} {seconds:>9.3f} {r:>14,.0f} {r / rate:>11,.0f}x")
    print(f"compile: {ours['compile_s'] / N_FORMULAS * 1e3:.2f} ms per formula; kernel set-up "
          f"(numba import + load, once per process): {setup:.3f} s; verdicts agree with the "
          f"baseline on its traces and numpy = compiled: {agree}; load average "
          f"{os.getloadavg()[0]:.2f}")
    cpu = {"numpy": base_cpu / same["cpu_s"], "compiled": base_cpu / same_kernel["cpu_s"],
           "disk_cache": base_cpu / same_disk["cpu_s"], "direct": base_cpu / direct["cpu_s"]}
    print(f"CPU-time ratios on the baseline's own workload (steadier under load; CPU seconds, "
          f"best of {args.repeat}): numpy {cpu['numpy']:.1f}x, compiled {cpu['compiled']:.1f}x, "
          f"tables from disk cache {cpu['disk_cache']:.1f}x, verdicts only (satisfied_batch, "
          f"direct) {cpu['direct']:.1f}x; baseline {base_cpu:.3f} s, "
          f"ltlkit numpy {same['cpu_s']:.4f} s, compiled {same_kernel['cpu_s']:.4f} s")
    print(json.dumps({"benchmark": "monitor", "formulas": N_FORMULAS, "traces": args.traces,
                      "length": LENGTH, "baseline_traces": args.baseline_traces,
                      "repeat": args.repeat, "baseline_steps_per_s": rate,
                      "steps_per_s": ours["steps_per_s"],
                      "check_steps_per_s": ours["check_steps_per_s"],
                      "ratio": ours["steps_per_s"] / rate,
                      "ratio_check_only": ours["check_steps_per_s"] / rate,
                      "ratio_same_workload": same["steps_per_s"] / rate,
                      "ratio_same_workload_compiled": same_kernel["steps_per_s"] / rate,
                      "ratio_same_workload_disk_cache": same_disk["steps_per_s"] / rate,
                      "ratio_same_workload_direct": direct["steps_per_s"] / rate,
                      "cpu_ratio_same_workload_direct": cpu["direct"],
                      "cpu_ratio_same_workload": cpu["numpy"],
                      "cpu_ratio_same_workload_compiled": cpu["compiled"],
                      "cpu_ratio_same_workload_disk_cache": cpu["disk_cache"],
                      "load": os.getloadavg()[0],
                      "ratio_numpy": numpy_path["steps_per_s"] / rate,
                      "kernel_setup_s": setup,
                      "compile_ms_per_formula": ours["compile_s"] / N_FORMULAS * 1e3,
                      "agree": agree}))


if __name__ == "__main__":
    main()
