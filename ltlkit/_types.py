"""Type aliases shared across layers, each defined once (imports nothing of ltlkit).

- :data:`Semantics`: how a finite trajectory is read when it is checked (monitor, certificate,
  generation, CLI): ``finite`` (LTLf), ``lasso`` (the last point repeats forever) or ``rv``
  (3-valued runtime verification).
- :data:`Logic`: which logic two formulas are compared in (``Formula.equivalent`` /
  ``implies``): ``infinite`` (LTL over infinite words) or ``finite`` (LTLf).
- :data:`Acceptance`: the Büchi acceptance the lasso planner asks Spot for: ``transition``
  (marks on edges, usually fewer states) or ``state`` (accepting states).
"""
from __future__ import annotations

from typing import Literal, get_args

__all__ = ["ACCEPTANCES", "LOGICS", "SEMANTICS", "Acceptance", "Logic", "Semantics"]

Semantics = Literal["finite", "lasso", "rv"]
SEMANTICS: tuple[str, ...] = get_args(Semantics)

Logic = Literal["infinite", "finite"]
LOGICS: tuple[str, ...] = get_args(Logic)

Acceptance = Literal["transition", "state"]
ACCEPTANCES: tuple[str, ...] = get_args(Acceptance)
