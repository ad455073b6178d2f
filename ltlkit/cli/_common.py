"""Helpers shared by the subcommands: ``@file`` formulas, parse warnings, figures, folders.

Each turns a failure into a typed :class:`~ltlkit.errors.LtlkitError` naming the file, so
:func:`ltlkit.cli.main` prints ``ltlkit: error: ...`` and exits 2 instead of a traceback.
"""
from __future__ import annotations

import sys
import warnings
from pathlib import Path
from typing import TYPE_CHECKING, Any

from ltlkit.errors import DataError, FormulaError

if TYPE_CHECKING:  # pragma: no cover
    from ltlkit.formula import Formula

__all__ = ["ensure_dir", "parse_formula", "read_formula", "save_figure"]


def read_formula(text: str) -> str:
    """Formula text, or the contents of the file named after ``@`` (stripped).

    Raises :class:`FormulaError` naming the file when it cannot be read or holds no formula.
    """
    if not text.startswith("@"):
        return text
    path = Path(text[1:])
    try:
        content = path.read_text(encoding="utf-8-sig").strip()
    except OSError as exc:
        raise FormulaError(f"{path}: cannot read formula file ({exc.strerror or exc})") \
            from None
    except UnicodeDecodeError as exc:
        raise FormulaError(f"{path}: formula file is not UTF-8 text ({exc.reason})") from None
    if not content:
        raise FormulaError(f"{path}: empty formula file")
    return content


def parse_formula(text: str) -> Formula:
    """``parse(read_formula(text))``, printing each parse warning (an identifier Spot splits
    into operators) as a ``warning: <message>`` line on stderr instead of a Python warning."""
    from ltlkit.formula import LtlWarning, parse

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", LtlWarning)
        formula = parse(read_formula(text))
    for w in caught:
        if issubclass(w.category, LtlWarning):
            print(f"warning: {w.message}", file=sys.stderr)
        else:  # not ours: pass it on unchanged
            warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)
    return formula


def save_figure(fig: Any, path: str | Path, *, dpi: int = 120) -> None:
    """Save a matplotlib figure (tight bounding box) and close it.

    Raises :class:`DataError` ``"<path>: cannot write (<reason>)"`` when the file cannot be
    written, or names the suffix when matplotlib has no writer for it.
    """
    import matplotlib.pyplot as plt

    try:
        fig.savefig(path, dpi=dpi, bbox_inches="tight")
    except OSError as exc:
        raise DataError(f"{path}: cannot write ({exc.strerror or exc})") from None
    except ValueError as exc:  # matplotlib: "Format 'xyz' is not supported ..."
        raise DataError(f"{path}: cannot write plot ({exc})") from None
    finally:
        plt.close(fig)


def ensure_dir(path: str | Path) -> Path:
    """Create the output folder ``path`` (and parents); :class:`DataError` when it cannot."""
    folder = Path(path)
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise DataError(f"{folder}: cannot create folder ({exc.strerror or exc})") from None
    return folder
