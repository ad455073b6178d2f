"""Benchmark: the monitor's lasso check over explicit loops ``u · v^ω`` against plain Spot.

``--formulas`` random formulas (``spot.randltl`` over a, b, c, d, tree size 6..18, constants
dropped) x ``--per-formula`` random ultimately periodic words with a real loop: a prefix of
0..12 steps and a cycle of 2..12 steps, letters drawn with a per-word bias. ltlkit checks each
formula's words in one ``Monitor(f, "lasso").check_batch(vals, lengths, loops=...)``; the
oracle is what a Spot user writes: ``spot.translate(f)`` once per formula, then per word
``spot.parse_word("u0; ...; cycle{v0; ...}").as_automaton()`` and ``intersects``. Every
disagreement is printed (there must be none); then the pairs, the time per pair of both sides
(check only, and with the per-formula translation) and their ratio. Each side is timed in the
same process. The last line is JSON.

    python benchmarks/lasso.py [--formulas 200] [--per-formula 50] [--seed 0]
"""
from __future__ import annotations

import argparse
import json
import time

import numpy as np
import spot

APS = ["a", "b", "c", "d"]
MAX_PREFIX, MAX_CYCLE = 12, 12


def formulas(n: int, seed: int) -> list[str]:
    gen = spot.randltl(APS, seed=seed, tree_size=(6, 18))
    seen: dict[str, None] = {}
    while len(seen) < n:
        f = next(gen)
        if not (f.is_tt() or f.is_ff()):
            seen.setdefault(str(f))
    return list(seen)


def lassos(B: int, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Valuations ``(B, T, 4)``, lengths ``(B,)`` and loops ``(B,)`` (cycles >= 2 steps)."""
    prefix = rng.integers(0, MAX_PREFIX + 1, size=B)
    cycle = rng.integers(2, MAX_CYCLE + 1, size=B)
    p = rng.uniform(0.1, 0.9, size=(B, 1, len(APS)))
    vals = rng.random((B, MAX_PREFIX + MAX_CYCLE, len(APS))) < p              # (B, T, 4)
    return vals, prefix + cycle, prefix


def word_text(vals: np.ndarray, length: int, loop: int) -> str:
    letters = [" & ".join(ap if v else "!" + ap for ap, v in zip(APS, row, strict=True))
               for row in vals[:length]]
    return "; ".join([*letters[:loop], "cycle{" + "; ".join(letters[loop:]) + "}"])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--formulas", type=int, default=200)
    parser.add_argument("--per-formula", type=int, default=50)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()

    from ltlkit.monitor import Monitor

    rng = np.random.default_rng(args.seed)
    times = {"ltlkit_compile": 0.0, "ltlkit_check": 0.0, "spot_compile": 0.0,
             "spot_check": 0.0}
    pairs = disagreements = satisfied = 0
    for f in formulas(args.formulas, args.seed):
        vals, lens, loops = lassos(args.per_formula, rng)
        t0 = time.perf_counter()
        monitor = Monitor(f, "lasso", aps=APS)
        t1 = time.perf_counter()
        ours = monitor.check_batch(vals, lens, loops=loops).satisfied
        t2 = time.perf_counter()
        aut = spot.translate(f)
        t3 = time.perf_counter()
        words = [word_text(vals[i], int(lens[i]), int(loops[i])) for i in range(len(lens))]
        theirs = [aut.intersects(spot.parse_word(w).as_automaton()) for w in words]
        t4 = time.perf_counter()
        for key, seconds in zip(times, (t1 - t0, t2 - t1, t3 - t2, t4 - t3), strict=True):
            times[key] += seconds
        for i, want in enumerate(theirs):
            if bool(ours[i]) != want:
                disagreements += 1
                print(f"DISAGREE {f!r} on {words[i]!r}: ltlkit {bool(ours[i])}, Spot {want}")
        pairs += len(theirs)
        satisfied += int(sum(theirs))
    us = {k: 1e6 * v / pairs for k, v in times.items()}
    ours_total = us["ltlkit_compile"] + us["ltlkit_check"]
    theirs_total = us["spot_compile"] + us["spot_check"]
    print(f"{pairs} (formula, lasso) pairs over {args.formulas} formulas, {satisfied} "
          f"satisfied; disagreements with Spot: {disagreements}")
    print(f"check only:        ltlkit {us['ltlkit_check']:8.2f} us/pair   Spot "
          f"{us['spot_check']:8.2f} us/pair   x{us['spot_check'] / us['ltlkit_check']:.1f}")
    print(f"with translation:  ltlkit {ours_total:8.2f} us/pair   Spot "
          f"{theirs_total:8.2f} us/pair   x{theirs_total / ours_total:.1f}")
    print(json.dumps({"benchmark": "lasso", "pairs": pairs, "formulas": args.formulas,
                      "disagreements": disagreements, "satisfied": satisfied,
                      **{f"{k}_us_per_pair": round(v, 3) for k, v in us.items()},
                      "check_speedup": us["spot_check"] / us["ltlkit_check"],
                      "total_speedup": theirs_total / ours_total}))
    if disagreements:
        raise SystemExit(1)


if __name__ == "__main__":
    main()
