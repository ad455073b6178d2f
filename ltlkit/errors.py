"""The one exception hierarchy of ltlkit.

Every error ltlkit raises on purpose is an :class:`LtlkitError`; each class also subclasses the
matching builtin (a syntax error is a ``ValueError``, a missing extra an ``ImportError``) so
callers can catch either. The CLI catches ``LtlkitError`` only, prints ``ltlkit: error: ...``
and exits with status 2.
"""
from __future__ import annotations

from collections.abc import Sequence

__all__ = [
    "BagError",
    "CheckpointError",
    "ConfigError",
    "DataError",
    "FormulaError",
    "FormulaSyntaxError",
    "GroundingError",
    "InfeasibleError",
    "InternalError",
    "LtlkitError",
    "MissingDependencyError",
    "TraceError",
    "TrajectoryError",
    "TranslationError",
    "WorkspaceError",
]


class LtlkitError(Exception):
    """Base class of every error ltlkit raises on purpose."""


class FormulaSyntaxError(LtlkitError, ValueError):
    """An LTL formula that does not parse.

    Carries the offending ``text``, the 1-based ``line`` and ``column``, the tokens that were
    ``expected`` there (in words), and :meth:`get_context`, which draws a caret under the error.
    """

    def __init__(self, message: str, text: str = "", line: int = 1, column: int = 1,
                 expected: Sequence[str] = ()) -> None:
        self.text = text
        self.line = line
        self.column = column
        self.expected = tuple(expected)
        self.reason = message
        super().__init__(self._render(message))

    def get_context(self, span: int = 40) -> str:
        """The offending line (clipped to ``span`` characters around the error) with a caret."""
        lines = self.text.splitlines() or [""]
        src = lines[min(self.line, len(lines)) - 1]
        col = max(self.column - 1, 0)
        start = max(col - span, 0)
        return src[start:col + span] + "\n" + " " * (col - start) + "^"

    def _render(self, message: str) -> str:
        where = f"line {self.line}, column {self.column}"
        text = f"{message} at {where}"
        if self.expected:
            text += "; expected " + ", ".join(self.expected)
        if self.text:
            text += "\n" + self.get_context()
        return text


class FormulaError(LtlkitError, ValueError):
    """A formula that parses but cannot be used as asked (unknown proposition, wrong kind...)."""


class TranslationError(LtlkitError, RuntimeError):
    """Spot could not translate a formula within the time or size limit."""


class WorkspaceError(LtlkitError, ValueError):
    """An invalid workspace description (names the file and field where there is one)."""


class TrajectoryError(LtlkitError, ValueError):
    """Invalid trajectory data (names the file and row where there is one)."""


class BagError(TrajectoryError):
    """A ROS bag that cannot be read as a trajectory: unreadable, no such ``topic`` (the
    message lists the bag's topics, also in :attr:`topics`), or no such ``field``."""

    def __init__(self, message: str, topics: Sequence[str] = ()) -> None:
        super().__init__(message)
        self.topics = tuple(topics)


class TraceError(LtlkitError, ValueError):
    """An invalid trace of valuations (names the file, step or proposition)."""


class InfeasibleError(LtlkitError, RuntimeError):
    """No trajectory satisfies the request; ``reasons`` says what each stage found."""

    def __init__(self, message: str, reasons: Sequence[str] = ()) -> None:
        self.reasons = tuple(reasons)
        full = message if not self.reasons else message + "\n" + "\n".join(
            f"  - {r}" for r in self.reasons)
        super().__init__(full)


class DataError(LtlkitError, ValueError):
    """Malformed dataset content (names the file, row and field)."""


class ConfigError(LtlkitError, ValueError):
    """An invalid configuration value (names the field)."""


class CheckpointError(LtlkitError, RuntimeError):
    """A checkpoint that cannot be read or does not match the model."""


class MissingDependencyError(LtlkitError, ImportError):
    """A dependency is not installed; the message says what to install.

    ``extra`` names the ltlkit extra that brings ``package`` (``pip install 'ltlkit[neural]'``);
    ``None`` for a core dependency, which a complete install of ltlkit already has (the message
    then says ``pip install <package>``). ``alternative`` adds what works without it.
    """

    def __init__(self, package: str, extra: str | None = None, *, alternative: str = "") -> None:
        self.package = package
        self.extra = extra
        if extra is None:
            install = f"pip install {package} (a core dependency of ltlkit)"
        else:
            install = f"pip install 'ltlkit[{extra}]'"
        message = f"{package} is required for this feature: {install}"
        super().__init__(message + (f", or {alternative}" if alternative else ""), name=package)


class GroundingError(LtlkitError, ValueError):
    """An instruction whose words cannot be tied to the given propositions (a span that
    grounds nowhere, none at all, or too many); ``spans`` lists the spans concerned."""

    def __init__(self, message: str, spans: Sequence[str] = ()) -> None:
        self.spans = tuple(spans)
        super().__init__(message)


class InternalError(LtlkitError, RuntimeError):
    """A broken invariant inside ltlkit: a bug, not a mistake in the input (please report it
    with the input that caused it). The message starts with ``internal error:``."""
