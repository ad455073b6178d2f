"""A catalogue of kitchen planning tasks: formulas the planner must solve from the hand.

One source for the planner's tests (``tests/test_planner.py``, every task) and its benchmark
(``benchmarks/plan.py``, the tasks marked ``benchmark``), so the two cannot drift apart. Each
task is planned in :meth:`ltlkit.workspace.Workspace.kitchen` from :data:`KITCHEN_START`.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

from ltlkit.errors import ConfigError

__all__ = ["KITCHEN_PLAN_TASKS", "KITCHEN_START", "PlanTask", "benchmark_tasks"]

#: where the robot's hand starts (normalized kitchen coordinates)
KITCHEN_START = (0.1, 0.1)


@dataclass(frozen=True)
class PlanTask:
    """One planning task: a formula over the kitchen's propositions and its semantics.

    ``benchmark``: timed by ``benchmarks/plan.py`` (its table reports these); ``note`` says
    what the task exercises.
    """

    formula: str
    semantics: Literal["finite", "lasso"]
    benchmark: bool = False
    note: str = ""

    def __post_init__(self) -> None:
        if self.semantics not in ("finite", "lasso"):
            raise ConfigError(f"semantics must be 'finite' or 'lasso' (the planner's), got "
                             f"{self.semantics!r}")


KITCHEN_PLAN_TASKS: tuple[PlanTask, ...] = (
    PlanTask("F onion & G !stove", "finite", True, "reach while avoiding"),
    PlanTask("F (onion & F (cutting_board & F pot)) & G !stove", "finite", True, "sequence"),
    PlanTask("F onion & F (cutting_board & X F pot) & G !stove", "finite", True, "weak next"),
    PlanTask("G F bowl", "lasso", True, "recurrence: end in the bowl"),
    PlanTask("!pot U onion", "finite", True, "until"),
    PlanTask("F sink & F bowl & G !stove", "finite", True, "two goals, any order"),
    PlanTask("F (knife & F cutting_board) & G !hot", "finite", True, "avoid a carried prop"),
    PlanTask("F (tomato & F pan) & G !burner_left", "finite", True, "avoid a nested region"),
    PlanTask("F lid & G !stove", "lasso", True, "reach and stay safe forever"),
    PlanTask("F G shelf", "lasso", False, "persistence"),
    PlanTask("G (knife -> F spoon) & F knife & G !stove", "finite", True, "response"),
    PlanTask("(!sink U bowl) & F sink", "finite", False, "until, then a visit"),
    PlanTask("F (salt & X X F pepper) & G !hot", "finite", False, "nested weak nexts"),
    PlanTask("F onion & F (cutting_board & X[!] F pot) & G !stove", "finite", False,
             "strong next"),
    PlanTask("F (pot & X[!] X[!] lid) & G !stove", "finite", False,
             "counted steps between regions"),
    PlanTask("G F pot & G !stove", "lasso", False, "recurrence with safety"),
    PlanTask("G F bowl", "finite", False, "recurrence read on a finite trace"),
)


def benchmark_tasks() -> tuple[PlanTask, ...]:
    """The tasks ``benchmarks/plan.py`` times, in catalogue order."""
    return tuple(t for t in KITCHEN_PLAN_TASKS if t.benchmark)
