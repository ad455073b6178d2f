"""Open-vocabulary instruction→LTL (``ltlkit.translate``): Spot-equivalence accuracy.

Usage::

    python benchmarks/translate.py --run RUN [--pattern-run RUN2] [--json OUT.json]

``RUN`` is a translator run (``ltlkit train translator --out RUN``; trained here when the
folder has no model). Rows, all scored by Spot equivalence (infinite-word LTL) of the top-1
formula with the gold one:

- ``lang2ltl utterance split``: the run's held-out test utterances (split by distinct lifted
  utterance, stratified by pattern; the val part chose the epochs and the ranker's
  confidence), lifted (placeholders given); with a ranker, the same utterances also without it
  (the seq2seq's beams re-scored with the training formulas, and the beams alone);
- ``unseen-names env``: the same test utterances with names of an environment that no
  training name shares a word with (``data.UNSEEN_NAMES``), through the whole pipeline
  (recognition, grounding, lifted translation, substitution);
- ``kitchen held-out phrasings``: kitchen templates built only from held-out phrase lists,
  with kitchen region names or aliases, through the whole pipeline on ``Workspace.kitchen()``;
- ``pattern-type split`` (with ``--pattern-run``, trained here with three pattern types held
  out): accuracy on the unseen pattern types, as it is;
- ``NatSGLD real speech`` (when ``../shared/natsgld`` or ``--natsgld ROOT`` is there): the
  aligned utterances through the whole pipeline on the kitchen; Spot equivalence with the
  task's template (which names regions the speech never says: "pick up an onion" is
  ``F(onion & F cutting_board) & G !stove``), the share translated (every span grounded) and
  the share whose propositions all occur in the template (grounding precision);
- a bag-of-words baseline (nearest training utterance by word overlap, its formula) beside
  the lifted rows.

Times are per utterance in batches of 64 on this machine's CPUs (``torch`` threads: 2);
the load average is printed with them.
"""
from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

HELD_PATTERNS = ("strictly_ordered_visit", "upper_restricted_avoidance", "delayed_reaction")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--run", required=True)
    ap.add_argument("--pattern-run", default=None)
    ap.add_argument("--json", default=None)
    ap.add_argument("--kitchen", type=int, default=300, help="kitchen held-out items")
    ap.add_argument("--natsgld", default=str(Path(__file__).resolve().parents[1].parent
                                             / "shared" / "natsgld"))
    args = ap.parse_args(argv)
    os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")
    import torch

    torch.set_num_threads(2)
    from ltlkit.neural.translation.evaluate import format_rows, translator_rows
    from ltlkit.neural.translation.train import TrainConfig, train_translator

    report: dict = {"load_average_start": os.getloadavg()}
    todo = [("train", Path(args.run), TrainConfig())]
    if args.pattern_run:
        todo.append(("pattern_train", Path(args.pattern_run),
                     TrainConfig(split="pattern", held_patterns=HELD_PATTERNS)))
    for key, run, cfg in todo:
        if not (run / "model.safetensors").is_file():
            t = time.perf_counter()
            report[key] = train_translator(run, cfg)
            report[key]["wall_s"] = time.perf_counter() - t
    natsgld = args.natsgld if Path(args.natsgld).is_dir() else None
    rows = translator_rows(args.run, natsgld=natsgld, kitchen=args.kitchen)
    if args.pattern_run:
        rows.update(translator_rows(args.pattern_run))
    report["rows"] = rows
    report["load_average_end"] = os.getloadavg()
    print(format_rows(rows))
    print(f"load average: start {report['load_average_start']}, end {report['load_average_end']}")
    if args.json:
        Path(args.json).write_text(json.dumps(report, indent=2, default=str) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
