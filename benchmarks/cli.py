"""Benchmark: wall time of one-pair CLI calls against ``python -c "import numpy, spot"``.

Each command runs ``--repeat`` times in fresh processes, interleaved (baseline, check, smooth,
baseline, ...) so that load on a shared machine hits them alike; the best time of each is kept
(load only ever slows a run down) and the ratios are to the baseline's best. Bytecode is
written and used as for an installed package (``PYTHONDONTWRITEBYTECODE`` is dropped; the
warm-up run writes ``__pycache__``). The inputs are
written to a temporary folder: a 3-step JSON trace for ``ltlkit check "a U b"`` and a 50-point
2-D trajectory for ``ltlkit smooth --vmax 1 --amax 2``. The last line is JSON.

    python benchmarks/cli.py [--repeat 7]
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]


def _inputs(folder: Path) -> tuple[Path, Path]:
    trace = folder / "trace.json"
    trace.write_text('[["a"], ["a", "b"], ["b"]]')
    t = np.linspace(0.0, 1.0, 50)
    points = np.stack([0.2 + 0.6 * t, 0.3 + 0.1 * np.sin(6 * t)], axis=1)   # (50, 2)
    traj = folder / "traj.csv"
    traj.write_text("x,y\n" + "\n".join(f"{x:.6f},{y:.6f}" for x, y in points) + "\n")
    return trace, traj


def _time(cmd: list[str], env: dict[str, str]) -> float:
    start = time.perf_counter()
    subprocess.run(cmd, check=True, env=env, cwd=REPO, stdout=subprocess.DEVNULL,
                   stderr=subprocess.DEVNULL, timeout=120)
    return time.perf_counter() - start


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=7)
    args = parser.parse_args()
    extra = os.environ.get("PYTHONPATH", "")
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(p for p in (str(REPO), extra) if p))
    env.pop("PYTHONDONTWRITEBYTECODE", None)  # as installed: modules load from bytecode
    py = sys.executable
    with tempfile.TemporaryDirectory() as tmp:
        trace, traj = _inputs(Path(tmp))
        commands = {
            "import numpy, spot": [py, "-c", "import numpy, spot"],
            "ltlkit check (1 pair)": [py, "-m", "ltlkit", "check", "a U b", str(trace)],
            "ltlkit smooth (1 traj)": [py, "-m", "ltlkit", "smooth", "--vmax", "1", "--amax",
                                       "2", "--out", str(Path(tmp) / "out.csv"), str(traj)],
        }
        for cmd in commands.values():  # warm the file cache once
            _time(cmd, env)
        times: dict[str, list[float]] = {name: [] for name in commands}
        for _ in range(args.repeat):
            for name, cmd in commands.items():
                times[name].append(_time(cmd, env))
    load = os.getloadavg()
    base = min(times["import numpy, spot"])
    targets = {"ltlkit check (1 pair)": 1.5, "ltlkit smooth (1 traj)": 2.0}
    print(f"{'':24} {'best s':>8} {'median s':>9} {'vs baseline':>12} {'target':>7}")
    for name, ts in times.items():
        target = f"<= {targets[name]}x" if name in targets else ""
        print(f"{name:24} {min(ts):>8.3f} {float(np.median(ts)):>9.3f} "
              f"{min(ts) / base:>11.2f}x {target:>7}")
    print(f"load average {load[0]:.2f} {load[1]:.2f} {load[2]:.2f}")
    print(json.dumps({"benchmark": "cli", "repeat": args.repeat, "baseline_s": base,
                      "check_s": min(times["ltlkit check (1 pair)"]),
                      "smooth_s": min(times["ltlkit smooth (1 traj)"]),
                      "check_ratio": min(times["ltlkit check (1 pair)"]) / base,
                      "smooth_ratio": min(times["ltlkit smooth (1 traj)"]) / base,
                      "load": load[0]}))


if __name__ == "__main__":
    main()
