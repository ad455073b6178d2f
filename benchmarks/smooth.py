"""Benchmark: the OSQP box smoother against the CVXPY baseline (../shared/baselines).

Both solve the same problem (min ||x - y||² s.t. start point, per-axis |Δx| <= vmax dt,
|Δ²x| <= amax dt²) on trajectories from the baseline's own generator (T = 50, d = 2,
dt = 0.1, vmax = 1, amax = 2). ltlkit smooths ``--n`` trajectories in one batch call, twice: the
first call includes the one-time set-up (loading the compiled kernel from numba's cache, or
compiling it on a machine's first run) and is reported in its own row, ``incl. set-up``, with
its ratio; the second is the steady state of the headline ratio. The OSQP-only path
(``solver="osqp"``) is timed too. The baseline (one CVXPY problem built and solved per
trajectory) runs on the first ``--baseline-n`` of them, before and after ltlkit; the faster
run is kept (on a loaded machine the conservative choice). All are reported per trajectory.
Worst bound excess is measured independently from the returned points. Wall time and process
CPU time are both reported; the ratio is given for each (on a shared, busy machine the
CPU-time ratio is the fairer one). The last line is JSON.

    python benchmarks/smooth.py [--n 1000] [--baseline-n 100] [--seed 0] [--break-even]

``--break-even`` measures only where ``solver="auto"`` should stop using the set-up-free dense
solver for small batches (``smoother_box.DENSE_MAX_PROBLEMS``).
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


_OSQP_PROBE = """
import json, sys, time
import numpy as np
t = time.perf_counter()
from ltlkit.synthesis import Smoother
ys = np.array(json.loads(sys.stdin.read()))
Smoother({T}, {DT}, {VMAX}, {AMAX}, solver="osqp").project(ys[:1])
first = time.perf_counter() - t
s = Smoother({T}, {DT}, {VMAX}, {AMAX}, solver="osqp")
s.project(ys[:1])
t = time.perf_counter()
s.project(ys)
print(json.dumps({{"first_s": first, "per_traj_s": (time.perf_counter() - t) / len(ys)}}))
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
    """A small job as a user runs it: ``Smoother(...).project`` of ``ys`` with the default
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


def break_even(ys: np.ndarray) -> dict:
    """The batch size (axis problems) below which the set-up-free dense solver beats OSQP in a
    fresh process: OSQP's first-call cost (importing osqp and scipy, set-up) over the dense
    solver's extra cost per problem, on the baseline's trajectories."""
    import os
    import subprocess
    import sys

    from ltlkit.synthesis._small_exact import AxisDense

    solver = AxisDense(T, VMAX * DT, AMAX * DT * DT)
    sample = ys[:40]
    start = time.perf_counter()
    for y in sample:
        for k in range(DIM):
            assert solver.solve(y[1:, k] - y[0, k]) is not None
    dense = (time.perf_counter() - start) / (len(sample) * DIM)
    code = _OSQP_PROBE.format(T=T, DT=DT, VMAX=VMAX, AMAX=AMAX)
    env = dict(os.environ)
    env.pop("PYTHONDONTWRITEBYTECODE", None)
    out = subprocess.run([sys.executable, "-c", code], input=json.dumps(sample.tolist()),
                         capture_output=True, text=True, check=True, env=env, timeout=300)
    probe = json.loads(out.stdout.strip().splitlines()[-1])
    osqp_problem = probe["per_traj_s"] / DIM
    setup = probe["first_s"] - probe["per_traj_s"]
    problems = setup / max(dense - osqp_problem, 1e-9)
    return {"dense_ms_per_problem": dense * 1e3, "osqp_ms_per_problem": osqp_problem * 1e3,
            "osqp_first_call_s": probe["first_s"], "break_even_problems": problems,
            "load": os.getloadavg()[0]}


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
                        help="only measure the dense solver's break-even against OSQP's "
                             "set-up (smoother_box.DENSE_MAX_PROBLEMS)")
    args = parser.parse_args()
    baseline = load_baseline()
    ys = baseline.noisy_trajectories(args.n, T, args.seed)  # (n, T, 2)
    if args.break_even:
        r = break_even(ys)
        print(f"dense {r['dense_ms_per_problem']:.2f} ms per axis problem, OSQP "
              f"{r['osqp_ms_per_problem']:.2f} ms once set up; OSQP's first call in a fresh "
              f"process {r['osqp_first_call_s']:.2f} s: break-even at "
              f"{r['break_even_problems']:.0f} axis problems (load {r['load']:.2f})")
        print(json.dumps({"benchmark": "smooth_break_even", **r}))
        return
    before = run_baseline(baseline, args.baseline_n, args.seed)
    ours = run_ltlkit(ys, "kernel")
    osqp_only = run_ltlkit(ys, "osqp")
    theirs = min(before, run_baseline(baseline, args.baseline_n, args.seed),
                 key=lambda r: r["ms_per_trajectory"])
    ratio = theirs["ms_per_trajectory"] / ours["ms_per_trajectory"]
    cpu_ratio = theirs["cpu_ms_per_trajectory"] / ours["cpu_ms_per_trajectory"]
    rows = [("ltlkit Smoother (box, solver='kernel')", ours),
            ("ltlkit Smoother (box, solver='osqp')", osqp_only),
            ("baseline cvxpy_smooth (CVXPY + OSQP)", theirs)]
    print(f"{'method':44s} {'trajectories':>12s} {'ms/traj':>9s} {'cpu ms/traj':>12s} "
          f"{'worst excess':>13s} {'speed-up':>9s}")
    for name, r in rows:
        print(f"{name:44s} {r['trajectories']:12d} {r['ms_per_trajectory']:9.3f} "
              f"{r['cpu_ms_per_trajectory']:12.3f} {float(r['worst_excess']):13.2e} "
              f"{theirs['ms_per_trajectory'] / r['ms_per_trajectory']:8.1f}x")
    setup_ms = ours["first_call_ms_per_trajectory"]
    setup_ratio = theirs["ms_per_trajectory"] / setup_ms
    print(f"{'ltlkit kernel, first call (incl. set-up)':44s} {ours['trajectories']:12d} "
          f"{setup_ms:9.3f} {ours['first_call_cpu_ms_per_trajectory']:12.3f} {'-':>13s} "
          f"{setup_ratio:8.1f}x")
    print(f"speed-up: {ratio:.1f}x wall, {cpu_ratio:.1f}x CPU (target >= 100x) steady state; "
          f"{setup_ratio:.1f}x wall including the one-time set-up; ltlkit worst "
          f"excess {ours['worst_excess']:.2e} (target <= 1e-6)")
    small = small_job(ys[:args.small]) if args.small else None
    if small is not None:
        small_ratio = theirs["ms_per_trajectory"] * small["trajectories"] / (
            1e3 * small["first_call_s"])
        small["speedup"] = small_ratio
        print(f"small job: {small['trajectories']} trajectories with solver='auto' (the "
              f"default), the first call in a fresh process, set-up included: "
              f"{1e3 * small['first_call_s']:.1f} ms (median of 3) against "
              f"{theirs['ms_per_trajectory'] * small['trajectories']:.0f} ms for the baseline: "
              f"{small_ratio:.1f}x (target >= 30x)")
    osqp_ratio = theirs["ms_per_trajectory"] / osqp_only["ms_per_trajectory"]
    print(f"OSQP-only path: {osqp_ratio:.1f}x wall; one-time set-up of the first call: "
          f"{ours['first_call_seconds'] - ours['seconds']:.2f} s (loading the kernel from numba's "
          f"cache, or compiling it on a machine's first run)")
    print(json.dumps({"benchmark": "smooth", "T": T, "d": DIM, "ltlkit": ours,
                      "ltlkit_osqp_only": osqp_only, "speedup_osqp_only": osqp_ratio,
                      "baseline": {k: (float(v) if isinstance(v, np.floating) else v)
                                   for k, v in theirs.items()},
                      "speedup": ratio, "speedup_cpu": cpu_ratio,
                      "speedup_incl_setup": setup_ratio, "small_job": small,
                      "target_speedup": 100.0,
                      "meets_target": bool(ratio >= 100 and ours["worst_excess"] <= 1e-6)}))


if __name__ == "__main__":
    main()
