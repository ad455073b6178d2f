"""Helpers shared by the subcommands: ``@file`` formulas, parse warnings, figures, folders,
output paths checked before the work (:func:`check_outputs`).

Each turns a failure into a typed :class:`~ltlkit.errors.LtlkitError` naming the file, so
:func:`ltlkit.cli.main` prints ``ltlkit: error: ...`` and exits 2 instead of a traceback.
"""
from __future__ import annotations

import os
import sys
import warnings
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from ltlkit.errors import ConfigError, DataError, FormulaError

if TYPE_CHECKING:  # pragma: no cover
    from ltlkit.formula import Formula

__all__ = ["TRAJECTORY_SUFFIXES", "Output", "check_outputs", "ensure_dir", "parse_formula",
           "plot_suffixes", "read_formula", "save_figure", "warn"]

#: what :meth:`ltlkit.trajectory.Trajectory.save` writes, by suffix
TRAJECTORY_SUFFIXES = (".csv", ".npz", ".json")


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


def warn(message: str, *, write: Any = None) -> None:
    """One ``ltlkit: warning: <message>`` line on stderr (or through ``write``, e.g. a progress
    bar's ``write``, when given)."""
    line = f"ltlkit: warning: {message}"
    if write is not None:
        write(line)
    else:
        print(line, file=sys.stderr)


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


@dataclass(frozen=True)
class Output:
    """One output a command will write: the ``option`` that names it (``"--out"``), the
    ``path`` (None: not requested), the ``suffixes`` it may have (empty: any) and whether it
    is a ``folder`` (created with its parents) rather than a file."""

    option: str
    path: str | Path | None
    suffixes: Sequence[str] = ()
    folder: bool = False


def check_outputs(*outputs: Output) -> None:
    """Fail fast, before planning, training or generating, when an output cannot be written.

    A file needs a known suffix, must not be a folder, and its folder must exist and be
    writable (an existing file too); a folder must be one (or creatable: the nearest existing
    parent is a writable folder); two outputs must not be the same file. Raises
    :class:`ConfigError` ``"<option> <path>: cannot write (<why>)"``; the CLI exits 2.
    Nothing is created. (A disk that fills up meanwhile still fails at writing time.)
    """
    seen: dict[Path, str] = {}
    for out in outputs:
        if out.path is None:
            continue
        path = Path(out.path)
        why = _folder_problem(path) if out.folder else _file_problem(path, out.suffixes)
        if why:
            raise ConfigError(f"{out.option} {out.path}: cannot write ({why})")
        key = Path(os.path.abspath(path))
        if key in seen:
            raise ConfigError(f"{seen[key]} and {out.option} both name {out.path}: give "
                              "different files")
        seen[key] = out.option


def _file_problem(path: Path, suffixes: Sequence[str]) -> str | None:
    if str(path) == "" or path.name in ("", ".", ".."):
        return "no file name"
    if path.is_dir():
        return "it is a folder; give a file name"
    if suffixes and path.suffix.lower() not in suffixes:
        given = repr(path.suffix) if path.suffix else "(no suffix)"
        return f"unsupported format {given}; use " + ", ".join(suffixes)
    folder = path.parent
    if not folder.exists():
        return f"folder {str(folder)!r} does not exist"
    if not folder.is_dir():
        return f"{str(folder)!r} is not a folder"
    if path.exists():
        return None if os.access(path, os.W_OK) else "the file is read-only"
    if not os.access(folder, os.W_OK | os.X_OK):
        return f"folder {str(folder)!r} is not writable"
    return None


def _folder_problem(path: Path) -> str | None:
    if path.exists():
        if not path.is_dir():
            return "it exists and is not a folder"
        return None if os.access(path, os.W_OK | os.X_OK) else "the folder is not writable"
    parent = path.parent
    while not parent.exists() and parent != parent.parent:
        parent = parent.parent
    if not parent.is_dir():
        return f"{str(parent)!r} is not a folder"
    if not os.access(parent, os.W_OK | os.X_OK):
        return f"cannot create it: folder {str(parent)!r} is not writable"
    return None


def plot_suffixes() -> tuple[str, ...]:
    """The figure formats matplotlib can write (``.png``, ``.pdf``, ``.svg``, ...)."""
    from matplotlib.backend_bases import FigureCanvasBase

    return tuple(f".{k}" for k in FigureCanvasBase.get_supported_filetypes())
