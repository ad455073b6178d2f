"""Real NatSGLD speech → task: zero-shot vs adapted embeddings, with and without context.

Leave-one-participant-out over the labelled sessions (P40, P49 of ``../shared/natsgld``): the
session model's options (temperature, duration scale, robot factors) are chosen on one
participant's instructions and scored once on the other, both ways
(:func:`ltlkit.neural.natsgld_eval.lopo_select`); the transition masses come from the kitchen
dataset's synthetic training sessions, the adapted embedder (``--adapted RUN``, from
``ltlkit train embedder --out RUN``) from the kitchen training phrasings. Reported per
participant, for instructions only (three words or more, not only fillers) and for all aligned
utterances, in three contexts: none, session (earlier utterances, storyline, durations) and
session + robot (also the robot's actions completed by each utterance's start). Then the
confusion pairs that remain, every error of the best configuration, and the check that every
predicted formula is valid. ``--progress`` prints the robot's progress at each instruction
against its label (docs/robot_events.md). Last line: JSON.

    python benchmarks/natsgld_speech.py [--root ../shared/natsgld] [--adapted RUN] [--progress]
"""
from __future__ import annotations

import argparse
import json
import os
import sys
import time
from collections import Counter
from pathlib import Path

os.environ.setdefault("HF_HUB_OFFLINE", "1")
os.environ.setdefault("TRANSFORMERS_OFFLINE", "1")
os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    here = Path(__file__).resolve().parent.parent
    p.add_argument("--root", default=str(here.parent / "shared" / "natsgld"))
    p.add_argument("--adapted", default=None, metavar="RUN",
                   help="adapted-embedder run folder (ltlkit train embedder --out RUN)")
    p.add_argument("--progress", action="store_true",
                   help="also the robot's progress at each instruction vs its label")
    args = p.parse_args()

    import torch

    torch.set_num_threads(1)
    from ltlkit.neural.data.embeddings import Embedder
    from ltlkit.neural.data.natsgld import is_instruction, load_events, load_natsgld
    from ltlkit.neural.data.robot_events import robot_actions, robot_progress
    from ltlkit.neural.data.tasks import TASKS, task
    from ltlkit.neural.intent import IntentClassifier
    from ltlkit.neural.natsgld_eval import (
        CONTEXTS,
        classify_session,
        lopo_select,
        merge,
        param_grid,
        score,
    )
    from ltlkit.neural.session_model import calibrate_session, synthetic_sessions

    t0 = time.perf_counter()
    root = Path(args.root)
    samples, report = load_natsgld(root)
    pids = sorted({s.participant for s in samples})
    sets = {"instructions": {q: [s for s in samples if s.participant == q
                                 and is_instruction(s.instruction)] for q in pids},
            "all": {q: [s for s in samples if s.participant == q] for q in pids}}
    robot, unknown = {}, {}
    for q in pids:
        actions, unk = robot_actions(load_events(root / "events" / f"p{q}.dat").robot)
        robot[q], unknown[q] = tuple(actions), unk
    cal = calibrate_session(synthetic_sessions())
    print(f"NatSGLD {root}: {report.aligned} aligned utterances, "
          + ", ".join(f"P{q} {len(sets['instructions'][q])} instructions / "
                      f"{len(sets['all'][q])} all" for q in pids))
    print("robot actions: " + ", ".join(f"P{q} {len(robot[q])} (unmapped: {unknown[q] or 0})"
                                         for q in pids))
    print(f"session model from {cal.sessions} synthetic training sessions ({cal.transitions} "
          f"moves): stay {cal.stay:.3f}, advance {cal.advance:.3f}, back {cal.back:.4f}, "
          f"decay {cal.decay:.3f}")

    if args.progress:
        table: Counter[tuple[str, bool, int]] = Counter()
        for q in pids:
            for s in sets["instructions"][q]:
                prog = robot_progress(robot[q], float(s.start_ms or 0))
                if prog is not None:
                    table[(q, prog.finished, task(s.task).index - prog.index)] += 1
        print("robot progress at each instruction: (participant, finished, label - progress)")
        for key, n in sorted(table.items()):
            print(f"  P{key[0]} finished={key[1]!s:5s} label-progress={key[2]:+d}: {n}")

    embedders = {"zero-shot": Embedder(progress=False)}
    if args.adapted:
        from ltlkit.neural.adapt import load_embedder

        embedders["adapted"] = load_embedder(args.adapted)
    cache: dict[tuple[str, str], IntentClassifier] = {}
    # the kitchen library's held-out phrasings (never in the centroids nor in adaptation)
    held = [(p, t.label) for t in TASKS for p in t.heldout]
    kitchen = {}
    for emb, e in embedders.items():
        preds = IntentClassifier(e).predict([p for p, _ in held])
        kitchen[emb] = sum(x.task == lab for x, (_, lab) in zip(preds, held, strict=True)) / len(
            held)
    print("kitchen held-out phrasings, no context: " + ", ".join(
        f"{k} {v:.1%} (n = {len(held)})" for k, v in kitchen.items()))

    def classifier(emb: str, params: dict[str, object]) -> IntentClassifier:
        key = (emb, json.dumps(params, sort_keys=True))
        if key not in cache:
            cache[key] = IntentClassifier(embedders[emb], **cal.params(), **params)  # type: ignore[arg-type]
        return cache[key]

    results: dict[str, object] = {}
    best_key, best_acc, best_scores = "", -1.0, {}
    lines = []
    for emb in embedders:
        for ctx in CONTEXTS:
            def acc(params: dict[str, object], q: str, emb: str = emb, ctx: str = ctx) -> float:
                data = sets["instructions"][q]  # choices are made on instructions
                return score(data, classify_session(classifier(emb, params), data, ctx,
                                                    robot[q])).accuracy  # type: ignore[arg-type]

            folds = lopo_select(pids, param_grid(ctx), acc)  # type: ignore[arg-type]
            for which in ("instructions", "all"):
                per = {f.scored: score(sets[which][f.scored], classify_session(
                    classifier(emb, f.params), sets[which][f.scored], ctx,  # type: ignore[arg-type]
                    robot[f.scored])) for f in folds}
                total = merge(per)
                key = f"{emb} / {ctx} / {which}"
                results[key] = {"accuracy": round(total.accuracy, 4), "n": total.n,
                                "valid": total.valid,
                                "per_participant": {q: round(s.accuracy, 4)
                                                    for q, s in per.items()},
                                "folds": [{"scored": f.scored, "tuned_on": list(f.tuned_on),
                                           "params": f.params,
                                           "tune_accuracy": round(f.tune_accuracy, 4)}
                                          for f in folds]}
                lines.append((emb, ctx, which, per, total, folds))
                if which == "instructions" and total.accuracy > best_acc:
                    best_key, best_acc, best_scores = key, total.accuracy, per

    print("\ntask accuracy, leave one participant out (options chosen on the other one)")
    print(f"{'embedder':10s} {'context':14s} {'set':13s} " + " ".join(
        f"{'P' + q:>14s}" for q in pids) + f" {'total':>14s}  valid")
    for emb, ctx, which, per, total, _ in lines:
        cells = " ".join(f"{per[q].accuracy:7.1%} ({per[q].n:3d})" for q in pids)
        print(f"{emb:10s} {ctx:14s} {which:13s} {cells} {total.accuracy:7.1%} ({total.n:3d})"
              f"  {total.valid}/{total.n}")
    print("\nchosen options per fold (session + robot):")
    for emb, ctx, which, _, _, folds in lines:
        if ctx == "session+robot" and which == "instructions":
            for f in folds:
                print(f"  {emb}: score P{f.scored}, tuned on P{','.join(f.tuned_on)} "
                      f"({f.tune_accuracy:.1%}): {f.params}")
    best = merge(best_scores)
    print(f"\nbest: {best_key}: {best.accuracy:.1%}; confusion pairs (label -> predicted):")
    for (a, b), n in best.confusions.most_common():
        print(f"  {n} x {a} -> {b}")
    print("errors:")
    for text, a, b in best.errors:
        print(f"  {text!r}: {a} -> {b}")
    # the one-call path: every speech event of each file, from its earlier events only
    ev_samples, _ = load_natsgld(root, utterances="events")
    default = IntentClassifier.for_sessions(embedders["zero-shot"])
    events_acc = {}
    for q in pids:
        preds = default.predict_events(root / "events" / f"p{q}.dat")
        lab = [s for s in ev_samples if s.participant == q]
        got = [preds[s.uid.rsplit(":", 1)[1]] for s in lab]  # type: ignore[union-attr]
        ins = [i for i, s in enumerate(lab) if is_instruction(s.instruction)]
        sc_all, sc_ins = score(lab, got), score([lab[i] for i in ins], [got[i] for i in ins])
        events_acc[q] = {"events": len(preds), "labelled": sc_all.n,
                         "accuracy": round(sc_all.accuracy, 4),
                         "instructions": sc_ins.n,
                         "instructions_accuracy": round(sc_ins.accuracy, 4),
                         "valid": sc_all.valid == sc_all.n}
        print(f"predict_events(p{q}.dat), default options (IntentClassifier.for_sessions, "
              f"fixed from both folds' choices): {len(preds)} speech events, labelled "
              f"{sc_all.accuracy:.1%} (n = {sc_all.n}), instructions {sc_ins.accuracy:.1%} "
              f"(n = {sc_ins.n}), formulas valid: {sc_all.valid == sc_all.n}")
    valid = all(r["valid"] == r["n"] for r in results.values())  # type: ignore[index]
    valid = valid and all(v["valid"] for v in events_acc.values())
    print(f"every predicted formula valid: {valid}; {time.perf_counter() - t0:.0f} s")
    print(json.dumps({"benchmark": "natsgld_speech", "best": best_key,
                      "best_accuracy": round(best.accuracy, 4), "all_valid": valid,
                      "kitchen_heldout": {k: round(v, 4) for k, v in kitchen.items()},
                      "predict_events": events_acc,
                      "results": results}, sort_keys=True))
    return 0 if valid else 1


if __name__ == "__main__":
    sys.exit(main())
