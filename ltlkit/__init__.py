"""ltlkit: verified, neuro-symbolic trajectory generation.

Formal methods decide, neural models propose: an LTL grammar (Lark) that parses formulas and
constrains decoding, Spot automata and monitors that check trajectories, a product-automaton
planner and spec-preserving smoothers, and neural generators whose every output comes back
with a certificate.

Public names are loaded on first use, so ``import ltlkit`` stays light (never torch or casadi).
"""
from __future__ import annotations

from typing import TYPE_CHECKING

from ltlkit._lazy import lazy_exports

__version__ = "0.1.0"

# public name -> module that defines it
_EXPORTS = {
    "Formula": "ltlkit.formula",
    "parse": "ltlkit.formula",
    "Region": "ltlkit.workspace",
    "Workspace": "ltlkit.workspace",
    "Trajectory": "ltlkit.trajectory",
    "Trace": "ltlkit.trajectory",
    "Monitor": "ltlkit.monitor",
    "Verdict": "ltlkit.monitor",
    "check": "ltlkit.monitor",
    "check_many": "ltlkit.batch",
    "Certificate": "ltlkit.certificate",
    "generate": "ltlkit.generation",
    "generate_many": "ltlkit._generate_batch",
    "Generation": "ltlkit.generation",
    "translate": "ltlkit.translation",
    "Translation": "ltlkit.neural.translation.pipeline",
    "GroundingError": "ltlkit.errors",
    "LtlkitError": "ltlkit.errors",
    "FormulaSyntaxError": "ltlkit.errors",
    "FormulaError": "ltlkit.errors",
    "TranslationError": "ltlkit.errors",
    "WorkspaceError": "ltlkit.errors",
    "TrajectoryError": "ltlkit.errors",
    "TraceError": "ltlkit.errors",
    "BagError": "ltlkit.errors",
    "InfeasibleError": "ltlkit.errors",
    "InternalError": "ltlkit.errors",
    "DataError": "ltlkit.errors",
    "ConfigError": "ltlkit.errors",
    "CheckpointError": "ltlkit.errors",
    "MissingDependencyError": "ltlkit.errors",
    "LtlWarning": "ltlkit.grammar.lexer",
}

__all__ = [
    "BagError",
    "Certificate", "CheckpointError", "ConfigError", "DataError", "Formula", "FormulaError",
    "FormulaSyntaxError", "Generation", "InfeasibleError", "InternalError", "LtlWarning",
    "LtlkitError", "MissingDependencyError", "Monitor", "Region", "Trace", "TraceError",
    "Trajectory", "TrajectoryError", "TranslationError", "Verdict", "Workspace",
    "WorkspaceError", "__version__", "check", "check_many", "generate", "generate_many", "parse",
]
__all__ += ["GroundingError", "Translation", "translate"]


__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS, __all__)


if TYPE_CHECKING:  # pragma: no cover
    from ltlkit._generate_batch import generate_many
    from ltlkit.batch import check_many
    from ltlkit.certificate import Certificate
    from ltlkit.errors import (
        BagError,
        CheckpointError,
        ConfigError,
        DataError,
        FormulaError,
        FormulaSyntaxError,
        GroundingError,
        InfeasibleError,
        InternalError,
        LtlkitError,
        MissingDependencyError,
        TraceError,
        TrajectoryError,
        TranslationError,
        WorkspaceError,
    )
    from ltlkit.formula import Formula, parse
    from ltlkit.generation import Generation, generate
    from ltlkit.grammar.lexer import LtlWarning
    from ltlkit.monitor import Monitor, Verdict, check
    from ltlkit.neural.translation.pipeline import Translation
    from ltlkit.trajectory import Trace, Trajectory
    from ltlkit.translation import translate
    from ltlkit.workspace import Region, Workspace
