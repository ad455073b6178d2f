"""Benchmark: grammar masks for a batch of sequences stepped to completion, against the
naive decoder that asks Lark's interactive parser for ``accepts()`` at every step
(``../shared/baselines/lark_accepts.py``), timed in the same run.

Each row picks uniformly among its allowed tokens until it emits ``<eos>``; the time counted is
the constraint's (``mask`` + ``advance``), per sequence-token (one row, one step, while the row
is still open). ``cold`` is the first batch of a fresh process, ``warm`` the next batches;
construction (which precomputes every reachable stack signature) is timed apart, in the
``build`` column, and ``misses`` counts signatures evaluated lazily inside the timed region.
The ``incl. build`` row charges the build to this run's sequence-tokens (cold + warm), the
ratio a process that builds the constraint and decodes only these batches gets; the break-even
line says how many sequence-tokens pay the build back. (The baseline's own set-up, building
its Lark parser, is not timed, so the set-up ratio is conservative.) The baseline runs before
and after; the faster run is the one compared (on a loaded machine that is the conservative
choice). ``one cold batch`` rows charge the constraint's construction to one batch of a
fresh process: built from scratch, or read from the on-disk table cache (``cache_dir``,
written once per machine; the ``build ms`` column then gives the load time).

With the default ``--engine auto`` the cold batch runs on the numpy path (auto loads numba
only after ``AUTO_COMPILED_TOKENS`` sequence-tokens), and the warm batches on the compiled
kernels; the warm row's ``build ms`` is what loading them cost (numba's import and its
on-disk cache, written by the first run on a machine, which also compiles them), charged in
the ``incl. build`` row. ``warm, numpy path`` is one more batch on ``engine="numpy"``.

    python benchmarks/masks.py [--batch 256] [--max-len 30] [--batches 5] [--tokens 2000]
                               [--engine auto|numpy|compiled]
"""
from __future__ import annotations

import argparse
import json
import os
import tempfile
import time

import _baseline as _baselines
import numpy as np

from ltlkit.grammar import constraint as constraint_module
from ltlkit.grammar.constraint import GrammarConstraint
from ltlkit.grammar.tokenizer import LTLTokenizer

APS = ("pot", "pan", "stove", "sink", "knife", "onion")


def _baseline(n_tokens: int) -> dict:
    return _baselines.load("lark_accepts").run(n_tokens)


def _batch(constraint: GrammarConstraint, batch: int, rng: np.random.Generator) -> tuple:
    """Step one batch to completion; (seconds in the constraint, open row-steps, steps)."""
    seconds, tokens, steps = 0.0, 0, 0
    t0 = time.perf_counter()
    state = constraint.start(batch)
    seconds += time.perf_counter() - t0
    while not state.done.all():
        tokens += int((~state.done).sum())
        t0 = time.perf_counter()
        allowed = constraint.mask(state)  # (B, V)
        seconds += time.perf_counter() - t0
        choice = (rng.random(allowed.shape) * allowed).argmax(1)  # uniform among allowed
        t0 = time.perf_counter()
        state = constraint.advance(state, choice)
        seconds += time.perf_counter() - t0
        steps += 1
    return seconds, tokens, steps


def main(argv: list[str] | None = None) -> dict:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--batch", type=int, default=256)
    p.add_argument("--max-len", type=int, default=30)
    p.add_argument("--batches", type=int, default=5, help="warm batches after the cold one")
    p.add_argument("--tokens", type=int, default=2000, help="baseline masks")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--engine", choices=("auto", "numpy", "compiled"), default="auto",
                   help="GrammarConstraint's mask/advance engine")
    a = p.parse_args(argv)
    rng = np.random.default_rng(a.seed)
    first = _baseline(a.tokens)  # run before and after; keep the faster (the shared machine's
    t0 = time.perf_counter()     # load swings, and the faster baseline is the conservative one)
    constraint = GrammarConstraint(LTLTokenizer(APS), a.max_len, engine=a.engine)
    build = time.perf_counter() - t0
    built = constraint.misses
    cold = _batch(constraint, a.batch, rng)  # auto: the numpy path (numba not loaded yet)
    cold_misses = constraint.misses - built
    t0 = time.perf_counter()  # what auto pays when it switches: numba and the kernels' cache
    steady = GrammarConstraint(LTLTokenizer(APS), a.max_len,
                               engine="compiled" if a.engine == "auto" else a.engine)
    probe = steady.start(1)
    steady.advance(probe, steady.mask(probe).argmax(1))
    kernel_load = time.perf_counter() - t0
    numpy_warm = _batch(GrammarConstraint(LTLTokenizer(APS), a.max_len, engine="numpy"),
                        a.batch, rng)
    warm = [_batch(steady, a.batch, rng) for _ in range(a.batches)]
    warm_misses = constraint.misses - built - cold_misses
    with tempfile.TemporaryDirectory() as folder:  # the build paid once per machine
        GrammarConstraint(LTLTokenizer(APS), a.max_len, cache_dir=folder)  # writes the file
        constraint_module._TABLES.clear()  # nothing shared in the process any more
        t0 = time.perf_counter()
        GrammarConstraint(LTLTokenizer(APS), a.max_len, cache_dir=folder, engine=a.engine)
        load = time.perf_counter() - t0
    base = min(first, _baseline(a.tokens), key=lambda r: r["us_per_token"])
    cold_us = cold[0] / cold[1] * 1e6
    warm_us = sum(w[0] for w in warm) / sum(w[1] for w in warm) * 1e6
    n_tokens = cold[1] + sum(w[1] for w in warm)
    setup_us = (build + kernel_load + cold[0] + sum(w[0] for w in warm)) / n_tokens * 1e6
    numpy_us = numpy_warm[0] / numpy_warm[1] * 1e6
    base_us = base["us_per_token"]
    rows = [("lark accepts() (baseline)", base["us_per_token"], 1.0, "-", "-"),
            (f"ltlkit cold (batch {a.batch})", cold_us, base["us_per_token"] / cold_us,
             f"{build * 1e3:.0f}", str(cold_misses)),
            (f"ltlkit warm (batch {a.batch})", warm_us, base["us_per_token"] / warm_us,
             f"{kernel_load * 1e3:.0f}", str(warm_misses)),
            ("ltlkit warm, numpy path", numpy_us, base_us / numpy_us, "-", "-"),
            ("ltlkit incl. build (this run)", setup_us, base_us / setup_us,
             f"{build * 1e3:.0f}", "-"),
            ("one cold batch incl. build", (build + cold[0]) / cold[1] * 1e6,
             base_us / ((build + cold[0]) / cold[1] * 1e6), f"{build * 1e3:.0f}", "-"),
            ("one cold batch, disk cache", (load + cold[0]) / cold[1] * 1e6,
             base_us / ((load + cold[0]) / cold[1] * 1e6), f"{load * 1e3:.0f}", "-")]
    print(f"{'method':<30} {'us/seq-token':>13} {'speed-up':>9} {'build ms':>9} {'misses':>7}")
    for name, us, ratio, built_ms, miss in rows:
        print(f"{name:<30} {us:>13.2f} {ratio:>8.1f}x {built_ms:>9} {miss:>7}")
    print(f"{cold[1]} + "
          f"{sum(w[1] for w in warm)} sequence-tokens, max_len {a.max_len}, "
          f"vocabulary {constraint.vocab_size}, engine {a.engine}, load average "
          f"{os.getloadavg()[0]:.1f}")
    print(f"break-even: the build is paid back after "
          f"{build * 1e6 / max(base_us - warm_us, 1e-9):,.0f} sequence-tokens")
    result = {"benchmark": "masks", "engine": a.engine, "batch": a.batch, "max_len": a.max_len,
              "us_per_token_cold": round(cold_us, 3), "us_per_token_warm": round(warm_us, 3),
              "baseline_us_per_token": round(base["us_per_token"], 3),
              "ratio_cold": round(base["us_per_token"] / cold_us, 1),
              "ratio_warm": round(base["us_per_token"] / warm_us, 1),
              "us_per_token_incl_build": round(setup_us, 3),
              "ratio_incl_build": round(base_us / setup_us, 1), "tokens": n_tokens,
              "build_ms": round(build * 1e3, 1), "kernel_load_ms": round(kernel_load * 1e3, 1),
              "us_per_token_warm_numpy": round(numpy_us, 3), "cache_load_ms": round(load * 1e3, 1),
              "ratio_one_batch_incl_build": round(base_us / ((build + cold[0]) / cold[1] * 1e6),
                                                  1),
              "ratio_one_batch_disk_cache": round(base_us / ((load + cold[0]) / cold[1] * 1e6),
                                                  1),
              "load": round(os.getloadavg()[0], 2), "misses_cold": cold_misses,
              "misses_warm": warm_misses}
    print(json.dumps(result))
    return result


if __name__ == "__main__":
    main()
