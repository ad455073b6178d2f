"""Instruction → LTL over any set of propositions: recognition, grounding, lifted translation,
substitution (the engine of :func:`ltlkit.translate`).

1. **Recognition**: spans of the utterance that name places or objects. Exact matches of a
   proposition's name (``cutting_board`` read as "cutting board") or aliases come first
   (longest first; a plural ``-s``/``-es`` matches too), then fuzzy matches (difflib ratio >=
   :data:`FUZZY`, spelling slips such as "cuting board"), then the spans the trained tagger
   marks among the words left.
2. **Grounding**: a matched span grounds on its proposition (score 1.0, or the fuzzy ratio);
   a tagged span on the proposition whose name, aliases or description is most similar to it
   under the bundled MiniLM sentence embedding (cosine), when that similarity is at least
   :data:`MIN_SIMILARITY`. A span below it grounds nowhere: it is reported in
   :attr:`Translation.ungrounded` (and :func:`ltlkit.translate` raises
   :class:`~ltlkit.errors.GroundingError` naming it), never guessed.
3. **Lifted translation**: spans become placeholders ``P1 P2 ...`` by first appearance of
   their proposition; the seq2seq decodes a formula over ``p1 .. pn`` through the grammar
   constraint (only those n placeholders allowed), with a beam; beams that use all n
   placeholders rank first.
4. **Substitution** of the propositions for the placeholders and Spot's simplification.
"""
from __future__ import annotations

import difflib
import functools
import re
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import torch

from ltlkit.errors import CheckpointError, ConfigError, GroundingError, LtlkitError
from ltlkit.formula import Formula, parse
from ltlkit.neural.translation import data as D
from ltlkit.neural.translation.model import (
    TAGS,
    constrained_beams,
    ranker_text,
    sequence_logprobs,
    tagger_inputs,
)
from ltlkit.neural.translation.train import TranslatorModels, load_run

__all__ = ["FUZZY", "MIN_SIMILARITY", "RANKER_CONFIDENCE", "Grounding", "Proposition",
           "Translation", "Translator"]

FUZZY = 0.84  # least difflib ratio of a fuzzy name match
MIN_SIMILARITY = 0.55  # least MiniLM cosine for a tagged span to ground (paraphrases: 0.57-0.96,
# unrelated names 0.16-0.52 on a hand check; see tests/test_translate.py)
RANKER_CONFIDENCE = 0.0  # least ranker probability for its formula to stand without beams
MAX_WORDS = 200  # longest utterance read (words)
_SKIP = frozenset({"the", "a", "an", "that", "this", "those", "these", "my", "your", "its",
                   "some", "to", "and", "or", "of", "at", "in", "on", "then", ","})
_PLACEHOLDER = re.compile(r"\bp(\d)\b")


@dataclass(frozen=True)
class Proposition:
    """A proposition and the words that name it (``name`` with ``_`` as spaces, aliases,
    description)."""

    name: str
    aliases: tuple[str, ...] = ()
    description: str = ""

    @property
    def phrases(self) -> tuple[tuple[str, ...], ...]:
        """Word sequences that name it exactly."""
        out = [tuple(D.tokenize(self.name.replace("_", " ")))]
        out += [tuple(D.tokenize(a)) for a in self.aliases]
        return tuple(dict.fromkeys(p for p in out if p))

    @property
    def texts(self) -> tuple[str, ...]:
        """What a span's embedding is compared with."""
        out = [" ".join(p) for p in self.phrases]
        if self.description:
            out.append(self.description)
        return tuple(out)


@dataclass(frozen=True)
class Grounding:
    """One span of the utterance (words ``start:end`` of its tokenization) and where it
    grounds: ``proposition`` (None: nowhere), ``score`` (1.0 exact; the fuzzy ratio; the
    cosine similarity), ``method`` (``exact``, ``fuzzy``, ``embedding``), the best
    ``candidates`` with their scores, and the ``placeholder`` it became."""

    span: str
    start: int
    end: int
    proposition: str | None
    score: float
    method: str
    candidates: tuple[tuple[str, float], ...] = ()
    placeholder: str = ""

    def to_dict(self) -> dict[str, Any]:
        return {"span": self.span, "start": self.start, "end": self.end,
                "proposition": self.proposition, "score": round(self.score, 4),
                "method": self.method, "placeholder": self.placeholder,
                "candidates": [[p, round(s, 4)] for p, s in self.candidates]}


@dataclass(frozen=True)
class Translation:
    """An utterance translated: ``formula`` over the propositions (None when a span grounds
    nowhere), ``lifted`` over placeholders ``p1..``, ``groundings`` (span → proposition with
    scores), ``alternatives`` (the next best formulas with their log-probabilities),
    ``score`` (log-probability of the lifted formula), ``ungrounded`` spans."""

    utterance: str
    formula: Formula | None
    lifted: Formula
    groundings: tuple[Grounding, ...]
    alternatives: tuple[tuple[Formula, float], ...] = ()
    score: float = 0.0
    ungrounded: tuple[Grounding, ...] = field(default=())

    def to_dict(self) -> dict[str, Any]:
        return {"utterance": self.utterance,
                "formula": None if self.formula is None else str(self.formula),
                "lifted": str(self.lifted), "score": round(self.score, 4),
                "groundings": [g.to_dict() for g in self.groundings],
                "alternatives": [[str(f), round(s, 4)] for f, s in self.alternatives],
                "ungrounded": [g.span for g in self.ungrounded]}


def propositions_of(spec: Any) -> tuple[Proposition, ...]:
    """Propositions of a Workspace (regions with aliases and descriptions, and the props they
    carry) or of a list of names."""
    from ltlkit._names import check_ap_name
    from ltlkit.workspace import Workspace

    if isinstance(spec, Workspace):
        out = {r.name: Proposition(r.name, r.aliases, r.description) for r in spec.regions}
        for ap in spec.aps:
            out.setdefault(ap, Proposition(ap))
        return tuple(out.values())
    if isinstance(spec, str) or not isinstance(spec, Sequence):
        raise ConfigError("propositions must be a list of names or a Workspace, got "
                          f"{type(spec).__name__}")
    props = []
    for i, p in enumerate(spec):
        if isinstance(p, Proposition):
            props.append(p)
            continue
        if not isinstance(p, str):
            raise ConfigError(f"propositions[{i}]: must be a name (str), got {p!r:.60}")
        why = check_ap_name(p)
        if why:
            raise ConfigError(f"propositions[{i}]: {why}")
        props.append(Proposition(p))
    if not props:
        raise ConfigError("propositions: give at least one name")
    if len({p.name for p in props}) != len(props):
        raise ConfigError("propositions: a name is given twice")
    return tuple(props)


def _plural_forms(words: tuple[str, ...]) -> set[tuple[str, ...]]:
    last = words[-1]
    return {(*words[:-1], last + "s"), (*words[:-1], last + "es")}


class Translator:
    """A trained translator (a run folder) applied to utterances over given propositions."""

    def __init__(self, run: str | Path, *, beam_size: int = 4, embedder: Any = None,
                 rerank: bool = True, confidence: float | None = None) -> None:
        self.run = Path(run)
        self.models: TranslatorModels
        self.models, self.config = load_run(self.run)
        if isinstance(beam_size, bool) or not isinstance(beam_size, int) or beam_size < 1:
            raise ConfigError(f"beam_size must be a positive int, got {beam_size!r}")
        self.beam_size = beam_size
        self.rerank = bool(rerank)
        if confidence is None:
            confidence = RANKER_CONFIDENCE
        if isinstance(confidence, bool) or not isinstance(confidence, (int, float)) or not (
                0.0 <= confidence <= 1.0):
            raise ConfigError(f"confidence must be a number in [0, 1], got {confidence!r}")
        self.confidence = float(confidence)
        self._embedder = embedder
        self._constraints: dict[int, Any] = {}
        self._inventory: dict[int, list[tuple[Formula, list[int]]]] | None = None

    # -- 1. recognition ------------------------------------------------------------------
    def _matches(self, words: list[str], props: Sequence[Proposition]
                 ) -> list[tuple[int, int, str, float, str]]:
        phrases: dict[tuple[str, ...], str] = {}
        for p in props:
            for ph in p.phrases:
                phrases.setdefault(ph, p.name)
                for pl in _plural_forms(ph):
                    phrases.setdefault(pl, p.name)
        longest = max((len(k) for k in phrases), default=0)
        covered = [False] * len(words)
        out = []
        for n in range(min(longest, len(words)), 0, -1):  # exact, longest first
            for i in range(len(words) - n + 1):
                if any(covered[i:i + n]):
                    continue
                name = phrases.get(tuple(words[i:i + n]))
                if name is not None:
                    out.append((i, i + n, name, 1.0, "exact"))
                    covered[i:i + n] = [True] * n
        command = set(self.models.tag_vocab.words)
        texts = [(" ".join(k), v) for k, v in phrases.items()]
        for n in range(min(longest, len(words)), 0, -1):  # fuzzy
            for i in range(len(words) - n + 1):
                if any(covered[i:i + n]) or all(w in command or w in _SKIP
                                                for w in words[i:i + n]):
                    continue
                gram = " ".join(words[i:i + n])
                if len(gram) < 4:
                    continue
                best, score = None, 0.0
                for text, name in texts:
                    if abs(len(text) - len(gram)) > 3:
                        continue
                    r = difflib.SequenceMatcher(None, gram, text).ratio()
                    if r > score:
                        best, score = name, r
                if best is not None and score >= FUZZY:
                    out.append((i, i + n, best, score, "fuzzy"))
                    covered[i:i + n] = [True] * n
        return out

    def _tagged(self, batch: list[list[str]]) -> list[list[tuple[int, int]]]:
        """Spans (start, end) the tagger marks in each word list."""
        if not batch or not any(batch):
            return [[] for _ in batch]
        m = self.models
        with torch.no_grad():
            ids, grams, offsets = tagger_inputs(batch, m.tag_vocab)
            tags = m.tagger(ids, grams, offsets).argmax(-1).numpy()
        out = []
        for words, row in zip(batch, tags, strict=True):
            spans, start = [], None
            for j in range(len(words) + 1):
                t = TAGS[row[j]] if j < len(words) else "O"
                if start is not None and t != "I":
                    spans.append((start, j))
                    start = None
                if t == "B" or (t == "I" and start is None):
                    start = j
            clean = []
            for s, e in spans:
                while s < e and words[s] in _SKIP:
                    s += 1
                while e > s and words[e - 1] in _SKIP:
                    e -= 1
                if e > s:
                    clean.append((s, e))
            out.append(clean)
        return out

    # -- 2. grounding --------------------------------------------------------------------
    @property
    def embedder(self) -> Any:
        if self._embedder is None:
            from ltlkit.neural.data.embeddings import Embedder

            self._embedder = Embedder(clean=False, progress=False)
        return self._embedder

    def _embed_ground(self, spans: list[str], props: Sequence[Proposition]
                      ) -> list[tuple[str | None, float, tuple[tuple[str, float], ...]]]:
        if not spans:
            return []
        owners, texts = [], []
        for p in props:
            for t in p.texts:
                owners.append(p.name)
                texts.append(t)
        emb = self.embedder
        sims = emb.encode(spans) @ emb.encode(texts).T  # (S, N) cosine
        out = []
        for row in sims:
            best: dict[str, float] = {}
            for name, s in zip(owners, row, strict=True):
                best[name] = max(best.get(name, -1.0), float(s))
            ranked = sorted(best.items(), key=lambda kv: -kv[1])[:3]
            top, score = ranked[0]
            out.append((top if score >= MIN_SIMILARITY else None, score, tuple(ranked)))
        return out

    def ground(self, utterances: Sequence[str], props: Sequence[Proposition]
               ) -> list[tuple[list[str], list[Grounding]]]:
        """Words and groundings (in utterance order) of each utterance."""
        words_all = [D.tokenize(u)[:MAX_WORDS] for u in utterances]
        matched = [self._matches(w, props) for w in words_all]
        rest = []
        for w, ms in zip(words_all, matched, strict=True):
            covered: set[int] = set()
            for s, e, *_ in ms:
                covered.update(range(s, e))
            rest.append((w, covered))
        tagged = self._tagged([w for w, _ in rest])
        spans, where = [], []
        for b, ((w, covered), tg) in enumerate(zip(rest, tagged, strict=True)):
            for s, e in tg:
                if not covered.intersection(range(s, e)):
                    spans.append(" ".join(w[s:e]))
                    where.append((b, s, e))
        grounded = self._embed_ground(spans, props)
        out = []
        for b, w in enumerate(words_all):
            gs = [Grounding(" ".join(w[s:e]), s, e, name, score, method, ((name, score),))
                  for s, e, name, score, method in matched[b]]
            for (bb, s, e), (name, score, cands) in zip(where, grounded, strict=True):
                if bb == b:
                    gs.append(Grounding(" ".join(w[s:e]), s, e, name, score, "embedding",
                                        cands))
            out.append((w, sorted(gs, key=lambda g: g.start)))
        return out

    # -- 3. lifted translation -----------------------------------------------------------
    def constraint(self, n: int) -> Any:
        """The grammar constraint over the first ``n`` placeholders (cached)."""
        if n not in self._constraints:
            from ltlkit.grammar import GrammarConstraint

            self._constraints[n] = GrammarConstraint(
                self.models.tokenizer, self.models.cfg.max_tgt, aps=D.PLACEHOLDERS[:n])
        return self._constraints[n]

    def inventory(self, n: int) -> list[tuple[Formula, list[int]]]:
        """The run's training formulas over exactly ``p1..pn`` with their token ids."""
        if self._inventory is None:
            tok = self.models.tokenizer
            inv: dict[int, list[tuple[Formula, list[int]]]] = {}
            for f in self.models.parsed:
                try:
                    ids = tok.encode(f)
                except LtlkitError as exc:
                    raise CheckpointError(f"{self.run}/meta.json: formula {f}: {exc}") from None
                k = len(f.aps)
                if set(f.aps) == set(D.PLACEHOLDERS[:k]) and len(ids) <= self.models.cfg.max_tgt:
                    inv.setdefault(k, []).append((f, ids))
            self._inventory = inv
        return self._inventory.get(n, [])

    def translate_lifted(self, lifted: Sequence[Sequence[str]], n_props: Sequence[int]
                         ) -> list[list[tuple[Formula, float]]]:
        """Ranked lifted formulas (over ``p1..pn``) with log-probabilities for each lifted
        word list (placeholders ``P1..``).

        With ``rerank`` (the default) and a run that has a formula ranker, the ranker reads
        each utterance (through the frozen MiniLM) and scores the run's training formulas over
        the same n placeholders (a structured ranker: each training skeleton of n slots in
        each of the n! slot orders); where its best one has probability at least ``confidence``
        that ranking is the answer (log-probabilities under the ranker). The other rows, and
        every row of a run without a ranker, go to the seq2seq: grammar-constrained beams
        plus (with ``rerank``) the training formulas over n placeholders, all scored by its
        teacher-forced log-probability, those that use all n placeholders first; a formula
        no training pair had can win there."""
        out: list[list[tuple[Formula, float]]] = [[] for _ in lifted]
        pending = list(range(len(lifted)))
        if self.rerank and self.models.ranker is not None and lifted:
            pending = self._rank(lifted, n_props, out)
        by_n: dict[int, list[int]] = {}
        for i in pending:
            by_n.setdefault(int(n_props[i]), []).append(i)
        m = self.models
        tok = m.tokenizer
        for n, rows in sorted(by_n.items()):
            constraint = self.constraint(n)
            srcs = [m.src_vocab.ids(list(lifted[i]))[: m.cfg.max_src] or [1] for i in rows]
            S = max(len(s) for s in srcs)
            src = torch.zeros((len(rows), S), dtype=torch.long)
            for j, s in enumerate(srcs):
                src[j, : len(s)] = torch.tensor(s)
            ids, scores = constrained_beams(m.seq2seq, src, constraint,
                                            beam_size=self.beam_size)
            wanted = set(D.PLACEHOLDERS[:n])
            cands: list[dict[str, tuple[Formula, float, bool]]] = []
            for j in range(len(rows)):
                seen: dict[str, tuple[Formula, float, bool]] = {}
                for k in range(ids.shape[1]):
                    if not np.isfinite(scores[j, k]):
                        continue
                    f = tok.decode(ids[j, k])
                    key = str(f)
                    if key not in seen:
                        seen[key] = (f, float(scores[j, k]), set(f.aps) == wanted)
                cands.append(seen)
            if self.rerank:
                self._rescore(src, cands, self.inventory(n))
            for j, i in enumerate(rows):
                ranked = sorted(cands[j].values(), key=lambda t: (not t[2], -t[1]))
                out[i] = [(f, s) for f, s, _ in ranked]
        return out

    def _rank(self, lifted: Sequence[Sequence[str]], n_props: Sequence[int],
              out: list[list[tuple[Formula, float]]]) -> list[int]:
        """Fill ``out`` for the rows the ranker is confident on; the other rows' indices."""
        m = self.models
        states = self.embedder.token_states([ranker_text(w) for w in lifted])
        ranked = m.rank(states, lifted, n_props, self.embedder.model.tokenizer.tokenize,
                        keep=max(self.beam_size, 4))
        pending = []
        for i, row in enumerate(ranked):
            if not row or np.exp(row[0][1]) < self.confidence:
                pending.append(i)  # no formula over these placeholders, or not confident
                continue
            out[i] = [(_parsed(f), s) for f, s in row]
        return pending

    def _rescore(self, src: torch.Tensor, cands: list[dict[str, tuple[Formula, float, bool]]],
                 inventory: list[tuple[Formula, list[int]]]) -> None:
        """Add the inventory (formulas over all n placeholders) to each row's candidates and
        score them all alike by the seq2seq's teacher-forced log-probability."""
        tok = self.models.tokenizer
        known = {str(f): (f, ids) for f, ids in inventory}
        rows: list[int] = []
        targets: list[list[int]] = []
        keys: list[tuple[str, Formula, bool]] = []
        for j, seen in enumerate(cands):
            for key, (f, _, covers) in seen.items():
                rows.append(j)
                keys.append((key, f, covers))
                targets.append(known[key][1] if key in known else tok.encode(f))
            for key, (f, ids) in known.items():
                if key not in seen:
                    rows.append(j)
                    keys.append((key, f, True))
                    targets.append(ids)
        scores = sequence_logprobs(self.models.seq2seq, src, rows, targets)
        for j, (key, f, covers), score in zip(rows, keys, scores, strict=True):
            cands[j][key] = (f, float(score), covers)

    # -- all steps -----------------------------------------------------------------------
    def translate(self, utterances: Sequence[str], propositions: Any
                  ) -> list[Translation]:
        """Translations of ``utterances`` over ``propositions`` (a Workspace, names, or
        :class:`Proposition` objects). Raises GroundingError when an utterance names no
        place or object, or more than the placeholders allow."""
        props = propositions_of(propositions)
        grounded = self.ground(utterances, props)
        lifted_rows, n_props, plans = [], [], []
        for u, (words, gs) in zip(utterances, grounded, strict=True):
            if not gs:
                raise GroundingError(f"{u!r}: no place or object of the propositions "
                                     f"({', '.join(p.name for p in props[:8])}"
                                     f"{', ...' if len(props) > 8 else ''}) is named here",
                                     spans=())
            slot_of: dict[str, str] = {}
            final = []
            for g in gs:
                key = g.proposition if g.proposition is not None else f"?{g.start}"
                if key not in slot_of:
                    slot_of[key] = D.SLOTS[len(slot_of)] if len(slot_of) < len(D.SLOTS) else ""
                final.append(Grounding(g.span, g.start, g.end, g.proposition, g.score,
                                       g.method, g.candidates, slot_of[key].lower()))
            if len(slot_of) > len(D.SLOTS):
                raise GroundingError(f"{u!r}: names {len(slot_of)} places or objects; the "
                                     f"translator handles at most {len(D.SLOTS)}",
                                     spans=tuple(g.span for g in final))
            lifted, j = [], 0
            for g in final:
                lifted.extend(words[j:g.start])
                lifted.append(g.placeholder.upper())
                j = g.end
            lifted.extend(words[j:])
            lifted_rows.append(lifted)
            n_props.append(len(slot_of))
            plans.append((u, final))
        ranked = self.translate_lifted(lifted_rows, n_props)
        out = []
        for (u, gs), beams in zip(plans, ranked, strict=True):
            mapping = {g.placeholder: g.proposition for g in gs}
            ungrounded = tuple(g for g in gs if g.proposition is None)
            grounded_beams = [] if ungrounded else [(_substitute(f, mapping), s)
                                                    for f, s in beams]
            best_lifted, best_score = beams[0]
            formula = grounded_beams[0][0] if grounded_beams else None
            alts: list[tuple[Formula, float]] = []
            seen = {str(formula)}
            for f, s in (grounded_beams[1:] if grounded_beams else beams[1:]):
                if str(f) not in seen:
                    seen.add(str(f))
                    alts.append((f, s))
            out.append(Translation(u, formula, best_lifted, tuple(gs), tuple(alts),
                                   best_score, ungrounded))
        return out


@functools.lru_cache(maxsize=4096)
def _parsed(text: str) -> Formula:
    """A lifted formula text the structured ranker built, parsed (memoized)."""
    return parse(text)


def _substitute(lifted: Formula, mapping: dict[str, str | None]) -> Formula:
    """Propositions for placeholders, then Spot's simplification."""
    from ltlkit._spot import formulas
    from ltlkit.grammar.printer import quote_ap

    text = _PLACEHOLDER.sub(lambda m: quote_ap(str(mapping[f"p{m.group(1)}"])), str(lifted))
    f = parse(text)
    return Formula.from_spot(formulas.simplify(f.to_spot()))
