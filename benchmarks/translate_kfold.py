"""K-fold accuracy of the translator's lifted ranker over train+val (the test split is never read).

Usage::

    python benchmarks/translate_kfold.py [--kinds inventory,structured] [--folds 5] [--seed 0]

The Lang2LTL pairs of the default run's ``train`` and ``val`` parts (``utterance_split`` seed
0; its ``test`` part is left out) are cut into ``--folds`` folds by distinct utterance,
stratified by pattern group. For each fold, a ranker of each kind is trained on the other
folds plus the kitchen templates by ``ltlkit train translator``'s own ranker training
(``train._train_ranker``: frozen MiniLM states of each utterance as written and
``ranker_variants - 1`` augmented copies; the epoch of least loss on an inner validation
part kept: a tenth of the other folds' utterances, left out of training) and scored on the
fold's utterances as written: the top formula Spot-equivalent to the gold one. Each
utterance (and its augmented copy, drawn once) is read by MiniLM once for all folds.
``inventory`` is the run's
:class:`~ltlkit.neural.translation.model.FormulaRanker` (a classifier over the training
formulas); ``structured`` is :class:`~ltlkit.neural.translation.structured.StructuredRanker`
(skeleton × slot order). Prints each fold's accuracy, the mean and the spread (sample
standard deviation over folds). The seq2seq fallback is not trained here: an utterance whose
arity the fold's ranker has no formula for counts as a miss.
"""
from __future__ import annotations

import argparse
import os
import sys
import time


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--kinds", default="inventory,structured")
    ap.add_argument("--folds", type=int, default=5)
    ap.add_argument("--only", type=int, default=None, help="run this fold only")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--epochs", type=int, default=15)
    ap.add_argument("--variants", type=int, default=2)
    ap.add_argument("--dim", type=int, default=96)
    ap.add_argument("--layers", type=int, default=1)
    ap.add_argument("--keep", default="loss", choices=("loss", "last"),
                    help="the ranker epoch kept (TrainConfig.ranker_keep)")
    ap.add_argument("--inner", type=float, default=0.1,
                    help="share of the other folds' utterances held out to choose the epoch "
                         "by (0: none, the ranker trains on them all and keeps its last epoch, "
                         "as TrainConfig.ranker_fit_val)")
    ap.add_argument("--misses", action="store_true", help="print the misses of each kind")
    args = ap.parse_args(argv)
    os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")
    os.environ.setdefault("HF_HUB_OFFLINE", "1")
    import dataclasses

    import numpy as np
    import torch

    torch.set_num_threads(2)
    from ltlkit.formula import parse
    from ltlkit.neural.data.embeddings import Embedder
    from ltlkit.neural.translation import data as D
    from ltlkit.neural.translation.model import ModelConfig, ranker_text
    from ltlkit.neural.translation.structured import StructuredTargets
    from ltlkit.neural.translation.train import (
        TrainConfig,
        TranslatorModels,
        _train_ranker,
        _vocabs,
        split_pairs,
    )

    cfg = TrainConfig(ranker_epochs=args.epochs, ranker_variants=args.variants,
                      seed=args.seed, ranker_keep=args.keep if args.inner > 0 else "last")
    parts = split_pairs(TrainConfig())  # the default run's split (seed 0): test left out
    pool = list(parts["train"]) + list(parts["val"])
    templates = D.template_pairs("train", n=cfg.templates, seed=0)
    rng = np.random.default_rng(args.seed)
    by_group: dict[str, list[str]] = {}
    texts: dict[str, list[int]] = {}
    for i, p in enumerate(pool):
        texts.setdefault(p.text, []).append(i)
    for t, idx in texts.items():
        by_group.setdefault(pool[idx[0]].group, []).append(t)
    fold_of = [0] * len(pool)
    for g in sorted(by_group):
        items = sorted(by_group[g])
        rng.shuffle(items)
        for j, t in enumerate(items):
            for i in texts[t]:
                fold_of[i] = j % args.folds
    everything = pool + templates
    K = args.variants
    aug = np.random.default_rng(args.seed + 7)
    variants = [[p.words] + [D.augment(p, aug) for _ in range(K - 1)] for p in everything]
    start = time.perf_counter()
    memo: dict[str, np.ndarray] = {}
    base = Embedder(clean=False, cache=False, progress=False)

    class Memo:
        """The embedder, each text read once."""

        model = base.model

        def token_states(self, batch: list[str]) -> list[np.ndarray]:
            new = [t for t in dict.fromkeys(batch) if t not in memo]
            for i in range(0, len(new), 256):
                for t, st in zip(new[i:i + 256], base.token_states(new[i:i + 256]),
                                 strict=True):
                    memo[t] = st.astype(np.float16)
            return [memo[t].astype(np.float32) for t in batch]

    embedder = Memo()
    embedder.token_states([ranker_text(w) for v in variants for w in v])
    tokenize = base.model.tokenizer.tokenize
    print(f"{len(memo)} utterances read in {time.perf_counter() - start:.0f} s", flush=True)
    eq_cache: dict[tuple[str, str], bool] = {}

    def same(f: str, gold: str) -> bool:
        key = (f, gold)
        if key not in eq_cache:
            eq_cache[key] = f == gold or str(parse(f)) == str(parse(gold)) or parse(
                f).equivalent(gold, semantics="infinite")
        return eq_cache[key]

    folds = [args.only] if args.only is not None else list(range(args.folds))
    for kind in args.kinds.split(","):
        mcfg = dataclasses.replace(ModelConfig(), rank_dim=args.dim, rank_layers=args.layers,
                                   rank_structured=kind == "structured")
        accs = []
        for fold in folds:
            torch.manual_seed(args.seed * 100 + fold)
            frng = np.random.default_rng(args.seed * 100 + fold)
            rest = [i for i in range(len(pool)) if fold_of[i] != fold]
            # the epoch is chosen on an inner validation part of the other folds (a tenth of
            # their utterances, not trained on), as a run chooses it on its val split
            inner_texts = sorted({pool[i].text for i in rest})
            inner = set(frng.choice(len(inner_texts), size=int(args.inner * len(inner_texts)),
                                    replace=False).tolist())
            chosen = {inner_texts[j] for j in inner}
            tr = [i for i in rest if pool[i].text not in chosen] + list(
                range(len(pool), len(everything)))
            ho = [pool[i] for i in range(len(pool)) if fold_of[i] == fold]
            # with --inner 0 the last epoch is kept: the one held-out pair given as "val" is
            # only looked at for the summary's loss, never to choose anything
            val = [pool[i] for i in rest if pool[i].text in chosen] or ho[:1]
            train = [everything[i] for i in tr]
            t0 = time.perf_counter()
            src, tag = _vocabs(train)
            structure = (StructuredTargets.from_pairs([p.formula for p in train],
                                                      [p.group for p in train])
                         if mcfg.rank_structured else None)
            models = TranslatorModels(src, tag, mcfg, sorted({p.formula for p in train}),
                                      ranker=True, structure=structure)
            summary = _train_ranker(models, train, val, cfg, frng, False, embedder=embedder,
                                    words=[w for i in tr for w in variants[i]])
            models.eval()
            states = embedder.token_states([ranker_text(p.words) for p in ho])
            best = models.rank(states, [p.words for p in ho], [p.n_props for p in ho],
                               tokenize, keep=1)
            hits = [bool(b) and same(b[0][0], p.formula) for b, p in zip(best, ho, strict=True)]
            accs.append(float(np.mean(hits)))
            print(f"{kind} fold {fold}: {100 * accs[-1]:.1f}% of {len(ho)} (epoch "
                  f"{summary['ranker_best_epoch']}, {time.perf_counter() - t0:.0f} s)",
                  flush=True)
            if args.misses:
                for b, p, ok in zip(best, ho, hits, strict=True):
                    if not ok:
                        print(f"  MISS [{p.group}] {p.text!r}: gold {p.formula} got "
                              f"{b[0][0] if b else None}")
        a = 100 * np.array(accs)
        spread = a.std(ddof=1) if len(a) > 1 else 0.0
        print(f"== {kind}: {a.mean():.1f} ± {spread:.1f} (folds {folds} of {args.folds}, seed "
              f"{args.seed}, dim {args.dim}, layers {args.layers}, epochs {args.epochs}, "
              f"keep {cfg.ranker_keep}, inner {args.inner:g}, "
              f"{len(pool)} utterances)", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
