"""Lifted instruction→LTL pairs for :func:`ltlkit.translate`: Lang2LTL, kitchen templates,
augmentation, names and splits.

A *lifted* pair is an utterance whose referring expressions are placeholders ``P1 P2 ...``
(numbered by first appearance) and a formula over ``p1 p2 ...`` (:data:`PLACEHOLDERS`):
``"go to the P1 , then P2"`` → ``F(p1 & F p2)``. Two sources:

- the Lang2LTL "symbolic" set (1,156 pairs, 15 pattern types; MIT licence, Liu et al. 2023),
  embedded byte for byte as ``lang2ltl_symbolic.csv.gz`` beside this module (licence in
  ``LANG2LTL_LICENSE``), so nothing here needs ``../shared``;
- kitchen templates written here (:func:`template_pairs`): visits, sequences, avoidance and
  "until", alone and combined in either clause order, each phrase list split into training
  phrasings and held-out ones (``split="heldout"``) that training never sees.

:func:`augment` adds articles before placeholders and disfluencies; :func:`ground` puts names
(one to four words) in for the placeholders and returns the word-level tags a referring-
expression tagger learns from. :data:`TRAIN_NAMES` and :data:`UNSEEN_NAMES` share no word.
"""
from __future__ import annotations

import csv
import gzip
import hashlib
import io
import re
from collections.abc import Sequence
from dataclasses import dataclass
from importlib import resources

import numpy as np

from ltlkit.errors import DataError

__all__ = [
    "LANG2LTL_SHA256",
    "MAX_PLACEHOLDERS",
    "PLACEHOLDERS",
    "TRAIN_NAMES",
    "UNSEEN_NAMES",
    "LiftedPair",
    "augment",
    "ground",
    "lang2ltl_pairs",
    "pattern_split",
    "template_pairs",
    "tokenize",
    "utterance_split",
]

MAX_PLACEHOLDERS = 5  # Lang2LTL uses at most five distinct propositions
PLACEHOLDERS = tuple(f"p{i}" for i in range(1, MAX_PLACEHOLDERS + 1))
SLOTS = tuple(f"P{i}" for i in range(1, MAX_PLACEHOLDERS + 1))  # placeholder words
#: SHA-256 of the embedded CSV (= ../shared/nl2ltl/lang2ltl_symbolic/symbolic_batch12_noperm.csv)
LANG2LTL_SHA256 = "a765904144634ae38b1855d34bd70c1a8f44b4fd2960d31be437c80ea3ee61a1"
_LETTERS = ("a", "b", "c", "d", "h")  # Lang2LTL's proposition letters
_WORD = re.compile(r"[a-z0-9]+(?:'[a-z]+)?|,")


def tokenize(text: str) -> list[str]:
    """Lower-case words and commas: ``"Go to the Sink, then..."`` → ``go to the sink , then``.
    Placeholder words ``P1..P5`` keep their case."""
    out = []
    for raw in text.split():
        if raw in SLOTS:
            out.append(raw)
            continue
        out.extend(_WORD.findall(raw.lower()))
    return out


@dataclass(frozen=True)
class LiftedPair:
    """One lifted utterance (words, placeholders ``P1..``) and its formula text over
    ``p1..``; ``group`` is the pattern type (Lang2LTL) or the template name; ``source`` is
    ``lang2ltl`` or ``kitchen``."""

    words: tuple[str, ...]
    formula: str
    group: str
    source: str
    n_props: int

    @property
    def text(self) -> str:
        return " ".join(self.words)


def _rename(formula_prefix: str, utterance: str) -> tuple[tuple[str, ...], str, int]:
    """Lang2LTL letters → placeholders by first appearance in the utterance."""
    from ltlkit.formula import parse
    from ltlkit.neural.data.nl2ltl import prefix_to_infix

    words = utterance.split()
    order: list[str] = []
    for w in words:
        if w in _LETTERS and w not in order:
            order.append(w)
    for letter in _LETTERS:  # a letter of the formula the utterance never says (4 rows)
        if letter in formula_prefix.split() and letter not in order:
            order.append(letter)
    index = {letter: i for i, letter in enumerate(order)}
    lifted = tuple(SLOTS[index[w]] if w in index else w for w in words)
    prefix = " ".join(PLACEHOLDERS[index[t]] if t in index else t
                      for t in formula_prefix.split())
    return lifted, str(parse(prefix_to_infix(prefix))), len(order)


def lang2ltl_pairs() -> list[LiftedPair]:
    """The 1,156 embedded Lang2LTL pairs, lifted onto placeholders (file order)."""
    raw = resources.files("ltlkit.neural.translation").joinpath(
        "lang2ltl_symbolic.csv.gz").read_bytes()
    data = gzip.decompress(raw)
    if hashlib.sha256(data).hexdigest() != LANG2LTL_SHA256:
        raise DataError("lang2ltl_symbolic.csv.gz: content differs from the embedded copy's "
                        "recorded SHA-256 (damaged install?)")
    pairs = []
    for n, row in enumerate(csv.DictReader(io.StringIO(data.decode("utf-8"))), start=1):
        try:
            words, formula, k = _rename(row["ltl_formula"].strip(), row["utterance"].strip())
        except (KeyError, DataError) as exc:
            raise DataError(f"lang2ltl_symbolic.csv: row {n}: {exc}") from None
        pairs.append(LiftedPair(words, formula, row["pattern_type"].strip(), "lang2ltl", k))
    return pairs


# -- kitchen templates -----------------------------------------------------------------------
# Each phrase list: the first three quarters train, the rest are held out.
_VISIT = ("go to {}", "visit {}", "reach {}", "head to {}", "move to {}", "get to {}",
          "walk over to {}", "go over to {}", "navigate to {}", "make your way to {}",
          "stop by {}", "go by {}", "drive to {}", "travel to {}", "proceed to {}",
          "come to {}")
_THEN = ("then {}", "and then {}", "after that {}", "then go to {}", "and after that {}",
         "next {}", "then visit {}", "and then go to {}", "afterwards {}", "and next {}",
         "followed by {}", "later {}")
_AVOID = ("never touch {}", "avoid {}", "stay away from {}", "do not go near {}",
          "don't touch {}", "keep away from {}", "never go to {}", "never enter {}",
          "do not touch {}", "stay clear of {}", "always avoid {}", "keep out of {}",
          "steer clear of {}", "make sure you never visit {}", "don't ever go near {}",
          "never approach {}")
_AND = (" and ", " , ", " , and ", " but ", " ; ", " . ", " while you ", " , but ")
_UNTIL = ("do not go to {} until you reach {}", "avoid {} until you get to {}",
          "stay away from {} until you visit {}", "don't enter {} before you reach {}",
          "keep out of {} until {}", "never touch {} until you have been to {}",
          "don't go near {} before visiting {}", "avoid {} till you reach {}")


def _half(phrases: Sequence[str], split: str) -> tuple[str, ...]:
    cut = (3 * len(phrases) + 3) // 4
    return tuple(phrases[:cut] if split == "train" else phrases[cut:])


def template_pairs(split: str = "train", *, n: int = 1200, seed: int = 0) -> list[LiftedPair]:
    """``n`` lifted kitchen-style pairs from the templates (``split`` ``"train"`` or
    ``"heldout"``: disjoint phrase lists), with formulas over ``p1..``."""
    if split not in ("train", "heldout"):
        raise DataError(f"template split must be 'train' or 'heldout', got {split!r}")
    rng = np.random.default_rng(seed)
    visit, then, avoid = _half(_VISIT, split), _half(_THEN, split), _half(_AVOID, split)
    join, until = _half(_AND, split), _half(_UNTIL, split)

    def pick(options: Sequence[str]) -> str:
        return options[int(rng.integers(len(options)))]

    out = []
    kinds = ("visit", "sequence2", "sequence3", "avoid", "avoid2", "visit_avoid",
             "sequence2_avoid", "sequence3_avoid", "visit2_avoid", "sequence2_avoid2",
             "until", "until_avoid")
    for _ in range(n):
        kind = kinds[int(rng.integers(len(kinds)))]
        goal_clause, goal, used = "", "", 0
        if kind.startswith("visit") or kind.startswith("sequence"):
            k = 1 if kind.startswith("visit") else int(kind[8])
            if kind.startswith("visit2"):
                goal_clause = pick(visit).format("{0}") + pick((" and {1}", " and also {1}",
                                                                 " , {1}"))
                goal = "F {0} & F {1}"
                used = 2
            else:
                goal_clause = pick(visit).format("{0}")
                for j in range(1, k):
                    goal_clause += pick((" , ", " ")) + pick(then).format(f"{{{j}}}")
                goal = f"{{{k - 1}}}"
                for j in range(k - 2, -1, -1):
                    goal = f"({{{j}}} & F {goal})"
                goal = "F " + goal if k > 1 else "F {0}"
                used = k
        elif kind.startswith("until"):
            goal_clause, goal, used = pick(until).format("{0}", "{1}"), "(!{0} U {1})", 2
        clauses, parts = ([goal_clause], [goal]) if goal_clause else ([], [])
        n_avoid = 2 if kind.endswith("avoid2") or kind == "avoid2" else (
            1 if kind.endswith("avoid") else 0)
        if n_avoid:
            a = [f"{{{used + j}}}" for j in range(n_avoid)]
            clause = pick(avoid).format(a[0] if n_avoid == 1 else f"{a[0]} and {a[1]}")
            clauses.append(clause)
            parts.extend(f"G !{x}" for x in a)
            used += n_avoid
        order = list(range(len(clauses)))
        if len(clauses) == 2 and rng.random() < 0.4:  # reordered clauses
            order = [1, 0]
        text = pick(join).join(clauses[i] for i in order)
        formula = " & ".join(f"({p})" for p in parts)
        out.append(_number(text, formula, kind, used))
    return out


def _number(text: str, formula: str, group: str, used: int) -> LiftedPair:
    """Slots ``{i}`` → ``P1..`` by first appearance in ``text``; the formula to match."""
    from ltlkit.formula import parse

    seen = [int(m) for m in re.findall(r"\{(\d)\}", text)]
    order = list(dict.fromkeys(seen))
    index = {slot: i for i, slot in enumerate(order)}
    words = tokenize(re.sub(r"\{(\d)\}", lambda m: SLOTS[index[int(m.group(1))]], text))
    f = re.sub(r"\{(\d)\}", lambda m: PLACEHOLDERS[index[int(m.group(1))]], formula)
    return LiftedPair(tuple(words), str(parse(f)), group, "kitchen", used)


# -- augmentation and names ------------------------------------------------------------------
_ARTICLES = ("the", "the", "the", "a", "an", "that", "this")
_FILLERS = ("uh", "um", "please", "ok", "so", "now", "alright", "hey robot", "okay so", "well",
            "robot")
_TAILS = ("please", "thanks", "for me", "now", "ok")


def augment(pair: LiftedPair, rng: np.random.Generator, *, p_article: float = 0.5,
            p_filler: float = 0.3) -> tuple[str, ...]:
    """Words of ``pair`` with articles before some placeholders, fillers at the start, end or
    between words (a disfluency), and a repeated word now and then."""
    words: list[str] = []
    for w in pair.words:
        if w in SLOTS and rng.random() < p_article and (not words or words[-1] not in
                                                          ("the", "a", "an")):
            words.append(_ARTICLES[int(rng.integers(len(_ARTICLES)))])
        words.append(w)
    if rng.random() < p_filler:
        words[:0] = _FILLERS[int(rng.integers(len(_FILLERS)))].split()
    if rng.random() < p_filler / 2:
        words.extend(_TAILS[int(rng.integers(len(_TAILS)))].split())
    if rng.random() < p_filler / 2 and len(words) > 2:
        i = int(rng.integers(1, len(words)))
        words.insert(i, ("uh", "um", "er")[int(rng.integers(3))])
    if rng.random() < p_filler / 3 and words and words[0] not in SLOTS:
        words.insert(0, words[0])  # a repeated first word ("go go to ...")
    return tuple(words)


# Training names: words for places and objects, combined into one to four words.
_TRAIN_HEADS = ("room", "box", "table", "door", "desk", "chair", "shelf", "window", "kitchen",
                "office", "hallway", "garage", "garden", "fridge", "couch", "lamp", "bed",
                "closet", "bathroom", "bedroom", "lobby", "stairs", "elevator", "corner",
                "counter", "bin", "cabinet", "sofa", "printer", "plant", "mug", "cup",
                "bottle", "crate", "basket", "drawer", "rack", "pallet", "dock", "charger",
                "station", "shed", "fence", "gate", "porch", "yard", "tree", "bench", "tv",
                "laptop", "book", "bag", "ball", "toy", "block", "cone", "marker", "tower",
                "column", "pillar", "wall", "exit", "entrance", "hall", "lab", "workshop",
                "cafe", "store", "shop", "library", "school", "bank", "park", "pond")
_TRAIN_MODS = ("red", "blue", "green", "yellow", "big", "small", "left", "right", "front",
               "back", "north", "south", "east", "west", "first", "second", "third", "main",
               "old", "new", "wooden", "metal", "kitchen", "living", "dining", "guest",
               "storage", "loading", "charging", "upper", "lower", "large", "tall", "white",
               "black", "orange", "purple", "corner", "inner", "outer")
#: Names of an environment no training name shares a word with (the unseen-names test).
UNSEEN_NAMES = ("harbor bridge", "clock spire", "firehouse", "postal depot", "city council",
                "bakery", "museum", "cathedral", "aquarium", "stadium", "lighthouse",
                "train depot", "farmers market", "art gallery", "opera house", "pharmacy",
                "subway stop", "courthouse", "observatory", "botanical conservatory",
                "pizzeria", "bus terminal", "ferry pier", "hotel", "cinema", "police precinct",
                "town square", "university campus", "ice rink", "zoo", "planetarium",
                "concert venue", "marina", "waterfront promenade", "brewery", "chapel",
                "grocery mart", "bowling alley", "swimming pool", "gas pump", "car wash",
                "laundromat", "dentist", "barbershop", "fountain plaza", "monument",
                "skate ramp", "greenhouse", "vineyard", "windmill")


def _train_names() -> tuple[str, ...]:
    rng = np.random.default_rng(1234)
    names = set(_TRAIN_HEADS)
    while len(names) < 900:
        k = int(rng.integers(1, 4))  # modifiers: 1-3, so names of 2-4 words
        mods = [_TRAIN_MODS[int(rng.integers(len(_TRAIN_MODS)))] for _ in range(k)]
        names.add(" ".join([*mods, _TRAIN_HEADS[int(rng.integers(len(_TRAIN_HEADS)))]]))
    return tuple(sorted(names))


TRAIN_NAMES = _train_names()
assert not ({w for n in TRAIN_NAMES for w in n.split()}
            & {w for n in UNSEEN_NAMES for w in n.split()}), "name pools share a word"


def ground(words: Sequence[str], names: Sequence[str]) -> tuple[list[str], list[str]]:
    """Put ``names[i]`` in for ``P{i+1}``: the words and their BIO tags (``B`` first word of
    a name, ``I`` inside, ``O`` elsewhere)."""
    out, tags = [], []
    for w in words:
        if w in SLOTS:
            name = tokenize(names[SLOTS.index(w)])
            out.extend(name)
            tags.extend(["B"] + ["I"] * (len(name) - 1))
        else:
            out.append(w)
            tags.append("O")
    return out, tags


def _groups(items: Sequence[LiftedPair]) -> dict[str, list[int]]:
    by: dict[str, list[int]] = {}
    for i, p in enumerate(items):
        by.setdefault(p.text, []).append(i)
    return by


def utterance_split(pairs: Sequence[LiftedPair], *, seed: int = 0, val: float = 0.1,
                    test: float = 0.1) -> dict[str, list[int]]:
    """Indices of train/val/test, split by distinct lifted utterance (a repeated utterance
    stays in one split), stratified by pattern group."""
    rng = np.random.default_rng(seed)
    by_group: dict[str, list[str]] = {}
    texts = _groups(pairs)
    for text, idx in texts.items():
        by_group.setdefault(pairs[idx[0]].group, []).append(text)
    out: dict[str, list[int]] = {"train": [], "val": [], "test": []}
    for group in sorted(by_group):
        items = sorted(by_group[group])
        rng.shuffle(items)
        n_test, n_val = round(test * len(items)), round(val * len(items))
        for j, text in enumerate(items):
            part = "test" if j < n_test else "val" if j < n_test + n_val else "train"
            out[part].extend(texts[text])
    return {k: sorted(v) for k, v in out.items()}


def pattern_split(pairs: Sequence[LiftedPair], held: Sequence[str]) -> dict[str, list[int]]:
    """Indices: ``test`` = every pair of the pattern types ``held``; ``train`` the rest."""
    return {"train": [i for i, p in enumerate(pairs) if p.group not in held],
            "test": [i for i, p in enumerate(pairs) if p.group in held]}
