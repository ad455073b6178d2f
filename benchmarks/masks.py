"""Benchmark: grammar masks for batches of sequences stepped to completion, against the naive
decoder that asks Lark's interactive parser for ``accepts()`` at every step
(``../shared/baselines/lark_accepts.py``, 2,000 masks of random walks), timed in the same run.

Each row picks uniformly among its allowed tokens until it emits ``<eos>``; the time counted is
the constraint's (``mask`` + ``advance``), per sequence-token (one row, one step, while the row
is still open). The baseline runs before and after; the faster run is compared (on a loaded
machine the conservative choice). Its own set-up (building its Lark parser) is not timed, so
every ratio that includes ltlkit's set-up is conservative.

Rows, each with everything it needs included:

* ``baseline's workload incl. set-up``: a fresh Python process builds the constraint from the
  disk cache (written once per machine, as ``cache_dir`` does) and decodes batches of
  ``--small-batch`` rows until it has done as many sequence-tokens as the baseline's masks;
  the construction and every step count (the process's imports, timed apart, do not: the
  baseline's ``import lark`` does not count either). Median of ``--fresh`` processes.
* ``one batch of 256 incl. cold start``: the same, one batch of ``--batch`` rows (engine
  ``auto``: the numpy path, numba is not loaded for so few sequence-tokens).
* ``one batch incl. build, no disk cache``: the same, the table built from scratch (Lark's
  LALR analysis and the closure over every reachable stack signature).
* ``large batch, steady state``: ``--batches`` more batches in this process on the compiled
  kernels (``engine="compiled"``), after one batch that loads them; ``numpy path`` the same
  on ``engine="numpy"``.

The ``auto`` line gives the measured break-even of loading the compiled kernels (numba's
import and its on-disk cache) against the numpy path, the figure behind
``AUTO_COMPILED_TOKENS``.

    python benchmarks/masks.py [--batch 256] [--max-len 30] [--batches 5] [--tokens 2000]
                               [--small-batch 96] [--fresh 3]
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


def _fresh(args: list[str], n: int) -> dict:
    """The median (by total time) of ``n`` fresh processes of ``_masks_cold.py``."""
    script = Path(__file__).with_name("_masks_cold.py")
    runs = []
    for _ in range(n):
        out = subprocess.run([sys.executable, str(script), *args], check=True,
                             capture_output=True, text=True).stdout
        runs.append(json.loads(out.strip().splitlines()[-1]))
    return sorted(runs, key=lambda r: r["setup_s"] + r["decode_s"])[n // 2]


def _steady(engine: str, a: argparse.Namespace, rng: np.random.Generator) -> tuple:
    """(us per sequence-token over ``a.batches`` batches, the first batch's seconds)."""
    c = GrammarConstraint(LTLTokenizer(APS), a.max_len, engine=engine)  # type: ignore[arg-type]
    t0 = time.perf_counter()
    first = _batch(c, a.batch, rng)  # compiled: loads numba and the kernels' cache
    first_s = time.perf_counter() - t0 - first[0]
    runs = [_batch(c, a.batch, rng) for _ in range(a.batches)]
    return sum(r[0] for r in runs) / sum(r[1] for r in runs) * 1e6, first_s + first[0], first


def main(argv: list[str] | None = None) -> dict:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--batch", type=int, default=256)
    p.add_argument("--small-batch", type=int, default=96,
                   help="rows per batch for the baseline's workload")
    p.add_argument("--max-len", type=int, default=30)
    p.add_argument("--batches", type=int, default=5, help="steady-state batches")
    p.add_argument("--tokens", type=int, default=2000, help="baseline masks")
    p.add_argument("--fresh", type=int, default=3, help="fresh processes per cold row")
    p.add_argument("--seed", type=int, default=0)
    a = p.parse_args(argv)
    rng = np.random.default_rng(a.seed)
    first = _baseline(a.tokens)
    common = ["--aps", ",".join(APS), "--max-len", str(a.max_len), "--seed", str(a.seed)]
    with tempfile.TemporaryDirectory() as folder:
        t0 = time.perf_counter()
        written = GrammarConstraint(LTLTokenizer(APS), a.max_len, cache_dir=folder)  # the file
        build = time.perf_counter() - t0
        file_kb = sum(f.stat().st_size for f in Path(folder).glob("*.masks")) / 1e3
        store = written._store
        chain_rows = (len(store.chain_pairs), (store.n_states + 1) * store.n_states)
        own = _fresh([*common, "--cache-dir", folder, "--batch", str(a.small_batch),
                      "--tokens", str(a.tokens)], a.fresh)
        cold = _fresh([*common, "--cache-dir", folder, "--batch", str(a.batch)], a.fresh)
    built = _fresh([*common, "--batch", str(a.batch)], 1)
    compiled_us, kernel_s, _ = _steady("compiled", a, rng)
    numpy_us, _, _ = _steady("numpy", a, rng)
    base = min(first, _baseline(a.tokens), key=lambda r: r["us_per_token"])
    base_us = base["us_per_token"]

    def per(run: dict) -> float:
        return (run["setup_s"] + run["decode_s"]) / run["tokens"] * 1e6

    rows = [("lark accepts() (baseline)", base_us, "-", "-"),
            (f"baseline's workload incl. set-up ({own['tokens']} seq-tokens, batches of "
             f"{a.small_batch}, fresh process)", per(own), own["setup_s"], own["decode_s"]),
            (f"one batch of {a.batch} incl. cold start (disk cache, fresh process)", per(cold),
             cold["setup_s"], cold["decode_s"]),
            (f"one batch of {a.batch} incl. build, no disk cache (fresh process)", per(built),
             built["setup_s"], built["decode_s"]),
            (f"large batch {a.batch}, steady state (compiled)", compiled_us, "-", "-"),
            (f"large batch {a.batch}, steady state (numpy path)", numpy_us, "-", "-")]
    print(f"{'method':<78} {'us/seq-token':>12} {'speed-up':>9} {'set-up ms':>9} "
          f"{'decode ms':>9}")
    for name, us, setup, decode in rows:
        ms = [f"{x * 1e3:.1f}" if isinstance(x, float) else x for x in (setup, decode)]
        print(f"{name:<78} {us:>12.2f} {base_us / us:>8.1f}x {ms[0]:>9} {ms[1]:>9}")
    print(f"fresh processes: importing ltlkit.grammar (not counted) {cold['import_s'] * 1e3:.0f} "
          f"ms; cold rows on the numpy path (compiled: {cold['compiled']}), table from disk: "
          f"{cold['from_disk']}, misses {cold['misses']}; building the table here "
          f"{build * 1e3:.0f} ms; the cached table {file_kb:.0f} KB ({chain_rows[0]:,} of "
          f"{chain_rows[1]:,} chain rows)")
    gain = numpy_us - compiled_us
    print(f"auto: loading the compiled kernels cost {kernel_s * 1e3:.0f} ms (numba's import and "
          f"cache, with the first batch); they save {gain:.2f} us per sequence-token, paid back "
          f"after {kernel_s * 1e6 / max(gain, 1e-9):,.0f} sequence-tokens (AUTO_COMPILED_TOKENS "
          f"{constraint_module.AUTO_COMPILED_TOKENS:,})")
    print(f"max_len {a.max_len}, vocabulary {len(LTLTokenizer(APS).vocab)}, load average "
          f"{os.getloadavg()[0]:.1f}")
    result = {"benchmark": "masks", "batch": a.batch, "max_len": a.max_len,
              "baseline_us_per_token": round(base_us, 3),
              "us_per_token_own_workload": round(per(own), 3),
              "ratio_own_workload": round(base_us / per(own), 1),
              "us_per_token_cold_batch": round(per(cold), 3),
              "ratio_cold_batch": round(base_us / per(cold), 1),
              "cold_setup_ms": round(cold["setup_s"] * 1e3, 2),
              "ratio_cold_batch_built": round(base_us / per(built), 1),
              "us_per_token_warm": round(compiled_us, 3),
              "ratio_warm": round(base_us / compiled_us, 1),
              "us_per_token_warm_numpy": round(numpy_us, 3),
              "ratio_warm_numpy": round(base_us / numpy_us, 1),
              "kernel_load_ms": round(kernel_s * 1e3, 1), "build_ms": round(build * 1e3, 1),
              "import_ms": round(cold["import_s"] * 1e3, 1), "file_kb": round(file_kb, 1),
              "load": round(os.getloadavg()[0], 2)}
    print(json.dumps(result))
    return result


if __name__ == "__main__":
    main()
