"""A catalogue of kitchen planning jobs: formulas the planner must solve from the hand.

One source for the planner's tests (``tests/test_planner.py``, every job) and its benchmark
(``benchmarks/plan.py``, the jobs marked ``benchmark``), so the two cannot drift apart. Each
job is planned in :meth:`ltlkit.workspace.Workspace.kitchen` from :data:`KITCHEN_START`.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

from ltlkit.errors import ConfigError

__all__ = ["KITCHEN_PLAN_JOBS", "KITCHEN_START", "PlanJob", "benchmark_jobs"]

#: where the robot's hand starts (normalized kitchen coordinates)
KITCHEN_START = (0.1, 0.1)


@dataclass(frozen=True)
class PlanJob:
    """One planning job: a formula over the kitchen's propositions and its semantics.

    ``benchmark``: timed by ``benchmarks/plan.py`` (its table reports these); ``note`` says
    what the job exercises.
    """

    formula: str
    semantics: Literal["finite", "lasso"]
    benchmark: bool = False
    note: str = ""

    def __post_init__(self) -> None:
        if self.semantics not in ("finite", "lasso"):
            raise ConfigError(f"semantics must be 'finite' or 'lasso' (the planner's), got "
                             f"{self.semantics!r}")


KITCHEN_PLAN_JOBS: tuple[PlanJob, ...] = (
    PlanJob("F onion & G !stove", "finite", True, "reach while avoiding"),
    PlanJob("F (onion & F (cutting_board & F pot)) & G !stove", "finite", True, "sequence"),
    PlanJob("F onion & F (cutting_board & X F pot) & G !stove", "finite", True, "weak next"),
    PlanJob("G F bowl", "lasso", True, "recurrence: end in the bowl"),
    PlanJob("!pot U onion", "finite", True, "until"),
    PlanJob("F sink & F bowl & G !stove", "finite", True, "two goals, any order"),
    PlanJob("F (knife & F cutting_board) & G !hot", "finite", True, "avoid a carried prop"),
    PlanJob("F (tomato & F pan) & G !burner_left", "finite", True, "avoid a nested region"),
    PlanJob("F lid & G !stove", "lasso", True, "reach and stay safe forever"),
    PlanJob("F G shelf", "lasso", False, "persistence"),
    PlanJob("G (knife -> F spoon) & F knife & G !stove", "finite", True, "response"),
    PlanJob("(!sink U bowl) & F sink", "finite", False, "until, then a visit"),
    PlanJob("F (salt & X X F pepper) & G !hot", "finite", False, "nested weak nexts"),
    PlanJob("F onion & F (cutting_board & X[!] F pot) & G !stove", "finite", False,
             "strong next"),
    PlanJob("F (pot & X[!] X[!] lid) & G !stove", "finite", False,
             "counted steps between regions"),
    PlanJob("G F pot & G !stove", "lasso", False, "recurrence with safety"),
    PlanJob("G F bowl", "finite", False, "recurrence read on a finite trace"),
    PlanJob("G F sink & G F stove & G !knife", "lasso", False, "patrol: a real cycle"),
    PlanJob("G F sink & G F cutting_board & G F shelf & G !stove", "lasso", False,
            "patrol of three places round the stove"),
)


def benchmark_jobs() -> tuple[PlanJob, ...]:
    """The jobs ``benchmarks/plan.py`` times, in catalogue order."""
    return tuple(t for t in KITCHEN_PLAN_JOBS if t.benchmark)
