"""Scoring the translator by Spot equivalence (``benchmarks/translate.py``).

- :func:`lifted_scores`: lifted utterances (placeholders given) → top-1 formula, equivalent
  to the gold one under infinite-word LTL semantics (Spot), as Lang2LTL scores;
- :func:`grounded_scores`: the whole pipeline on utterances whose placeholders are replaced by
  names of an environment (recognition and grounding included), scored against the gold
  formula over those names.

Every output is also re-parsed with :func:`ltlkit.parse` (``valid``).

:func:`translator_rows` puts them together for one run folder, as ``ltlkit evaluate`` prints
them (``benchmarks/translate.py`` adds the bag-of-words baseline and trains missing runs).
"""
from __future__ import annotations

import time
from collections.abc import Sequence
from typing import Any

import numpy as np

from ltlkit.errors import GroundingError
from ltlkit.formula import Formula, parse
from ltlkit.neural.translation import data as D

__all__ = ["bow_baseline", "format_rows", "grounded_scores", "kitchen_items", "lifted_scores",
           "name_pairs", "natsgld_scores", "translator_rows"]


def _equivalent(a: Formula, b: str) -> bool:
    return str(a) == str(parse(b)) or a.equivalent(b, semantics="infinite")


def lifted_scores(translator: Any, pairs: Sequence[D.LiftedPair], *, batch: int = 64
                  ) -> dict[str, Any]:
    """Accuracy, validity and time per utterance of lifted translation on ``pairs``."""
    hits, valid = 0, 0
    per_group: dict[str, list[int]] = {}
    start = time.perf_counter()
    outs = []
    for i in range(0, len(pairs), batch):
        chunk = pairs[i:i + batch]
        outs += translator.translate_lifted([p.words for p in chunk],
                                            [p.n_props for p in chunk])
    elapsed = time.perf_counter() - start
    misses: list[dict[str, Any]] = []
    for p, beams in zip(pairs, outs, strict=True):
        f = beams[0][0]
        valid += str(parse(str(f))) == str(f)
        ok = _equivalent(f, p.formula)
        hits += ok
        g = per_group.setdefault(p.group, [0, 0])
        g[0] += ok
        g[1] += 1
        if not ok and len(misses) < 20:
            misses.append({"utterance": p.text, "gold": p.formula, "got": str(f)})
    n = max(len(pairs), 1)
    return {"n": len(pairs), "accuracy": hits / n, "valid": valid / n,
            "ms_per_utterance": 1000 * elapsed / n,
            "per_group": {k: v[0] / v[1] for k, v in sorted(per_group.items())},
            "misses": misses}


def name_pairs(pairs: Sequence[D.LiftedPair], names: Sequence[str], *, seed: int = 0,
               article: float = 0.5) -> list[tuple[str, str, list[str]]]:
    """(utterance, gold formula, propositions used) with distinct ``names`` put in for the
    placeholders ("the" before some), the propositions being the names with ``_``."""
    rng = np.random.default_rng(seed)
    out = []
    for p in pairs:
        chosen = [names[int(j)] for j in rng.choice(len(names), size=D.MAX_PLACEHOLDERS,
                                                    replace=False)]
        words: list[str] = []
        for w in p.words:
            if w in D.SLOTS:
                name = chosen[D.SLOTS.index(w)]
                if rng.random() < article and (not words or words[-1] != "the"):
                    words.append("the")
                words.append(name)
            else:
                words.append(w)
        props = [n.replace(" ", "_") for n in chosen]
        gold = p.formula
        for k in range(D.MAX_PLACEHOLDERS, 0, -1):
            gold = gold.replace(f"p{k}", props[k - 1])
        out.append((" ".join(words), gold, props))
    return out


def grounded_scores(translator: Any, items: Sequence[tuple[str, str, Any]], props: Any = None,
                    *, batch: int = 64) -> dict[str, Any]:
    """Whole-pipeline accuracy on (utterance, gold, propositions) items; ``props`` (e.g. a
    Workspace) replaces each item's own propositions when given. An utterance whose spans
    do not all ground counts as a miss (``ungrounded``)."""
    hits, valid, ungrounded = 0, 0, 0
    misses: list[dict[str, Any]] = []
    elapsed = 0.0
    for i in range(0, len(items), batch):
        chunk = items[i:i + batch]
        groups: dict[Any, list[int]] = {}
        for j, (_, _, ps) in enumerate(chunk):
            key = id(props) if props is not None else tuple(ps)
            groups.setdefault(key, []).append(j)
        results: list[Any] = [None] * len(chunk)
        for rows in groups.values():
            use = props if props is not None else chunk[rows[0]][2]
            start = time.perf_counter()
            try:
                outs = translator.translate([chunk[j][0] for j in rows], use)
            except GroundingError:
                outs = []
                for j in rows:
                    try:
                        outs += translator.translate([chunk[j][0]], use)
                    except GroundingError:
                        outs.append(None)
            elapsed += time.perf_counter() - start
            for j, o in zip(rows, outs, strict=True):
                results[j] = o
        for (u, gold, _), t in zip(chunk, results, strict=True):
            if t is None or t.formula is None:
                ungrounded += 1
                if len(misses) < 20:
                    misses.append({"utterance": u, "gold": gold, "got": None})
                continue
            valid += str(parse(str(t.formula))) == str(t.formula)
            ok = _equivalent(t.formula, gold)
            hits += ok
            if not ok and len(misses) < 20:
                misses.append({"utterance": u, "gold": gold, "got": str(t.formula),
                               "spans": [(g.span, g.proposition) for g in t.groundings]})
    n = max(len(items), 1)
    return {"n": len(items), "accuracy": hits / n, "valid_of_translated":
            valid / max(len(items) - ungrounded, 1), "ungrounded": ungrounded,
            "ms_per_utterance": 1000 * elapsed / n, "misses": misses}


def bow_baseline(train: Sequence[D.LiftedPair], test: Sequence[D.LiftedPair]) -> float:
    """Accuracy of the nearest training utterance's formula (Jaccard word overlap)."""
    sets = [set(p.words) for p in train]
    hits = 0
    for p in test:
        w = set(p.words)
        j = int(np.argmax([len(w & s) / max(len(w | s), 1) for s in sets]))
        hits += _equivalent(parse(train[j].formula), p.formula)
    return hits / max(len(test), 1)


def kitchen_items(n: int, seed: int) -> list[tuple[str, str, None]]:
    """Kitchen templates from the held-out phrase lists with kitchen region names or aliases
    put in ("the" before most): (utterance, gold formula over region names, None)."""
    from ltlkit.workspace import Workspace

    regions = list(Workspace.kitchen().regions)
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


def natsgld_scores(translator: Any, root: str | Any) -> dict[str, Any]:
    """The real NatSGLD utterances through the whole pipeline on the kitchen: Spot
    equivalence with the task's template, the share translated (every span grounded) and the
    share whose propositions all occur in the template."""
    from ltlkit.neural.data.natsgld import load_natsgld
    from ltlkit.workspace import Workspace

    samples, _ = load_natsgld(root)
    ws = Workspace.kitchen()
    hits = translated = precise = 0
    start = time.perf_counter()
    for s in samples:
        try:
            t = translator.translate([s.instruction], ws)[0]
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


def translator_rows(run: Any, *, natsgld: Any = None, kitchen: int = 300,
                    baselines: bool = True) -> dict[str, dict[str, Any]]:
    """The evaluation rows of a translator run folder, on its own split's test part (scored
    once, here; the val part chose its epochs):

    - a run split by utterance: the held-out Lang2LTL utterances lifted (with a ranker, also
      without it: the seq2seq's beams re-scored with the training formulas, and the beams
      alone; with ``baselines`` the bag-of-words nearest utterance), the same utterances with
      names of an environment no training name shares a word with (whole pipeline), the
      kitchen's held-out phrasings on the kitchen (``kitchen`` items), and with ``natsgld`` (a
      folder) the real NatSGLD speech;
    - a run split by pattern type: the held-out pattern types, and the seen types' val part.
    """
    from ltlkit.neural.translation.pipeline import Translator
    from ltlkit.neural.translation.train import split_pairs
    from ltlkit.workspace import Workspace

    tr = Translator(run)
    parts = split_pairs(tr.config)
    test = parts["test"]
    rows: dict[str, dict[str, Any]] = {}
    tr.translate_lifted([["go", "to", "P1"]], [1])  # warm-up (tables, MiniLM)
    if tr.config.split == "pattern":
        held = ", ".join(tr.config.held_patterns)
        rows[f"pattern-type split, held out {held} (lifted)"] = lifted_scores(tr, test)
        rows["pattern-type split: seen types' val (lifted)"] = lifted_scores(tr, parts["val"])
        return rows
    if test:  # a run with the Lang2LTL pairs
        rows["lang2ltl utterance split (lifted)"] = lifted_scores(tr, test)
        if tr.models.ranker is not None:
            seq = Translator(run, confidence=1.0)
            rows["  seq2seq beams + training formulas re-scored, no ranker (lifted)"] = \
                lifted_scores(seq, test)
            rows["  seq2seq beams alone (lifted)"] = lifted_scores(
                Translator(run, rerank=False), test)
        if baselines:
            rows["bag-of-words baseline (lifted)"] = {"n": len(test), "accuracy": bow_baseline(
                parts["train"], test)}
        rows["unseen-names env (pipeline)"] = grounded_scores(
            tr, name_pairs(test, D.UNSEEN_NAMES, seed=1))
    if kitchen:
        rows["kitchen held-out phrasings (pipeline)"] = grounded_scores(
            tr, kitchen_items(kitchen, seed=5), Workspace.kitchen())
    if natsgld is not None:
        rows["NatSGLD real speech vs task template (pipeline)"] = natsgld_scores(tr, natsgld)
    return rows


def format_rows(rows: dict[str, dict[str, Any]]) -> str:
    """The rows as a plain table (``ltlkit evaluate``, ``benchmarks/translate.py``)."""
    out = [f"{'evaluation':66s} {'n':>5s} {'Spot-equiv.':>11s} {'ms/utt':>8s}"]
    for name, r in rows.items():
        ms = f"{r['ms_per_utterance']:.1f}" if "ms_per_utterance" in r else "-"
        extra = "".join(f"  {k} {100 * r[k]:.1f}%" for k in
                        ("valid", "translated", "propositions_in_template") if k in r)
        extra += f"  ungrounded {r['ungrounded']}" if "ungrounded" in r else ""
        out.append(f"{name:66s} {r['n']:5d} {100 * r['accuracy']:10.1f}% {ms:>8s}{extra}")
    return "\n".join(out)
