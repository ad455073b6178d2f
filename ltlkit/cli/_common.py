"""Helpers shared by the subcommands: ``@file`` formulas, parse warnings, figures, folders,
output paths checked before the work, against each other and against the inputs
(:func:`check_outputs`).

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

__all__ = ["TRAJECTORY_SUFFIXES", "Input", "Output", "check_outputs", "ensure_dir",
           "formula_input", "parse_formula", "plot_suffixes", "read_formula", "save_figure",
           "start_point", "warn", "workspace_input"]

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


def start_point(text: str) -> tuple[float, ...] | str:
    """``--start X,Y`` as numbers; text that is not numbers is returned as it is, so that
    :func:`ltlkit.workspace.validate_start` reports it as it reports any bad start (the CLI,
    :func:`ltlkit.generate` and the planner raise the same error for the same start)."""
    try:
        return tuple(float(v) for v in text.split(","))
    except ValueError:
        return text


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

    The file is replaced atomically (:func:`ltlkit._io.atomic_path`; the format follows
    ``path``'s suffix). Raises :class:`DataError` ``"<path>: cannot write (<reason>)"`` when
    the file cannot be written, or names the suffix when matplotlib has no writer for it.
    """
    import matplotlib.pyplot as plt

    from ltlkit._io import atomic_path

    try:
        with atomic_path(path) as tmp:
            fig.savefig(tmp, dpi=dpi, bbox_inches="tight", format=_format(path))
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


def _format(path: str | Path) -> str:
    """The figure format named by ``path``'s suffix, else matplotlib's default (``png``): the
    temporary file's own suffix must not decide it."""
    import matplotlib

    return Path(path).suffix[1:].lower() or str(matplotlib.rcParams["savefig.format"])


@dataclass(frozen=True)
class Output:
    """One output a command will write: the ``option`` that names it (``"--out"``), the
    ``path`` (None: not requested), the ``suffixes`` it may have (empty: any), whether it
    is a ``folder`` (created with its parents) rather than a file, and for a folder the
    names of the files the command ``writes`` into it (checked like file outputs)."""

    option: str
    path: str | Path | None
    suffixes: Sequence[str] = ()
    folder: bool = False
    writes: Sequence[str] = ()


@dataclass(frozen=True)
class Input:
    """One file (or ``folder``) a command reads: the argument or option that names it
    (``"TRAJ"``, ``"--workspace"``) and its ``path`` (None: not given, or not a file)."""

    option: str
    path: str | Path | None
    folder: bool = False


def formula_input(option: str, text: str | None) -> Input:
    """The file of an ``@file`` formula argument, as an :class:`Input`."""
    return Input(option, text[1:] if text and text.startswith("@") else None)


def workspace_input(spec: str | None) -> Input:
    """A ``--workspace`` file as an :class:`Input` (none for the built-in ``kitchen``)."""
    return Input("--workspace", None if spec in (None, "kitchen") else spec)


def check_outputs(*outputs: Output, inputs: Sequence[Input] = ()) -> None:
    """Fail fast, before planning, training or generating, when an output cannot be written
    or would destroy an input.

    A file needs a known suffix, must not be a folder, and its folder must exist and be
    writable (an existing file must be writable too); a folder must be one (or creatable: the
    nearest existing parent is a writable folder). Two outputs must not be the same file, and
    no output may be one of the ``inputs`` or an existing file inside an input folder --
    compared as the files they resolve to (symlinks followed, hard links found by
    :func:`os.path.samefile`), so ``smooth in.csv --out ./link-to-in.csv`` is caught too.
    Raises :class:`ConfigError` naming the option and path (both paths for a clash); the CLI
    exits 2. Nothing is created. (A disk that fills up meanwhile still fails at writing time.)
    """
    given = [o for o in outputs if o.path is not None]
    files = [*given, *(Output(f"{o.option} ({name})", Path(str(o.path)) / name)
                       for o in given if o.folder for name in o.writes)]
    for i, out in enumerate(files):
        path = Path(str(out.path))
        if i >= len(given) and not path.parent.is_dir():
            continue  # a file of a folder to be created: nothing there yet
        why = _folder_problem(path) if out.folder else _file_problem(path, out.suffixes)
        if why:
            raise ConfigError(f"{out.option} {out.path}: cannot write ({why})")
    for i, out in enumerate(files):
        for first in files[:i]:
            if _same(Path(str(first.path)), Path(str(out.path))):
                also = "" if str(first.path) == str(out.path) else f" (as {first.path})"
                raise ConfigError(f"{first.option} and {out.option} both name {out.path}"
                                  f"{also}: give different files")
    for out in files:
        for inp in inputs:
            if inp.path is not None and _clobbers(Path(str(out.path)), Path(str(inp.path)),
                                                  inp.folder):
                raise ConfigError(f"{out.option} {out.path} would overwrite the input "
                                  f"{inp.option} {inp.path}{_resolved(out, inp)}: give "
                                  "another output path")


def _same(a: Path, b: Path) -> bool:
    """Whether ``a`` and ``b`` are (or, not existing yet, would be) the same file."""
    try:
        if a.exists() and b.exists():
            return os.path.samefile(a, b)
    except OSError:
        pass
    return os.path.realpath(a) == os.path.realpath(b)


def _clobbers(out: Path, inp: Path, folder: bool) -> bool:
    """Whether writing ``out`` replaces the input ``inp`` or, for an input folder, the folder
    itself or a file in it."""
    if _same(out, inp):
        return True
    if not folder or not out.exists():
        return False
    real_out, real_in = os.path.realpath(out), os.path.realpath(inp)
    return os.path.commonpath([real_out, real_in]) == real_in


def _resolved(out: Output, inp: Input) -> str:
    """`` (both are <file>)`` when a symlink hides that they are one file."""
    paths = [str(out.path), str(inp.path)]
    real = os.path.realpath(paths[0])
    if all(real == os.path.abspath(p) for p in paths) or not _same(Path(real), Path(paths[1])):
        return ""
    return f" (both are {real})"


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
    if path.exists() and not os.access(path, os.W_OK):
        return "the file is read-only"
    if not os.access(folder, os.W_OK | os.X_OK):  # the new file is made there, then renamed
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
