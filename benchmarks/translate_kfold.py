"""K-fold accuracy of the translator's lifted ranker over train+val (the test split is never read).

Usage::

    python benchmarks/translate_kfold.py [--kinds inventory,structured] [--folds 5] [--seed 0]

The Lang2LTL pairs of the default run's ``train`` and ``val`` parts (``utterance_split`` seed
0; its ``test`` part is left out) are cut into ``--folds`` folds by distinct utterance,
stratified by pattern group. For each fold, a ranker of each kind is trained on the other
folds plus the kitchen templates (as ``ltlkit train translator`` trains it: frozen MiniLM
states of each utterance as written and ``ranker_variants - 1`` augmented copies, AdamW 1e-3,
the epoch of least held-out loss kept) and scored on the fold's utterances as written: the
top formula Spot-equivalent to the gold one. ``inventory`` is the run's
:class:`~ltlkit.neural.translation.model.FormulaRanker` (a classifier over the training
formulas); ``structured`` is :class:`~ltlkit.neural.translation.structured.StructuredRanker`
(skeleton × slot order). Prints each fold's accuracy, the mean and the spread (sample
standard deviation over folds), at the kept epoch and at the last one.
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
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--epochs", type=int, default=15)
    ap.add_argument("--variants", type=int, default=2)
    ap.add_argument("--dim", type=int, default=96)
    ap.add_argument("--misses", action="store_true", help="print the misses of each kind")
    args = ap.parse_args(argv)
    os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")
    os.environ.setdefault("HF_HUB_OFFLINE", "1")
    import numpy as np
    import torch

    torch.set_num_threads(2)
    from ltlkit.neural.data.embeddings import Embedder
    from ltlkit.neural.translation import data as D
    from ltlkit.neural.translation import structured as ST
    from ltlkit.neural.translation.model import FormulaRanker, ModelConfig, ranker_inputs, \
        ranker_text
    from ltlkit.neural.translation.train import TrainConfig, split_pairs
    from ltlkit.formula import parse

    cfg = TrainConfig()
    parts = split_pairs(cfg)
    pool = list(parts["train"]) + list(parts["val"])
    templates = D.template_pairs("train", n=cfg.templates, seed=cfg.seed)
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
    start = time.perf_counter()
    embedder = Embedder(clean=False, cache=False, progress=False)
    tokenize = embedder.model.tokenizer.tokenize
    aug_rng = np.random.default_rng(args.seed + 7)
    words = [p.words if k == 0 else D.augment(p, aug_rng) for p in everything for k in range(K)]
    states = []
    for i in range(0, len(words), 256):
        states += [s.astype(np.float16) for s in embedder.token_states(
            [ranker_text(w) for w in words[i:i + 256]])]
    pieces = [ST.placeholder_pieces(w, tokenize) for w in words]
    print(f"{len(words)} utterances read in {time.perf_counter() - start:.0f} s", flush=True)
    eq_cache: dict[tuple[str, str], bool] = {}

    def same(f: str, gold: str) -> bool:
        key = (f, gold)
        if key not in eq_cache:
            eq_cache[key] = f == gold or str(parse(f)) == str(parse(gold)) or parse(
                f).equivalent(gold, semantics="infinite")
        return eq_cache[key]

    mcfg = ModelConfig(rank_dim=args.dim)
    results: dict[str, list[tuple[float, float]]] = {}
    for kind in args.kinds.split(","):
        results[kind] = []
        for fold in range(args.folds):
            torch.manual_seed(args.seed * 100 + fold)
            frng = np.random.default_rng(args.seed * 100 + fold)
            tr = [i for i in range(len(pool)) if fold_of[i] != fold] + list(
                range(len(pool), len(everything)))
            ho = [i for i in range(len(pool)) if fold_of[i] == fold]
            t0 = time.perf_counter()
            accs, loss_best = [], (float("inf"), 0)
            if kind == "inventory":
                formulas = sorted({everything[i].formula for i in tr})
                index = {f: j for j, f in enumerate(formulas)}
                props = torch.tensor([len(parse(f).aps) for f in formulas])
                model = FormulaRanker(len(formulas), mcfg)
            else:
                st = ST.StructuredTargets([everything[i].formula for i in tr],
                                          [everything[i].group for i in tr])
                model = ST.StructuredRanker(len(st.skeletons), mcfg.rank_dim, mcfg.heads,
                                            mcfg.rank_layers, mcfg.dropout)
                cells = {i: st.targets(everything[i].formula, everything[i].group)
                         for i in tr + ho}
            opt = torch.optim.AdamW(model.parameters(), lr=1e-3, weight_decay=cfg.weight_decay)

            def run(rows: list[int], variants: list[int], train: bool) -> tuple:
                sts = [states[i * K + v] for i, v in zip(rows, variants, strict=True)]
                x, pad = ranker_inputs(sts)
                ns = [everything[i].n_props for i in rows]
                if kind == "inventory":
                    logits = model(x, pad)
                    wrong = props[None] != torch.tensor(ns)[:, None]
                    logp = torch.log_softmax(logits.masked_fill(wrong, -1e9), -1)
                    y = torch.tensor([index.get(everything[i].formula, -100) for i in rows])
                    known = y >= 0
                    loss = torch.nn.functional.nll_loss(logp[known], y[known])
                    if train:
                        return loss, None
                    top = logp.argmax(-1).tolist()
                    preds = [formulas[j] if logp[r, j] > -1e8 else "" for r, j in
                             enumerate(top)]
                    return loss, preds
                pc = ST.pieces_tensor([pieces[i * K + v] for i, v in
                                       zip(rows, variants, strict=True)], x.shape[1])
                loss = ST.structured_loss(model, st, x, pad, pc, ns, [cells[i] for i in rows])
                if train:
                    return loss, None
                out = ST.structured_predict(model, st, x, pad, pc, ns, keep=1)
                return loss, [o[0][0] if o else "" for o in out]

            for epoch in range(args.epochs):
                model.train()
                for chunk in np.array_split(frng.permutation(tr),
                                            max(1, len(tr) // cfg.batch_size // 2)):
                    rows = [int(j) for j in chunk]
                    loss, _ = run(rows, [int(frng.integers(K)) for _ in rows], True)
                    opt.zero_grad()
                    loss.backward()
                    opt.step()
                model.eval()
                with torch.no_grad():
                    vloss, preds = run(ho, [0] * len(ho), False)
                acc = float(np.mean([same(f, everything[i].formula) if f else False
                                     for f, i in zip(preds, ho, strict=True)]))
                accs.append((acc, preds))
                if float(vloss) < loss_best[0]:
                    loss_best = (float(vloss), epoch)
            kept, last = accs[loss_best[1]][0], accs[-1][0]
            results[kind].append((kept, last))
            print(f"{kind} fold {fold}: {100 * kept:.1f}% (epoch {loss_best[1] + 1}), last "
                  f"{100 * last:.1f}% of {len(ho)} in {time.perf_counter() - t0:.0f} s",
                  flush=True)
            if args.misses:
                for f, i in zip(accs[loss_best[1]][1], ho, strict=True):
                    if not (f and same(f, everything[i].formula)):
                        p = everything[i]
                        print(f"  MISS [{p.group}] {p.text!r}: gold {p.formula} got {f}")
        a = np.array(results[kind]) * 100
        print(f"== {kind}: kept {a[:, 0].mean():.1f} ± {a[:, 0].std(ddof=1):.1f}, last "
              f"{a[:, 1].mean():.1f} ± {a[:, 1].std(ddof=1):.1f} (folds {args.folds}, seed "
              f"{args.seed}, {len(pool)} utterances)", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
