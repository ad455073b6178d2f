"""What the robot knows in a NatSGLD session: its animations and status, mapped to tasks.

NatSGLD's event files record the animation clips the robot actually played (category 1, e.g.
``PotStoveOn``; ``...Animation`` in p49) and its status (category 5: ``Training Completed``
once, after the warm-up). The robot's scripted storyline (``kitchen_storyline.csv``) lists,
under each of the 28 scene tasks, the clips that task plays; :data:`STORYLINE` embeds that table
(the project runs without ``../shared``; a test checks it against the CSV). A clip belongs to
the task(s) whose block lists it; ``Nod`` or ``TurnToBackStove`` belong to several.

:func:`robot_actions` maps the robot events of one file to :class:`RobotAction` (candidate
tasks, and whether the clip is the *last* of the task's block, i.e. the robot has finished
the task). :func:`robot_progress` reads the actions **completed by** a time (``end_ms <= t``;
nothing after is looked at) and returns how far along the storyline the robot has got: the
storyline index of the furthest task it has worked on and whether it finished it. An
ambiguous clip (several candidate tasks) is resolved to the earliest candidate at or one after
the current progress (a robot goes through the storyline in order); a clip that resolves to no
candidate there (``Nod`` far from any task that nods) or to an earlier task than the progress
(a repeat) leaves the progress unchanged. Mapping and rules: ``docs/robot_events.md``.
"""
from __future__ import annotations

import re
from collections.abc import Iterable
from dataclasses import dataclass

from ltlkit.errors import DataError
from ltlkit.neural.data.tasks import TASK_LABELS, task

__all__ = ["STATUS", "STORYLINE", "RobotAction", "RobotProgress", "animation_key",
           "robot_actions", "robot_progress"]

# (task label, the animation clips its storyline block plays, in order), from
# kitchen_storyline.csv with the "Animation" suffix/infix removed.
STORYLINE: tuple[tuple[str, tuple[str, ...]], ...] = (
    ("BasicMovements", ("Welcome", "MoveForward", "MoveBackward", "MoveLeft", "MoveRight",
                        "RotateBaxterRight", "RotateBaxterLeft", "MoveRight", "MoveForward",
                        "MoveLeft", "RotateBaxterLeft", "RotateBaxterRight", "MoveBackward")),
    ("CuttingApple", ("Nod", "CuttingApplePart1", "CuttingApplePart2", "CuttingApplePart3")),
    ("PotTurnOnGas", ("Nod", "TurnToBackStove", "PotStoveOn", "TurnToFrontStove")),
    ("LidOnWater", ("Nod", "TurnToBackBasil", "PutLidOn")),
    ("PickUpOnion", ("Nod", "TurnToBackFetch", "PickUpOnion", "TurnToFrontFetch", "DropOnion")),
    ("PickUpCarrot", ("TurnToBackFetch", "PickUpCarrot", "TurnToFrontFetch")),
    ("CuttingOnion", ("CuttingOnion",)),
    ("CuttingTomato", ("Nod", "CuttingTomato")),
    ("PanTurnOnGas", ("TurnToBackStove", "PanStoveOn")),
    ("OiltoPan", ("TurnToBackAddSalt", "OiltoPan")),
    ("PourToPan", ("PourToPan", "TurnFromBoardToPan", "PourToPan2")),
    ("AddSalt", ("TurnToBackAddSalt", "AddSalt")),
    ("TwistPepper", ("TurnToBackAddSalt", "TwistPepper")),
    ("StirringPan", ("TurnToBackStirring", "StirringPan")),
    ("CuttingPotato", ("Nod", "CuttingPotato")),
    ("CuttingCarrot", ("CuttingCarrot",)),
    ("CuttingCelery", ("CuttingCelery",)),
    ("LidOffPour", ("TurnToBackBasil", "PutLidOff")),
    ("PourFromBoardToPot", ("PourFromBoardToPot", "TurnFromBoardToPot", "PourFromBoardToPot2")),
    ("PanTurnOffGas", ("TurnToBackStove", "PanStoveOff")),
    ("ShallowPour", ("TurnToPour", "ShallowPour")),
    ("BasilToPot", ("TurnToBackBasil", "BasiltoPot")),
    ("StirringPot", ("Nod", "TurnToBackStirring", "Stirring")),
    ("LidOnSoup", ("TurnToBackBasil", "PutLidOn", "TurnToFrontBasil")),
    ("PotTurnOffGas", ("TurnToBackStove", "PotStoveOff")),
    ("LidOffServe", ("TurnToBackBasil", "PutLidOff")),
    ("PourFromPotToBowl", ("TurnToBowl", "PourFromPotToBowl", "MoveToPot", "PourUsingLadle",
                           "DropLadle", "TurnToFrontServe", "DropBowl")),
    ("CleanUp", ("Nod", "TurnToBackClean", "PickUpPotPan", "TurnToFrontClean", "PotsToSink",
                 "MoveBackAfterCleanUp")),
)

# Category-5 status labels: the task the robot has then finished.
STATUS: dict[str, str] = {"training completed": "CuttingApple"}

# Spellings of the event files that the storyline writes otherwise (p40 plays the apple cut as
# one clip "CuttingApple", p49 and the storyline as three parts).
_ALIASES = {"cuttingapple": "cuttingapplepart3"}


def animation_key(name: str) -> str:
    """The comparison key of a clip name: lower case, "Animation" and spaces removed
    (``CuttingAnimationOnion`` and ``CuttingOnion`` are one clip)."""
    key = re.sub(r"animation|\s+", "", str(name).lower())
    return _ALIASES.get(key, key)


def _table() -> dict[str, tuple[tuple[int, bool], ...]]:
    """clip key -> ((storyline index, is the task's last clip), ...) over the blocks listing it."""
    out: dict[str, list[tuple[int, bool]]] = {}
    for label, clips in STORYLINE:
        index = task(label).index
        keys = [animation_key(c) for c in clips]
        for i, key in enumerate(keys):
            # the last clip finishes the task, unless the block already played it earlier
            final = i == len(keys) - 1 and key not in keys[:-1]
            entry = out.setdefault(key, [])
            if all(j != index for j, _ in entry):
                entry.append((index, final))
    return {k: tuple(v) for k, v in out.items()}


_CLIPS = _table()


@dataclass(frozen=True)
class RobotAction:
    """One robot event (animation clip or status) and the tasks it may belong to."""

    uid: str
    name: str  # as in the event file
    category: int  # 1 animation, 5 status
    start_ms: float
    end_ms: float
    candidates: tuple[tuple[int, bool], ...]  # (storyline index, finishes the task), by index

    @property
    def tasks(self) -> tuple[str, ...]:
        """Candidate task labels."""
        return tuple(TASK_LABELS[i] for i, _ in self.candidates)


@dataclass(frozen=True)
class RobotProgress:
    """How far along the storyline the robot has got by a time."""

    index: int  # storyline index of the furthest task worked on
    finished: bool  # its last clip (or a status saying so) has ended
    actions: int  # completed actions read

    @property
    def task(self) -> str:
        """The label of the furthest task worked on."""
        return TASK_LABELS[self.index]


def robot_actions(events: Iterable[tuple[str, float, float, int, str]], *, where: str = "events"
                  ) -> tuple[list[RobotAction], list[str]]:
    """Map robot events ``(uid, start_ms, end_ms, category, label)`` (``Events.robot``) to
    :class:`RobotAction`, by start time; also the names that map to no task (reported, e.g.
    by the benchmark, never silently dropped: the caller decides)."""
    out: list[RobotAction] = []
    unknown: list[str] = []
    for uid, start, end, category, label in events:
        if category == 5:
            status = STATUS.get(re.sub(r"\s+", " ", label.strip().lower()))
            cands: tuple[tuple[int, bool], ...] = ((task(status).index, True),) if status else ()
        elif category == 1:
            cands = _CLIPS.get(animation_key(label), ())
        else:
            raise DataError(f"{where}: event {uid}: category {category} is not a robot event "
                            f"(1 animation or 5 status)")
        if not cands:
            unknown.append(label)
            continue
        out.append(RobotAction(uid, label, category, float(start), float(end), cands))
    out.sort(key=lambda a: (a.start_ms, a.end_ms, a.uid))
    return out, unknown


def robot_progress(actions: Iterable[RobotAction], before_ms: float) -> RobotProgress | None:
    """The robot's progress from the actions **completed** by ``before_ms`` (``end_ms <=
    before_ms``; later or unfinished actions are not read), or ``None`` when none is."""
    done = sorted((a for a in actions if a.end_ms <= before_ms),
                  key=lambda a: (a.end_ms, a.start_ms, a.uid))
    index, finished, used = -1, False, 0
    for action in done:
        used += 1
        if len(action.candidates) == 1:  # one task: a jump ahead is believed
            found: tuple[int, bool] | None = action.candidates[0]
        else:  # several: the earliest at or just after the current progress
            found = next((c for c in action.candidates if index <= c[0] <= index + 1), None)
        if found is None or found[0] < index:
            continue  # a repeat of an earlier task, or a clip of no nearby task
        if found[0] > index:
            index, finished = found[0], found[1]
        else:
            finished = finished or found[1]
    return RobotProgress(index, finished, used) if index >= 0 else None
