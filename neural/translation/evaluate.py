"""Scoring the translator by Spot equivalence (``benchmarks/translate.py``).

- :func:`lifted_scores`: lifted utterances (placeholders given) → top-1 formula, equivalent
  to the gold one under infinite-word LTL semantics (Spot), as Lang2LTL scores;
- :func:`grounded_scores`: the whole pipeline on utterances whose placeholders are replaced by
  names of an environment (recognition and grounding included), scored against the gold
  formula over those names.

Every output is also re-parsed with :func:`ltlkit.parse` (``valid``).
"""
from __future__ import annotations

import time
from collections.abc import Sequence
from typing import Any

import numpy as np

from ltlkit.errors import GroundingError
from ltlkit.formula import Formula, parse
from ltlkit.neural.translation import data as D

__all__ = ["grounded_scores", "lifted_scores", "name_pairs"]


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
