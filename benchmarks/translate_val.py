"""The translator's choices on the validation split: what ``benchmarks/translate.py`` chose by.

Usage::

    python benchmarks/translate_val.py RUN [RUN ...]

For each translator run (``ltlkit train translator --out RUN``), on its validation part of the
Lang2LTL pairs (the test part is not read):

- lifted accuracy (Spot equivalence) with the ranker at each ``confidence`` of
  ``--confidences`` (1.0: the ranker never answers, the seq2seq does), the choice of
  ``pipeline.RANKER_CONFIDENCE``;
- the whole pipeline on the same utterances with names from :data:`VAL_NAMES` (neither a
  training name nor one of the unseen-names test environment's), and how many utterances lost
  a span that grounded nowhere: what the tagger's ``tag_unknown`` was checked by.
"""
from __future__ import annotations

import argparse
import os
import sys

VAL_NAMES = ("pantry", "attic", "basement stairs", "tool cupboard", "wine cellar", "sunroom",
             "boiler room", "mud room", "laundry chute", "piano", "fireplace", "aquarium tank",
             "bookcase", "treadmill", "walk in closet", "coat hook", "umbrella stand",
             "recycling bin", "sewing room", "playroom", "nursery", "study nook")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("runs", nargs="+")
    ap.add_argument("--confidences", default="0,0.5,0.8,1.0")
    args = ap.parse_args(argv)
    os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")
    import torch

    torch.set_num_threads(2)
    from ltlkit.neural.translation import data as D
    from ltlkit.neural.translation.evaluate import grounded_scores, lifted_scores, name_pairs
    from ltlkit.neural.translation.pipeline import Translator
    from ltlkit.neural.translation.train import split_pairs

    assert not set(VAL_NAMES) & (set(D.TRAIN_NAMES) | set(D.UNSEEN_NAMES))
    for run in args.runs:
        tr = Translator(run)
        val = split_pairs(tr.config)["val"]
        for c in (float(x) for x in args.confidences.split(",")):
            r = lifted_scores(Translator(run, confidence=c), val)
            print(f"{run}: val lifted, confidence {c:g}: {100 * r['accuracy']:.1f}% of {r['n']}")
        r = grounded_scores(tr, name_pairs(val, VAL_NAMES, seed=3))
        print(f"{run}: val pipeline with validation names: {100 * r['accuracy']:.1f}% of "
              f"{r['n']}, {r['ungrounded']} ungrounded")
    print(f"load average: {os.getloadavg()}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
