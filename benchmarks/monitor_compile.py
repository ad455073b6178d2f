"""Where compiling a small formula goes: the stages of ``Monitor(f, "finite")`` on the formulas of
``benchmarks/monitor.py`` (the baseline's 20 random formulas over a, b, c, d), in microseconds per
formula, best of ``--repeat`` passes over the 20 (every cache cleared before each formula).

Stages: parsing, ``spot.from_ltlf``, Spot's tableau (``ltl_to_tgba_fm``), WDBA minimisation,
``spot.to_finite``, then the export to tables: the dense one (``ltlkit._spot.dense``, what the
monitor uses for automata over at most 6 propositions) and the general BDD walk
(``ltlkit._spot.tables.export``, the fallback) for comparison; then a whole ``Monitor(...)``.
Alternatives to the tableau + minimisation are timed too: ``spot.translate`` with
``'deterministic'`` at each optimisation level (then ``spot.to_finite``), as the baseline's
translation does.

Then the floor of ``monitor.py``'s 50-trace row: the same Spot chain, the implicit-label HOA
read into a successor table and a plain numpy walk of the baseline's 50 traces per formula
(verdicts only: no renumbering, no dead or accepting-forever states, no deciding steps, no
checks of the input), against ``Monitor(...).check_batch`` on the same traces and against the
baseline, in one process: how much of the gap to the issue's 50x is Spot's and how much is the
monitor's own work around it. The last line is JSON.

    python benchmarks/monitor_compile.py [--repeat 5]
"""
from __future__ import annotations

import argparse
import json
import os
import time

import _baseline
import numpy as np
import spot

from ltlkit import monitor as monitor_module
from ltlkit._spot import automata, dense, tables


def _clear() -> None:
    automata.compile_tables.cache_clear()
    automata._facts.cache_clear()
    automata._finite_automaton.cache_clear()
    automata._finite_dfa.cache_clear()
    monitor_module._compile.cache_clear()


def _stages(formulas: list[str], aps: list[str]) -> dict[str, float]:
    """Seconds per stage, summed over the formulas (one pass)."""
    out: dict[str, float] = {}

    def tick(name: str, start: float) -> float:
        now = time.perf_counter()
        out[name] = out.get(name, 0.0) + now - start
        return now

    for text in formulas:
        _clear()
        t = time.perf_counter()
        user = automata.parse(text)
        t = tick("parse", t)
        formula = spot.from_ltlf(user, "alive")
        t = tick("from_ltlf", t)
        tableau = spot.ltl_to_tgba_fm(formula, spot._bdd_dict)
        t = tick("tableau (ltl_to_tgba_fm)", t)
        wdba = spot.minimize_wdba(tableau)
        t = tick("minimize_wdba", t)
        dfa = spot.to_finite(wdba, "alive")
        t = tick("to_finite", t)
        dense.export_finite(dfa, text, None)
        t = tick("dense export", t)
        tables.export(automata._bfs_numbered(dfa), text, "finite")
        t = tick("general export (BDD walk)", t)
        for level in ("low", "medium", "high"):
            spot.to_finite(spot.translate(formula, "deterministic", level), "alive")
            t = tick(f"translate deterministic {level}", t)
        _clear()
        t = time.perf_counter()
        monitor_module.Monitor(text, "finite", aps=aps)
        tick("Monitor(...) in all", t)
    return out


def _lean(text: str, vals: np.ndarray, aps: list[str]) -> int:
    """Satisfied traces of ``vals (B, T, len(aps))`` by the leanest path over Spot's DFA."""
    dfa = spot.to_finite(spot.minimize_wdba(spot.ltl_to_tgba_fm(
        spot.from_ltlf(spot.parse_infix_psl(text).f, "alive"), spot._bdd_dict)), "alive")
    full = spot.complete(dfa)
    full.remove_unused_ap()
    n = full.num_states()
    head, _, body = str(full.to_str("hoa", "i")).partition("--BODY--\n")
    at = head.find("\nAP: ")
    names = head[at + 1:head.index("\n", at + 1)].split('"')[1::2]
    lines = body.split("\n")
    succ = np.fromstring(" ".join(lines[1:2 * n:2]), dtype=np.int64, sep=" ").reshape(n, -1)
    accepting = np.array([h.endswith("}") for h in lines[0:2 * n:2]])
    cols = [aps.index(a) for a in names]
    codes = vals[:, :, cols] @ (1 << np.arange(len(cols)))  # (B, T)
    state = np.full(vals.shape[0], full.get_init_state_number())
    for t in range(vals.shape[1]):
        state = succ[state, codes[:, t]]
    return int(accepting[state].sum())


def _floor(baseline, formulas: list[str], repeat: int) -> dict[str, float]:
    """Seconds per formula (best of ``repeat``) of the baseline, the lean path and the
    monitor on the baseline's own workload (50 traces of 50 steps per formula)."""
    import monitor as bench  # benchmarks/monitor.py: the same formulas and traces

    _, vals = bench.baseline_inputs(baseline, 50, 0)
    out = {"baseline": min(bench.baseline_run(baseline, 50, 0)["seconds"]
                           for _ in range(repeat))}
    lean, mon, sat = [], [], set()
    for _ in range(repeat):
        t = time.perf_counter()
        sat.add(sum(_lean(f, vals, baseline.APS) for f in formulas))
        lean.append(time.perf_counter() - t)
        _clear()
        t = time.perf_counter()
        sat.add(sum(int(monitor_module.Monitor(f, "finite", aps=baseline.APS)
                        .check_batch(vals).satisfied.sum()) for f in formulas))
        mon.append(time.perf_counter() - t)
        _clear()
    if len(sat) != 1:
        raise SystemExit(f"the lean path and the monitor disagree: {sorted(sat)} satisfied")
    out.update(lean=min(lean), monitor=min(mon))
    return {k: v / len(formulas) for k, v in out.items()}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=5)
    args = parser.parse_args()
    baseline = _baseline.load("spot_words")
    gen = baseline.spot.randltl(baseline.APS, seed=0, tree_size=12)
    formulas = [str(next(gen)) for _ in range(20)]
    runs = [_stages(formulas, baseline.APS) for _ in range(args.repeat)]
    best = {name: min(r[name] for r in runs) / len(formulas) * 1e6 for name in runs[0]}
    for name, us in best.items():
        print(f"{name:34} {us:8.1f} us")
    spot_us = sum(best[k] for k in ("parse", "from_ltlf", "tableau (ltl_to_tgba_fm)",
                                    "minimize_wdba", "to_finite"))
    print(f"Spot's part of the monitor's translation: {spot_us:.1f} us; load average "
          f"{os.getloadavg()[0]:.2f}")
    floor = _floor(baseline, formulas, args.repeat)
    for name in ("lean", "monitor"):
        print(f"50-trace workload, {name:8} {floor[name] * 1e6:8.1f} us per formula: "
              f"{floor['baseline'] / floor[name]:5.1f}x the baseline "
              f"({floor['baseline'] * 1e3:.2f} ms per formula)")
    print(json.dumps({"benchmark": "monitor_compile", "us_per_formula": best,
                      "spot_us": spot_us, "floor_s_per_formula": floor,
                      "load": os.getloadavg()[0]}))


if __name__ == "__main__":
    main()
