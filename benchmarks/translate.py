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

import numpy as np

HELD_PATTERNS = ("strictly_ordered_visit", "upper_restricted_avoidance", "delayed_reaction")


def _bow_baseline(train: list, test: list) -> float:
    """Nearest training utterance by Jaccard word overlap; its formula; Spot equivalence."""
    sets = [set(p.words) for p in train]
    hits = 0
    for p in test:
        w = set(p.words)
        j = int(np.argmax([len(w & s) / max(len(w | s), 1) for s in sets]))
        hits += train[j].formula == p.formula or __import__("ltlkit").parse(
            train[j].formula).equivalent(p.formula, semantics="infinite")
    return hits / max(len(test), 1)


def _kitchen_items(n: int, seed: int) -> list:
    from ltlkit.neural.translation import data as D
    from ltlkit.workspace import Workspace

    ws = Workspace.kitchen()
    regions = [r for r in ws.regions]
    rng = np.random.default_rng(seed)
    items = []
    for p in D.template_pairs("heldout", n=n, seed=seed):
        chosen = [regions[int(j)] for j in rng.choice(len(regions), size=D.MAX_PLACEHOLDERS,
                                                      replace=False)]
        words = []
        for w in p.words:
            if w in D.SLOTS:
                r = chosen[D.SLOTS.index(w)]
                forms = [r.name.replace("_", " "), *r.aliases]
                if rng.random() < 0.6:
                    words.append("the")
                words.append(forms[int(rng.integers(len(forms)))])
            else:
                words.append(w)
        gold = p.formula
        for k in range(D.MAX_PLACEHOLDERS, 0, -1):
            gold = gold.replace(f"p{k}", chosen[k - 1].name)
        items.append((" ".join(words), gold, None))
    return items


def _natsgld(tr, root: str) -> dict:
    from ltlkit.errors import GroundingError
    from ltlkit.neural.data.natsgld import load_natsgld
    from ltlkit.workspace import Workspace

    samples, _ = load_natsgld(root)
    ws = Workspace.kitchen()
    hits = translated = precise = 0
    start = time.perf_counter()
    for s in samples:
        try:
            t = tr.translate([s.instruction], ws)[0]
        except GroundingError:
            continue
        if t.formula is None:
            continue
        translated += 1
        hits += t.formula.equivalent(s.formula, semantics="infinite")
        precise += set(t.formula.aps) <= set(s.formula.aps)
    n = max(len(samples), 1)
    return {"n": len(samples), "accuracy": hits / n, "translated": translated / n,
            "propositions_in_template": precise / max(translated, 1),
            "ms_per_utterance": 1000 * (time.perf_counter() - start) / n}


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
    from ltlkit.neural.translation import data as D
    from ltlkit.neural.translation.evaluate import grounded_scores, lifted_scores, name_pairs
    from ltlkit.neural.translation.pipeline import Translator
    from ltlkit.neural.translation.train import TrainConfig, split_pairs, train_translator
    from ltlkit.workspace import Workspace

    report: dict = {"load_average_start": os.getloadavg()}
    run = Path(args.run)
    if not (run / "model.safetensors").is_file():
        t = time.perf_counter()
        report["train"] = train_translator(run, TrainConfig())
        report["train"]["wall_s"] = time.perf_counter() - t
    tr = Translator(run)
    parts = split_pairs(tr.config)
    test = parts["test"]
    tr.translate_lifted([test[0].words], [test[0].n_props])  # warm-up (constraint tables)
    rows = {}
    rows["lang2ltl utterance split (lifted)"] = lifted_scores(tr, test)
    if tr.models.ranker is not None:  # the same test utterances without the ranker
        seq = Translator(run, confidence=1.0)
        seq.translate_lifted([test[0].words], [test[0].n_props])
        rows["  seq2seq beams + training formulas re-scored, no ranker (lifted)"] = \
            lifted_scores(seq, test)
        beams = Translator(run, rerank=False)
        rows["  seq2seq beams alone (lifted)"] = lifted_scores(beams, test)
    rows["bag-of-words baseline (lifted)"] = {"n": len(test), "accuracy": _bow_baseline(
        parts["train"], test)}
    rows["unseen-names env (pipeline)"] = grounded_scores(
        tr, name_pairs(test, D.UNSEEN_NAMES, seed=1))
    rows["kitchen held-out phrasings (pipeline)"] = grounded_scores(
        tr, _kitchen_items(args.kitchen, seed=5), Workspace.kitchen())
    if args.pattern_run:
        prun = Path(args.pattern_run)
        if not (prun / "model.safetensors").is_file():
            cfg = TrainConfig(split="pattern", held_patterns=HELD_PATTERNS)
            t = time.perf_counter()
            report["pattern_train"] = train_translator(prun, cfg)
            report["pattern_train"]["wall_s"] = time.perf_counter() - t
        ptr = Translator(prun)
        pparts = split_pairs(ptr.config)
        rows[f"pattern-type split, held out {', '.join(HELD_PATTERNS)} (lifted)"] = \
            lifted_scores(ptr, pparts["test"])
        rows["pattern-type split: seen types' val (lifted)"] = lifted_scores(ptr, pparts["val"])
    if Path(args.natsgld).is_dir():
        rows["NatSGLD real speech vs task template (pipeline)"] = _natsgld(tr, args.natsgld)
    report["rows"] = rows
    report["load_average_end"] = os.getloadavg()
    print(f"{'evaluation':62s} {'n':>5s} {'Spot-equiv.':>11s} {'ms/utt':>8s}")
    for name, r in rows.items():
        ms = f"{r['ms_per_utterance']:.1f}" if "ms_per_utterance" in r else "-"
        extra = "".join(f"  {k} {100 * r[k]:.1f}%" for k in
                        ("valid", "translated", "propositions_in_template") if k in r)
        extra += f"  ungrounded {r['ungrounded']}" if "ungrounded" in r else ""
        print(f"{name:62s} {r['n']:5d} {100 * r['accuracy']:10.1f}% {ms:>8s}{extra}")
    print(f"load average: start {report['load_average_start']}, end {report['load_average_end']}")
    if args.json:
        Path(args.json).write_text(json.dumps(report, indent=2, default=str) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
