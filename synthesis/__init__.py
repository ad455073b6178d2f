"""ltlkit.synthesis: product-automaton planning, OSQP/CasADi smoothers and verify-and-repair."""
from .planner import Plan, plan  # noqa: F401  (planner: H5)
from .repair import Projection, project  # noqa: F401  (verify-and-repair: H4)
from .smoother import Smoother, SmoothResult  # noqa: F401  (smoothers: H4)
