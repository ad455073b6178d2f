"""The ``ltlkit`` command line.

Each subcommand lives in its own module ``ltlkit.cli.<name>`` that defines
``register(subparsers)``; it adds its parser and sets ``func`` to a callable
``(args) -> int`` (the exit status). Modules import heavy dependencies (torch, casadi) inside
their functions so ``ltlkit check`` starts fast.

Exit status: 0 success, 1 a negative result (a violated check, no verified trajectory),
2 bad input (``ltlkit: error: ...`` on stderr).
"""
from __future__ import annotations

import argparse
import importlib
import logging
import os
import sys
from collections.abc import Sequence

from ltlkit.errors import LtlkitError

__all__ = ["build_parser", "main"]

COMMANDS = ("parse", "check", "automaton", "plan", "smooth", "data", "train", "evaluate",
            "generate", "demo", "translate")


def build_parser() -> argparse.ArgumentParser:
    """The top-level parser with every subcommand registered."""
    parser = argparse.ArgumentParser(
        prog="ltlkit", description="Verified neuro-symbolic trajectory generation.")
    parser.add_argument("--debug", action="store_true", help="re-raise errors with a traceback")
    parser.add_argument("-v", "--verbose", action="count", default=0, help="more logging")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in COMMANDS:
        module_name = f"ltlkit.cli.{name}"
        try:
            module = importlib.import_module(module_name)
        except ModuleNotFoundError as exc:  # a subcommand not built yet
            if exc.name != module_name:
                raise
            continue
        module.register(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run the CLI; returns the exit status (0 ok, 1 negative result, 2 bad input)."""
    os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")  # before any torch import: no spinning
    parser = build_parser()
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.WARNING - 10 * min(args.verbose, 2),
                        format="%(levelname)s %(name)s: %(message)s")
    if not getattr(args, "func", None):
        parser.print_help(sys.stderr)
        return 2
    try:
        return int(args.func(args))
    except LtlkitError as exc:
        if args.debug:
            raise
        print(f"ltlkit: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
