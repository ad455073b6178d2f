"""Benchmark: the box smoother's exact solvers against the CVXPY baseline (../shared/baselines).

All solve the same problem (min ||x - y||² s.t. start point, per-axis |Δx| <= vmax dt,
|Δ²x| <= amax dt²) on trajectories from the baseline's own generator (T = 50, d = 2,
dt = 0.1, vmax = 1, amax = 2). ltlkit smooths ``--n`` trajectories in one batch call, twice per
solver: the first call includes the solver's one-time set-up (for ``solver="numpy"``, what
``solver="auto"`` runs here: importing the batched numpy solver and forming its matrices; for
``solver="kernel"``: importing numba and loading the compiled kernel from its cache, or
compiling it on a machine's first run) and is reported in its own row, ``incl. set-up``, with
its ratio; the second is the steady state. The OSQP-only path (``solver="osqp"``) is timed too.
Two rows run in fresh processes, as a user runs them: ``Smoother(...).project`` with the
default ``solver="auto"`` on ``--small`` trajectories and on all ``--n``, every set-up included
(the import of ltlkit.synthesis left out, as the baseline's import of CVXPY is). The baseline
(one CVXPY problem built and solved per trajectory) runs on the first ``--baseline-n`` of them,
before and after ltlkit; the faster run is kept (on a loaded machine the conservative choice).
All are reported per trajectory. Worst bound excess is measured independently from the
returned points. Wall time and process CPU time are both reported; the ratio is given for each
(on a shared, busy machine the CPU-time ratio is the steadier one). The last line is JSON.

    python benchmarks/smooth.py [--n 1000] [--baseline-n 100] [--seed 0] [--break-even]

``--break-even`` measures only what ``solver="auto"`` chooses by: the batch size below which a
compiled kernel already loaded beats the numpy solver (``smoother_exact.
KERNEL_WARM_MAX_PROBLEMS``), and whether loading the kernel ever pays for itself.
"""
from __future__ import annotations

import argparse
import json
import time

import _baseline
import numpy as np

T, DIM, DT, VMAX, AMAX = 50, 2, 0.1, 1.0, 2.0


def load_baseline():
    return _baseline.load("cvxpy_smooth")


def worst_excess(points: np.ndarray) -> float:
    """max over trajectories of (max |Δx|/dt - vmax, max |Δ²x|/dt² - amax), as the baseline."""
    v = np.abs(np.diff(points, axis=1)).max(axis=(1, 2)) / DT
    a = np.abs(np.diff(points, 2, axis=1)).max(axis=(1, 2)) / DT / DT
    return float(max((v - VMAX).max(), (a - AMAX).max()))


def run_ltlkit(ys: np.ndarray, solver: str) -> dict:
    from ltlkit.synthesis import Smoother

    start, cpu = time.perf_counter(), time.process_time()
    Smoother(T, DT, VMAX, AMAX, solver=solver).project(ys)  # set-up: kernel load / OSQP setup
    first, first_cpu = time.perf_counter() - start, time.process_time() - cpu
    start, cpu = time.perf_counter(), time.process_time()
    result = Smoother(T, DT, VMAX, AMAX, solver=solver).project(ys)
    seconds, cpu = time.perf_counter() - start, time.process_time() - cpu
    return {"trajectories": len(ys), "seconds": seconds, "first_call_seconds": first,
            "ms_per_trajectory": seconds / len(ys) * 1e3,
            "cpu_ms_per_trajectory": cpu / len(ys) * 1e3,
            "first_call_ms_per_trajectory": first / len(ys) * 1e3,
            "first_call_cpu_ms_per_trajectory": first_cpu / len(ys) * 1e3,
            "worst_excess": worst_excess(result.points), "status": result.status,
            "iterations_per_trajectory": result.iterations / len(ys)}


def run_baseline(baseline, n: int, seed: int) -> dict:
    """One run of the CVXPY baseline on the first ``n`` trajectories, with its CPU time."""
    import warnings

    with warnings.catch_warnings():  # the baseline's "solution may be inaccurate" warnings
        warnings.simplefilter("ignore")
        cpu = time.process_time()
        theirs = baseline.run(n=n, length=T, dt=DT, vmax=VMAX, amax=AMAX, seed=seed)
        theirs["cpu_ms_per_trajectory"] = (time.process_time() - cpu) / n * 1e3
    return theirs


_KERNEL_PROBE = """
import time
t = time.perf_counter()
import numpy as np
from ltlkit.synthesis import _exact_kernel
k = _exact_kernel.AxisKernel({T}, {DV}, {DA})
k.solve(np.zeros((1, {T} - 1)))
print(time.perf_counter() - t)
"""


_SMALL_PROBE = """
import json, sys, time
import numpy as np
from ltlkit.synthesis import Smoother
ys = np.array(json.loads(sys.stdin.read()))
t = time.perf_counter()
r = Smoother({T}, {DT}, {VMAX}, {AMAX}).project(ys)
print(json.dumps({{"first_s": time.perf_counter() - t, "status": r.status}}))
"""


def small_job(ys: np.ndarray, repeat: int = 3) -> dict:
    """A job as a user runs it: ``Smoother(...).project`` of ``ys`` with the default
    ``solver="auto"``, the first call in a fresh process (every set-up it pays included; the
    import of ltlkit.synthesis left out, as the baseline's import of CVXPY is); the median of
    ``repeat`` fresh processes."""
    import os
    import statistics
    import subprocess
    import sys

    code = _SMALL_PROBE.format(T=T, DT=DT, VMAX=VMAX, AMAX=AMAX)
    env = dict(os.environ)
    env.pop("PYTHONDONTWRITEBYTECODE", None)
    runs = []
    for _ in range(repeat):
        out = subprocess.run([sys.executable, "-c", code], input=json.dumps(ys.tolist()),
                             capture_output=True, text=True, check=True, env=env, timeout=300)
        runs.append(json.loads(out.stdout.strip().splitlines()[-1])["first_s"])
    return {"trajectories": len(ys), "first_call_s": statistics.median(runs), "runs_s": runs}


def break_even(ys: np.ndarray, repeat: int = 3) -> dict:
    """Per axis problem, the numpy batch solver against the loaded kernel at several batch
    sizes (best of ``repeat``, both in this process), and the kernel's load time in a fresh
    process: the warm crossover, and the batch size from which loading the kernel would pay
    (none where the numpy solver is the faster one per problem on large batches)."""
    import os
    import subprocess
    import sys

    from ltlkit.synthesis._batch_exact import BatchExact
    from ltlkit.synthesis._exact_kernel import AxisKernel

    dv, da = VMAX * DT, AMAX * DT * DT
    Y = (ys[:, 1:] - ys[:, :1]).transpose(0, 2, 1).reshape(-1, T - 1)  # (2n, T-1)
    numpy_solver, kernel = BatchExact(T, dv, da), AxisKernel(T, dv, da)
    kernel.solve(Y[:1])
    rows = []
    for size in (20, 50, 100, 200, 400, 800, 1200, 1600, 2000):
        if size > len(Y):
            break
        cost = {}
        for name, solve in (("numpy", numpy_solver.solve), ("kernel", kernel.solve)):
            best = float("inf")
            for _ in range(repeat):
                start = time.perf_counter()
                solve(Y[:size])
                best = min(best, time.perf_counter() - start)
            cost[name] = best / size
        rows.append({"problems": size, "numpy_us": cost["numpy"] * 1e6,
                     "kernel_us": cost["kernel"] * 1e6})
    slower = [r["problems"] for r in rows if r["numpy_us"] > r["kernel_us"]]
    crossover = max(slower) if slower else 0
    env = dict(os.environ)
    env.pop("PYTHONDONTWRITEBYTECODE", None)
    code = _KERNEL_PROBE.format(T=T, DV=dv, DA=da)
    loads = [float(subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                                  check=True, env=env, timeout=600).stdout.split()[-1])
             for _ in range(2)]
    load = min(loads)
    gain = (rows[-1]["numpy_us"] - rows[-1]["kernel_us"]) * 1e-6  # s per problem, large batch
    pays = load / gain if gain > 0 else None
    return {"sizes": rows, "kernel_faster_up_to": crossover, "kernel_load_s": load,
            "kernel_load_pays_from_problems": pays, "load": os.getloadavg()[0]}


def _row(name: str, r: dict, base_ms: float, first: bool = False) -> None:
    ms = r["first_call_ms_per_trajectory"] if first else r["ms_per_trajectory"]
    cpu = r["first_call_cpu_ms_per_trajectory"] if first else r["cpu_ms_per_trajectory"]
    excess = "-" if first else f"{float(r['worst_excess']):.2e}"
    print(f"{name:52s} {r['trajectories']:12d} {ms:9.3f} {cpu:12.3f} {excess:>13s} "
          f"{base_ms / ms:8.1f}x")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--n", type=int, default=1000, help="trajectories for ltlkit")
    parser.add_argument("--baseline-n", type=int, default=100,
                        help="trajectories for the (slow) baseline")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--small", type=int, default=10,
                        help="trajectories of the small-job row (fresh process, set-up "
                             "included; 0: skip)")
    parser.add_argument("--break-even", action="store_true",
                        help="only measure solver='auto''s break-even between the numpy solver "
                             "and the compiled kernel (smoother_exact.KERNEL_WARM_MAX_PROBLEMS)")
    args = parser.parse_args()
    baseline = load_baseline()
    ys = baseline.noisy_trajectories(args.n, T, args.seed)  # (n, T, 2)
    if args.break_even:
        r = break_even(ys)
        for row in r["sizes"]:
            print(f"{row['problems']:6d} axis problems: numpy {row['numpy_us']:7.1f} us, "
                  f"kernel {row['kernel_us']:7.1f} us per problem")
        pays = r["kernel_load_pays_from_problems"]
        print(f"a loaded kernel is faster up to {r['kernel_faster_up_to']} axis problems; "
              f"loading it in a fresh process takes {r['kernel_load_s']:.2f} s, which "
              + (f"pays from {pays:.0f} axis problems" if pays else "never pays (the numpy "
                 "solver is faster per problem on large batches)")
              + f" (load {r['load']:.2f})")
        print(json.dumps({"benchmark": "smooth_break_even", **r}))
        return
    before = run_baseline(baseline, args.baseline_n, args.seed)
    ours = run_ltlkit(ys, "numpy")  # what solver="auto" runs here (no kernel loaded yet)
    kernel = run_ltlkit(ys, "kernel")
    osqp_only = run_ltlkit(ys, "osqp")
    theirs = min(before, run_baseline(baseline, args.baseline_n, args.seed),
                 key=lambda r: r["ms_per_trajectory"])
    base = theirs["ms_per_trajectory"]
    ratio = base / ours["ms_per_trajectory"]
    cpu_ratio = theirs["cpu_ms_per_trajectory"] / ours["cpu_ms_per_trajectory"]
    print(f"{'method':52s} {'trajectories':>12s} {'ms/traj':>9s} {'cpu ms/traj':>12s} "
          f"{'worst excess':>13s} {'speed-up':>9s}")
    _row("ltlkit numpy solver (solver='auto' here), steady", ours, base)
    _row("ltlkit numpy solver, first call (incl. set-up)", ours, base, first=True)
    _row("ltlkit compiled kernel (solver='kernel'), steady", kernel, base)
    _row("ltlkit kernel, first call (incl. set-up)", kernel, base, first=True)
    _row("ltlkit OSQP (solver='osqp'), steady", osqp_only, base)
    _row("baseline cvxpy_smooth (CVXPY + OSQP)", theirs, base)
    setup_ratio = base / ours["first_call_ms_per_trajectory"]
    kernel_ratio = base / kernel["ms_per_trajectory"]
    kernel_setup_ratio = base / kernel["first_call_ms_per_trajectory"]
    worst = max(ours["worst_excess"], kernel["worst_excess"])
    print(f"speed-up, numpy solver: {ratio:.1f}x wall, {cpu_ratio:.1f}x CPU steady state "
          f"(target >= 300x); {setup_ratio:.1f}x wall on the first call, set-up included "
          f"(target >= 100x); kernel {kernel_ratio:.1f}x steady, {kernel_setup_ratio:.1f}x "
          f"first call; worst excess {worst:.2e} (target <= 1e-9)")
    fresh = {}
    for label, count in (("small job", args.small), ("full batch", args.n)):
        if not count:
            continue
        job = small_job(ys[:count])
        job["speedup"] = base * job["trajectories"] / (1e3 * job["first_call_s"])
        fresh[label] = job
        target = " (target >= 30x)" if label == "small job" else " (target >= 100x)"
        print(f"{label}: {job['trajectories']} trajectories with solver='auto' (the default), "
              f"the first call in a fresh process, set-up included: "
              f"{1e3 * job['first_call_s']:.1f} ms (median of 3) against "
              f"{base * job['trajectories']:.0f} ms for the baseline: "
              f"{job['speedup']:.1f}x{target}")
    osqp_ratio = base / osqp_only["ms_per_trajectory"]
    print(f"OSQP-only path: {osqp_ratio:.1f}x wall; one-time set-up of the kernel's first call: "
          f"{kernel['first_call_seconds'] - kernel['seconds']:.2f} s (importing numba, loading "
          f"the kernel from its cache, or compiling it on a machine's first run)")
    import os

    print(json.dumps({"benchmark": "smooth", "T": T, "d": DIM, "ltlkit": ours,
                      "ltlkit_kernel": kernel, "ltlkit_osqp_only": osqp_only,
                      "speedup_osqp_only": osqp_ratio, "speedup_kernel": kernel_ratio,
                      "speedup_kernel_incl_setup": kernel_setup_ratio,
                      "baseline": {k: (float(v) if isinstance(v, np.floating) else v)
                                   for k, v in theirs.items()},
                      "speedup": ratio, "speedup_cpu": cpu_ratio,
                      "speedup_incl_setup": setup_ratio,
                      "small_job": fresh.get("small job"), "full_batch_fresh": fresh.get(
                          "full batch"), "target_speedup": 300.0, "load": os.getloadavg()[0],
                      "meets_target": bool(ratio >= 300 and worst <= 1e-9)}))


if __name__ == "__main__":
    main()
