"""The outcomes of checking: :class:`Verdict` (one trace) and :class:`BatchVerdict` (a batch),
as :class:`ltlkit.monitor.Monitor` returns them (and :mod:`ltlkit.monitor` re-exports)."""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Literal, get_args

import numpy as np

from ltlkit._monitor_run import INCONCLUSIVE, SATISFIED, VIOLATED
from ltlkit._types import Semantics
from ltlkit.errors import ConfigError

__all__ = ["NAMES", "BatchVerdict", "Verdict", "VerdictName"]

VerdictName = Literal["satisfied", "violated", "inconclusive"]
NAMES: dict[int, VerdictName] = {SATISFIED: "satisfied", INCONCLUSIVE: "inconclusive",
                                  VIOLATED: "violated"}


@dataclass(frozen=True)
class Verdict:
    """The outcome of checking one trace.

    ``step`` is the 0-based deciding step, ``valuation`` the propositions true there, ``reason``
    one line of explanation (naming regions and the position when a workspace was used).
    ``loop`` is the trace's loop (None: none); ``lap`` the lap of the cycle ``step`` is in when
    it is past the first (0: in the prefix, the first lap, or no loop; 1: the second lap, ...).
    """

    verdict: VerdictName
    semantics: Semantics
    step: int
    valuation: frozenset[str]
    reason: str
    formula: str = ""
    length: int = 0
    loop: int | None = None
    lap: int = 0

    def __post_init__(self) -> None:
        if self.verdict not in get_args(VerdictName):
            raise ConfigError(f"verdict must be one of {get_args(VerdictName)}, "
                              f"got {self.verdict!r}")
        if self.semantics not in get_args(Semantics):
            raise ConfigError(f"semantics must be one of {get_args(Semantics)}, "
                              f"got {self.semantics!r}")
        if self.step < 0:
            raise ConfigError(f"step must be >= 0, got {self.step}")
        object.__setattr__(self, "valuation", frozenset(self.valuation))

    @property
    def ok(self) -> bool:
        """True iff the trace satisfies the formula."""
        return self.verdict == "satisfied"

    def to_dict(self) -> dict[str, Any]:
        """A JSON-ready dict."""
        return {"verdict": self.verdict, "ok": self.ok, "semantics": self.semantics,
                "step": self.step, "valuation": sorted(self.valuation), "reason": self.reason,
                "formula": self.formula, "length": self.length, "loop": self.loop,
                "lap": self.lap}

    @property
    def in_cycle(self) -> bool:
        """Whether ``step`` is in the cycle of a loop (False without a loop)."""
        return self.loop is not None and self.step >= self.loop


@dataclass(frozen=True, eq=False)
class BatchVerdict:
    """Verdicts of a batch: ``codes`` int8 (B,) with SATISFIED=1, INCONCLUSIVE=0, VIOLATED=-1
    and deciding ``steps`` int (B,)."""

    codes: np.ndarray    # (B,) int8
    steps: np.ndarray    # (B,) int64
    semantics: Semantics
    lengths: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))  # (B,)
    #: (B,) bool: the verdict was already certain at ``steps`` (a dead or accepting-forever
    #: state), rather than decided by where the trace ends
    decided: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=bool))
    #: (B,) int64: each trace's loop (-1: none); empty when no trace has a loop
    loops: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    #: (B,) int64: the lap of the cycle ``steps`` is in, past the first (0: prefix or first lap)
    laps: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))

    @property
    def satisfied(self) -> np.ndarray:
        """(B,) bool."""
        return self.codes == SATISFIED

    @property
    def violated(self) -> np.ndarray:
        """(B,) bool."""
        return self.codes == VIOLATED

    @property
    def inconclusive(self) -> np.ndarray:
        """(B,) bool."""
        return self.codes == INCONCLUSIVE

    def __len__(self) -> int:
        return int(self.codes.shape[0])
