"""Where compiling a small formula goes: the stages of ``Monitor(f, "finite")`` on the formulas of
``benchmarks/monitor.py`` (the baseline's 20 random formulas over a, b, c, d), in microseconds per
formula, best of ``--repeat`` passes over the 20 (every cache cleared before each formula).

Stages: parsing, ``spot.from_ltlf``, Spot's tableau (``ltl_to_tgba_fm``), WDBA minimisation,
``spot.to_finite``, then the export to tables: the dense one (``ltlkit._spot.dense``, what the
monitor uses for automata over at most 6 propositions) and the general BDD walk
(``ltlkit._spot.tables.export``, the fallback) for comparison; then a whole ``Monitor(...)``.
Alternatives to the tableau + minimisation are timed too: ``spot.translate`` with
``'deterministic'`` at each optimisation level (then ``spot.to_finite``), as the baseline's
translation does. The last line is JSON.

    python benchmarks/monitor_compile.py [--repeat 5]
"""
from __future__ import annotations

import argparse
import json
import os
import time

import _baseline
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
    print(json.dumps({"benchmark": "monitor_compile", "us_per_formula": best,
                      "spot_us": spot_us, "load": os.getloadavg()[0]}))


if __name__ == "__main__":
    main()
