"""One fresh process of benchmarks/masks.py: build the constraint (from the disk cache when
``--cache-dir`` is given, else from scratch), then step random batches to completion until
``--tokens`` sequence-tokens are done (``--batch`` rows each; ``--tokens 0``: one batch).
The constraint's construction counts, as does every ``mask`` and ``advance``; the imports of
``ltlkit.grammar`` (numpy, Lark) are timed apart. Prints one JSON line."""
from __future__ import annotations

import time

t_start = time.perf_counter()

import argparse  # noqa: E402  (the imports are timed)
import json  # noqa: E402

import numpy as np  # noqa: E402

from ltlkit.grammar.constraint import GrammarConstraint  # noqa: E402
from ltlkit.grammar.tokenizer import LTLTokenizer  # noqa: E402

t_imported = time.perf_counter()


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--aps", required=True, help="comma-separated propositions")
    p.add_argument("--max-len", type=int, default=30)
    p.add_argument("--batch", type=int, default=256)
    p.add_argument("--tokens", type=int, default=0)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--cache-dir", default=None)
    a = p.parse_args()
    rng = np.random.default_rng(a.seed)
    t0 = time.perf_counter()
    c = GrammarConstraint(LTLTokenizer(a.aps.split(",")), a.max_len, cache_dir=a.cache_dir)
    setup = time.perf_counter() - t0
    seconds, tokens, batches = 0.0, 0, 0
    while batches == 0 or tokens < a.tokens:
        t0 = time.perf_counter()
        state = c.start(a.batch)
        seconds += time.perf_counter() - t0
        while not state.done.all():
            tokens += int((~state.done).sum())
            t0 = time.perf_counter()
            allowed = c.mask(state)  # (B, V)
            seconds += time.perf_counter() - t0
            choice = (rng.random(allowed.shape) * allowed).argmax(1)  # uniform among allowed
            t0 = time.perf_counter()
            state = c.advance(state, choice)
            seconds += time.perf_counter() - t0
        batches += 1
    print(json.dumps({"import_s": t_imported - t_start, "setup_s": setup, "decode_s": seconds,
                      "tokens": tokens, "batches": batches, "misses": c.misses,
                      "compiled": c._compiled() is not None, "from_disk": c._store.tables is None}))


if __name__ == "__main__":
    main()
