"""ltlkit.synthesis: product-automaton planning, OSQP/CasADi smoothers and verify-and-repair.

Names load on first use (``_EXPORTS``, :mod:`ltlkit._lazy`): ``ltlkit smooth`` on one
trajectory never imports the planner, the grammar or the repair loop.
"""
from __future__ import annotations

from typing import TYPE_CHECKING

from ltlkit._lazy import lazy_exports

# public name -> module of ltlkit.synthesis that defines it
_EXPORTS = {
    "Plan": "planner", "plan": "planner",                  # planner: H5
    "Projection": "repair", "project": "repair",           # verify-and-repair: H4
    "Smoother": "smoother", "SmoothResult": "smoother",    # smoothers: H4
}

__all__ = ["Plan", "Projection", "SmoothResult", "Smoother", "plan", "project"]

__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS, __all__, prefix=__name__ + ".")

if TYPE_CHECKING:  # pragma: no cover
    from .planner import Plan, plan
    from .repair import Projection, project
    from .smoother import Smoother, SmoothResult
