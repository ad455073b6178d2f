"""The 28 NatSGLD kitchen tasks: label, intent, LTL template, description and paraphrases.

The tasks are the category-9 scene segments of NatSGLD (``../shared/natsgld/README.md``), in the
order of the robot's storyline (``kitchen_storyline.csv``). Each carries an intent
``(action, object)``, an LTL template over the kitchen workspace's region names only
(``Workspace.kitchen()``), a natural description (what the zero-shot intent classifier compares
utterances with) and instruction paraphrases written for this library in the style of the real
speech (fillers, the robot's name, repetitions, references such as "now chop it"). No real
NatSGLD utterance is copied here: the real speech is the held-out test of the classifier.

Spatial reading of the templates: the robot's end effector visits the named regions in order
(``F(a & F b)`` = reach ``a``, later ``b``) and keeps out of regions that the task must not
touch (``G !stove``). The pot sits beside the right burner (``knob_right``), the pan beside the
left one (``knob_left``), as in the NatSGLD scene.
"""
from __future__ import annotations

import functools
import re
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

from ltlkit.errors import DataError

if TYPE_CHECKING:  # pragma: no cover
    from ltlkit.formula import Formula

__all__ = [
    "ACTIONS",
    "KITCHEN_APS",
    "OBJECTS",
    "TASKS",
    "TASK_LABELS",
    "Task",
    "normalize_label",
    "task",
    "task_index",
]

# The kitchen region names fixed in the plan; templates may use these only.
KITCHEN_APS = ("apple", "basil", "bowl", "burner_left", "burner_right", "carrot", "celery",
               "counter", "cutting_board", "knife", "knob_left", "knob_right", "lid", "oil",
               "onion", "pan", "pepper", "pot", "potato", "salt", "shelf", "sink", "spoon",
               "stove", "tomato")

_WORD = re.compile(r"[a-z_]+")
_OPERATORS = {"F", "G", "X", "U", "R", "W", "M", "true", "false"}


@dataclass(frozen=True)
class Task:
    """One NatSGLD scene task.

    ``paraphrases`` are training phrasings, ``heldout`` phrasings are kept out of training data
    and out of the classifier's centroids (they measure generalisation), ``referential`` ones
    refer back to the previous step ("now chop it") and only make sense inside a session.
    """

    label: str  # NatSGLD category-9 label, e.g. "PickUpOnion"
    index: int  # position in the storyline, 0..27
    action: str  # intent verb, e.g. "pick"
    object: str  # intent object, e.g. "onion"
    template: str  # LTL over KITCHEN_APS, Spot syntax
    description: str  # natural description for zero-shot matching
    paraphrases: tuple[str, ...]
    heldout: tuple[str, ...]
    referential: tuple[str, ...] = field(default=())

    def __post_init__(self) -> None:
        if not re.fullmatch(r"[A-Z][A-Za-z]+", self.label):
            raise DataError(f"task label {self.label!r} must be CamelCase letters")
        if not self.paraphrases or not self.heldout:
            raise DataError(f"task {self.label}: needs paraphrases and held-out paraphrases")
        overlap = set(self.paraphrases) & set(self.heldout)
        if overlap:
            raise DataError(f"task {self.label}: phrasings both train and held-out: {overlap}")
        unknown = {w for w in _WORD.findall(self.template)
                   if w not in _OPERATORS and w not in KITCHEN_APS}
        if unknown:
            raise DataError(f"task {self.label}: template uses non-kitchen names {sorted(unknown)}")

    @property
    def intent(self) -> tuple[str, str]:
        """``(action, object)``."""
        return (self.action, self.object)

    @property
    def goal(self) -> str:
        """The region the task ends in: the last one its template reaches (``F(a & F b)``
        → ``b``)."""
        return re.findall(r"F\s*\(?\s*([a-z_]+)", self.template)[-1]

    @property
    def formula(self) -> Formula:
        """The template parsed by :func:`ltlkit.parse` (cached per template)."""
        return _parse(self.template)

    def phrasings(self, split: str = "train") -> tuple[str, ...]:
        """Phrasings of ``split``: "train", "heldout", "referential" or "all"."""
        groups = {"train": self.paraphrases, "heldout": self.heldout,
                  "referential": self.referential,
                  "all": self.paraphrases + self.heldout + self.referential}
        if split not in groups:
            raise DataError(f"unknown phrasing split {split!r}; expected one of {sorted(groups)}")
        return groups[split]


@functools.cache
def _parse(text: str) -> Formula:
    from ltlkit.formula import parse

    return parse(text)


def _cut(label: str, index: int, obj: str, noun: str, plural: str, extra: tuple[str, ...],
         held: tuple[str, ...]) -> Task:
    """A cutting task: fetch the item, take the knife, cut on the board, never near the stove."""
    return Task(
        label, index, "cut", obj, f"F({obj} & F(knife & F cutting_board)) & G !stove",
        f"cut the {noun} with the knife on the cutting board",
        (f"chop the {noun}", f"cut the {noun}", f"cut up the {noun} on the cutting board",
         f"slice the {noun}", f"take the knife and chop the {noun}",
         f"we're going to cut the {noun} now", f"could you chop up the {plural}",
         f"grab the knife and cut the {noun} into pieces", *extra),
        held, ("now chop it", "and cut it up", "cut that one", "ok now slice it"))


TASKS: tuple[Task, ...] = (
    Task("BasicMovements", 0, "move", "counter", "F(sink & F cutting_board) & G !stove",
         "move around: walk forward, back, left, right and turn in place",
         ("walk forward", "move backwards a little", "go to the left", "step to the right",
          "spin to the left", "rotate right", "move forward please", "take a step back",
          "turn in place to your left", "go forward a bit and then back"),
         ("shuffle over to your left", "back up a few steps", "scoot right a bit",
          "take two steps forward", "turn around to face me", "slide a little to the right",
          "walk back to where you started"),
         ("now the other way", "and again")),
    _cut("CuttingApple", 1, "apple", "apple", "apples",
         ("pick up the knife, we are cutting an apple",),
         ("let's cut the apple in half", "dice that apple for me", "use the knife on the apple",
          "cut that apple into wedges", "i need that apple chopped", "take the knife to the apple",
          "chop up the green apple")),
    Task("PotTurnOnGas", 2, "turn_on", "knob_right", "F(pot & F knob_right) & G !knob_left",
         "turn on the burner under the pot of water",
         ("turn on the stove under the pot", "switch on the right burner",
          "turn the gas on for the water", "light the burner under the pot",
          "turn the right knob on", "heat up the water in the pot",
          "put the fire on under the water", "start the burner for the pot",
          "can you turn on the heat under the pot", "turn up the heat on the water"),
         ("fire up the stove beneath the pot", "get the water boiling on the stove",
          "twist the right knob to start the gas",
          "start heating the water", "light the gas under the water pot",
          "crank the right burner on", "turn the heat on for the pot of water"),
         ("now turn that on", "turn it on")),
    Task("LidOnWater", 3, "place", "lid", "F(lid & F pot) & G !pan",
         "put the lid on the pot of water",
         ("put the lid on the pot", "cover the water with the lid", "place the lid on the water",
          "grab the lid and put it on the pot", "cover the pot", "put the cover on the water",
          "pick up the lid", "lid on the pot please", "close the pot with the lid"),
         ("pop the lid onto the pot", "set the cover over the boiling water",
          "get that lid on the water",
          "cover up the water so it boils faster", "put the lid over the water pot",
          "lid the pot of water", "place the cover on the pot of water"),
         ("now put it on the pot", "and put it on top")),
    Task("PickUpOnion", 4, "pick", "onion", "F(onion & F cutting_board) & G !stove",
         "pick up the onion and bring it to the cutting board",
         ("pick up the onion", "grab the onion", "get the red onion",
          "bring the onion to the cutting board", "take an onion from the shelf",
          "fetch the onion", "grab a red onion and put it on the board",
          "can you get me the onion", "we need the onion on the cutting board"),
         ("go get me one of the onions", "hand me that purple onion",
          "put an onion over on the chopping board",
          "bring me an onion", "grab one onion off the shelf",
          "fetch an onion and set it on the board", "i need an onion on the board"),
         ("put it on the cutting board", "and bring it over to the board")),
    Task("PickUpCarrot", 5, "pick", "carrot", "F(carrot & F cutting_board) & G !stove",
         "pick up the carrot and bring it to the cutting board",
         ("pick up the carrot", "grab the carrot", "get the orange carrot",
          "bring the carrot to the cutting board", "take a carrot from the shelf",
          "fetch a carrot", "grab the carrot and put it on the board",
          "can you get me the carrot", "we need a carrot on the cutting board"),
         ("go get me one of the carrots", "hand me that long orange one",
          "put a carrot over on the chopping board",
          "bring me a carrot", "grab one carrot off the shelf",
          "fetch the carrot and set it on the board", "i need a carrot over here on the board"),
         ("put it on the board too", "and set it down on the board")),
    _cut("CuttingOnion", 6, "onion", "onion", "onions", ("dice the red onion",),
         ("mince the onion", "get the knife and slice that onion", "onion, cut it up",
          "chop that onion into little pieces", "slice the red onion thin",
          "take the knife and dice up the onion", "slice up an onion on the board")),
    _cut("CuttingTomato", 7, "tomato", "tomato", "tomatoes", ("dice the tomato",),
         ("halve the tomato with the knife", "cube the tomato for me",
          "the red tomato, slice it",
          "chop up that tomato", "slice that tomato into pieces",
          "get the knife and dice a tomato", "cut a tomato in half")),
    Task("PanTurnOnGas", 8, "turn_on", "knob_left", "F(pan & F knob_left) & G !knob_right",
         "turn on the burner under the frying pan",
         ("turn on the stove under the pan", "switch on the left burner",
          "turn the gas on for the frying pan", "light the burner under the saucepan",
          "turn the left knob on", "heat up the pan", "put the fire on under the pan",
          "start the burner for the pan", "can you turn on the heat under the pan"),
         ("fire up the stove under the skillet", "get the frying pan hot",
          "twist the left knob to start the gas",
          "start heating the frying pan", "crank the left burner on",
          "turn the heat on under the frying pan", "light up the burner for the pan"),
         ("turn that one on", "now turn it on")),
    Task("OiltoPan", 9, "pour", "oil", "F(oil & F pan) & G !pot",
         "pour some oil into the frying pan",
         ("pour oil into the pan", "add some oil to the pan", "put oil in the saucepan",
          "grab the oil and pour it in the pan", "drizzle oil into the frying pan",
          "pick up the oil bottle", "oil the pan", "we need some oil in the pan"),
         ("splash a bit of cooking oil in the skillet", "coat the pan with oil",
          "get the olive oil into the pan",
          "put a little oil in the frying pan", "pour the cooking oil into the pan",
          "grease the pan with some oil", "add a splash of oil to the skillet"),
         ("pour some of it in", "and put some in the pan")),
    Task("PourToPan", 10, "pour", "cutting_board", "F(cutting_board & F pan) & G !pot",
         "move the chopped vegetables from the cutting board into the pan",
         ("put the vegetables in the pan", "pour the onions and tomatoes into the pan",
          "dump the veggies into the frying pan", "move the chopped vegetables to the pan",
          "take the cutting board and pour it into the pan", "add the vegetables to the pan",
          "scrape the board into the pan", "we're going to saute the vegetables"),
         ("tip the chopped stuff into the skillet", "slide the onion and tomato into the pan",
          "transfer what's on the board to the frying pan",
          "put the chopped onion and tomato in the frying pan",
          "move everything on the board into the pan", "pour the cut veggies into the frying pan",
          "empty the cutting board into the pan"),
         ("now dump them in the pan", "put them in there")),
    Task("AddSalt", 11, "sprinkle", "salt", "F(salt & F pan) & G !pot",
         "sprinkle salt on the vegetables in the pan",
         ("add some salt", "salt the vegetables", "sprinkle salt into the pan",
          "pick up the salt and shake some on", "put salt on the veggies",
          "grab the salt shaker", "season the pan with salt", "a little salt please"),
         ("give the vegetables a pinch of salt", "shake the salt over the pan",
          "salt everything in the skillet",
          "put a pinch of salt in the pan", "salt the veggies in the frying pan",
          "sprinkle a little salt on the vegetables", "shake in some salt"),
         ("shake some of it on", "now put some on the vegetables")),
    Task("TwistPepper", 12, "grind", "pepper", "F(pepper & F pan) & G !pot",
         "grind black pepper onto the vegetables in the pan",
         ("add some pepper", "grind pepper onto the vegetables", "pepper the vegetables",
          "twist the pepper grinder over the pan", "pick up the pepper",
          "put pepper in the pan", "grab the pepper mill", "some black pepper please"),
         ("crack some pepper over the veggies", "season it with the pepper grinder",
          "give the pan a few twists of pepper",
          "grind a little pepper into the pan", "add black pepper to the veggies",
          "put some pepper on the vegetables", "twist some pepper on top"),
         ("grind some of it on", "and twist it a few times")),
    Task("StirringPan", 13, "stir", "pan", "F(spoon & F pan) & G !pot",
         "stir the vegetables in the frying pan with the spoon",
         ("stir the pan", "stir the vegetables with the spoon", "mix the veggies in the pan",
          "grab the spoon and stir the pan", "stir the onions", "pick up the spoon",
          "mix up the frying pan", "give the pan a stir"),
         ("toss the vegetables around in the skillet", "move the veggies around in the pan",
          "use the spoon on the saute",
          "stir the veggies in the frying pan", "take the spoon and mix the pan",
          "give the frying pan a good stir", "stir up the onions and tomatoes"),
         ("now stir them", "mix it around")),
    _cut("CuttingPotato", 14, "potato", "potato", "potatoes", ("pick up the potato and cut it",),
         ("cube the potato", "potato next, chop it", "slice up a potato for the soup",
          "chop a potato into chunks", "slice a potato on the board",
          "take the knife and cut up a potato", "dice up the potatoes")),
    _cut("CuttingCarrot", 15, "carrot", "carrot", "carrots", ("pick up a carrot and chop it",),
         ("dice the carrot", "carrot next, slice it", "chop up a carrot into rounds",
          "slice a carrot into coins", "cut up the carrots", "use the knife on a carrot",
          "chop the orange carrot")),
    _cut("CuttingCelery", 16, "celery", "celery", "celery", ("chop the green celery",),
         ("dice the celery stalk", "slice that green stick", "celery next, cut it up",
          "chop up some celery", "slice some celery into pieces", "use the knife on the celery",
          "cut a celery stick")),
    Task("LidOffPour", 17, "remove", "lid", "F(pot & F lid) & G !pan",
         "take the lid off the pot of boiling water",
         ("take the lid off the pot", "remove the lid from the water", "uncover the pot",
          "lift the lid off the boiling water", "take the cover off the pot",
          "open the pot", "lid off please", "pick up the lid from the pot"),
         ("get the lid off that boiling water", "pull the cover off the pot",
          "uncover the water",
          "lift the cover off the boiling pot", "take the lid off the water",
          "remove the cover from the boiling water", "open up the pot of water"),
         ("take it off", "now lift it off")),
    Task("PourFromBoardToPot", 18, "pour", "cutting_board", "F(cutting_board & F pot) & G !pan",
         "put the chopped vegetables from the cutting board into the pot of water",
         ("put the vegetables into the pot", "pour the board into the boiling water",
          "add the potatoes carrots and celery to the pot",
          "take the cutting board and dump it in the pot", "move the chopped veggies to the water",
          "scrape the vegetables into the pot", "put everything on the board in the water"),
         ("tip the chopped vegetables into the soup pot",
          "slide the board's veggies into the water",
          "transfer the cut vegetables to the boiling pot",
          "put the cut potatoes and carrots in the water",
          "pour the chopped vegetables into the boiling pot",
          "dump the board into the pot of water",
          "add the celery and carrots to the boiling water"),
         ("now put them in the water", "dump them in there")),
    Task("PanTurnOffGas", 19, "turn_off", "knob_left", "F(knob_left & F pan) & G !knob_right",
         "turn off the burner under the frying pan",
         ("turn off the stove under the pan", "switch off the left burner",
          "turn the gas off for the pan", "turn off the heat under the frying pan",
          "turn the left knob off", "shut off the burner with the pan", "kill the heat on the pan"),
         ("cut the gas to the skillet", "stop heating the frying pan",
          "twist the left knob back off",
          "turn the frying pan burner off", "shut off the left burner",
          "stop the heat under the pan", "switch off the gas for the frying pan"),
         ("turn that one off", "now turn it off")),
    Task("ShallowPour", 20, "pour", "pan", "F(pan & F pot) & G !cutting_board",
         "pour the vegetables from the frying pan into the pot",
         ("pour the pan into the pot", "put the sauteed vegetables in the pot",
          "dump the frying pan into the soup", "pick up the pan and pour it into the water",
          "move the veggies from the pan to the pot", "add the pan vegetables to the pot",
          "empty the pan into the pot"),
         ("tip the skillet into the soup pot", "transfer the sauteed stuff into the water",
          "scrape the frying pan into the pot",
          "transfer the pan's vegetables into the soup pot",
          "add the cooked vegetables from the pan to the pot", "tip the pan into the pot",
          "dump the sauteed veggies into the pot"),
         ("now pour it in", "and dump them in the water")),
    Task("BasilToPot", 21, "sprinkle", "basil", "F(basil & F pot) & G !pan",
         "sprinkle basil and spices into the soup pot",
         ("add the basil to the pot", "put the spices in the soup", "sprinkle basil into the water",
          "pick up the spices", "season the soup with basil", "add some herbs to the pot",
          "grab the basil and put it in the pot"),
         ("throw some herbs into the soup", "shake the seasoning into the pot",
          "toss the basil leaves in the water",
          "put some basil in the soup", "sprinkle the herbs into the pot",
          "add the spices to the soup pot", "season the pot with some herbs"),
         ("put some of that in", "and sprinkle it in")),
    Task("StirringPot", 22, "stir", "pot", "F(spoon & F pot) & G !pan",
         "stir the soup in the pot with the spoon",
         ("stir the pot", "stir the soup", "mix the soup with the spoon",
          "grab the spoon and stir the pot", "pick up the spoon and mix the soup",
          "give the soup a stir", "stir the vegetables in the water"),
         ("swirl the spoon around the soup pot", "mix up everything in the pot",
          "stir the broth a bit",
          "stir up the soup with a spoon", "give the pot a good stir", "mix the soup around",
          "use a spoon to mix the soup pot"),
         ("now stir it", "mix it up")),
    Task("LidOnSoup", 23, "place", "lid", "F(lid & F pot) & G !stove",
         "put the lid back on the soup pot",
         ("put the lid on the soup", "cover the soup with the lid", "put the lid back on the pot",
          "close the soup pot", "cover the pot of soup", "place the lid on the soup",
          "pick up the lid and cover the soup"),
         ("pop the cover back on the soup", "let the soup simmer with the lid on",
          "get the lid over the soup",
          "put the cover back on the soup", "close up the soup pot with the lid",
          "cover the soup back up", "set the lid on the soup pot"),
         ("put it back on", "cover it")),
    Task("PotTurnOffGas", 24, "turn_off", "knob_right", "F(knob_right & F pot) & G !knob_left",
         "turn off the burner under the soup pot",
         ("turn off the stove under the pot", "switch off the right burner",
          "turn the gas off for the soup", "turn off the heat under the pot",
          "turn the right knob off", "shut off the burner with the soup",
          "stop the fire under the pot"),
         ("cut the gas to the soup pot", "stop the soup from boiling",
          "twist the right knob back off",
          "turn the soup burner off", "shut off the right burner", "stop the heat under the soup",
          "switch off the gas for the soup pot"),
         ("turn that off", "and turn it off now")),
    Task("LidOffServe", 25, "remove", "lid", "F(pot & F lid) & G !stove",
         "take the lid off the soup pot to serve",
         ("take the lid off the soup", "remove the lid from the soup pot", "uncover the soup",
          "lift the lid off the soup", "open the soup pot", "take the cover off the soup"),
         ("pull the lid off the finished soup", "get the cover off so we can serve",
          "uncover the soup pot now",
          "remove the cover so we can eat", "open the soup so we can eat",
          "lift the lid, the soup is ready", "remove the soup pot lid"),
         ("take it off again", "lift it off")),
    Task("PourFromPotToBowl", 26, "serve", "bowl", "F(pot & F bowl) & G !pan",
         "serve the soup from the pot into the bowl with the ladle",
         ("serve the soup into the bowl", "pour some soup in the bowl",
          "use the ladle to fill the bowl", "put soup in the bowl", "pick up the bowl",
          "grab the ladle and serve the soup", "fill the bowl with soup"),
         ("dish the soup out into a bowl", "scoop some soup into the bowl",
          "ladle out a bowl of soup",
          "ladle the soup into the bowl", "fill a bowl with some soup", "serve up a bowl of soup",
          "pour the soup from the pot into a bowl"),
         ("now put some in the bowl", "pour it in")),
    Task("CleanUp", 27, "clean", "sink", "F(pot & F sink) & G !stove",
         "clean up: put the pot, the pan and the dishes into the sink",
         ("put the pot in the sink", "clean up the kitchen", "put the dishes in the sink",
          "move the pan to the sink", "put everything in the sink", "clear the stove",
          "wash up the pots"),
         ("take the dirty pots over to the sink", "tidy up and put the pans in the sink",
          "drop the dishes off at the sink",
          "carry the dirty dishes to the sink", "clean up, everything goes in the sink",
          "move the pots and pans to the sink", "take the pan over to the sink"),
         ("put it in the sink too", "and that one as well")),
)

TASK_LABELS: tuple[str, ...] = tuple(t.label for t in TASKS)
ACTIONS: tuple[str, ...] = tuple(sorted({t.action for t in TASKS}))
OBJECTS: tuple[str, ...] = tuple(sorted({t.object for t in TASKS}))
_BY_KEY = {t.label.lower(): t for t in TASKS}


def normalize_label(label: str) -> str:
    """The canonical task label for a NatSGLD spelling.

    Accepts spaces (``"Pot Turn OnGas"``), any case and the storyline's ``...Animation``
    suffix; raises :class:`DataError` for anything else.
    """
    key = re.sub(r"\s+", "", str(label)).lower()
    if key.endswith("animation") and key[: -len("animation")] in _BY_KEY:
        key = key[: -len("animation")]
    if key not in _BY_KEY:
        raise DataError(f"unknown NatSGLD task label {label!r}; expected one of {TASK_LABELS}")
    return _BY_KEY[key].label


def task(label: str) -> Task:
    """The :class:`Task` for a label (any NatSGLD spelling, see :func:`normalize_label`)."""
    return _BY_KEY[normalize_label(label).lower()]


def task_index(label: str) -> int:
    """Storyline position (0..27) of a label."""
    return task(label).index
