"""Label-noise audit of the translator's validation misses (the test split is not read).

Usage::

    python benchmarks/translate_noise.py RUN [--max-dist 0.2]

Scores RUN's ranker/seq2seq on its validation part of the Lang2LTL pairs; for each miss,
finds the training utterances nearest to it (word-level edit distance over the lifted words,
divided by the longer length) and reports whether the nearest one's formula is equivalent to
the miss's gold formula or to what the translator answered. A miss whose near-identical
training utterance carries the translator's answer is a candidate for label noise (read it:
a one-word cue such as "any" can make the two mean different things).
"""
from __future__ import annotations

import argparse
import os
import sys


def _dist(a: tuple[str, ...], b: tuple[str, ...]) -> float:
    prev = list(range(len(b) + 1))
    for i, x in enumerate(a, 1):
        cur = [i]
        for j, y in enumerate(b, 1):
            cur.append(min(prev[j] + 1, cur[j - 1] + 1, prev[j - 1] + (x != y)))
        prev = cur
    return prev[-1] / max(len(a), len(b), 1)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("run")
    ap.add_argument("--max-dist", type=float, default=0.2)
    args = ap.parse_args(argv)
    os.environ.setdefault("HF_HUB_OFFLINE", "1")
    import torch

    torch.set_num_threads(1)
    from ltlkit.formula import parse
    from ltlkit.neural.translation.pipeline import Translator
    from ltlkit.neural.translation.train import split_pairs

    def eq(a: str, b: str) -> bool:
        return str(parse(a)) == str(parse(b)) or parse(a).equivalent(b, semantics="infinite")

    tr = Translator(args.run)
    parts = split_pairs(tr.config)
    train, val = parts["train"], parts["val"]
    outs = tr.translate_lifted([p.words for p in val], [p.n_props for p in val])
    n_miss = n_noise = n_far = 0
    for p, beams in zip(val, outs, strict=True):
        got = str(beams[0][0])
        if eq(got, p.formula):
            continue
        n_miss += 1
        near = sorted(train, key=lambda q: _dist(p.words, q.words))[:3]
        d = _dist(p.words, near[0].words)
        q = near[0]
        tag = ("nearest-as-answered" if eq(q.formula, got) and not eq(q.formula, p.formula)
               else "nearest-as-gold" if eq(q.formula, p.formula) else "other")
        if d > args.max_dist:
            tag, n_far = "far", n_far + 1
        n_noise += tag == "nearest-as-answered"
        print(f"[{tag}] {p.text!r} ({p.group})\n    gold {p.formula} | got {got}\n"
              f"    nearest (d={d:.2f}) {q.text!r}: {q.formula}")
    print(f"{n_miss} misses of {len(val)}: {n_noise} have a near-identical training "
          f"utterance (d <= {args.max_dist}) labelled as the translator answered (read them: "
          f"a one-word cue such as 'any' may tell them apart), {n_far} have none within "
          f"d <= {args.max_dist}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
