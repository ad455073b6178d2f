"""``ltlkit automaton``: print the automaton the monitor uses for a formula.

    ltlkit automaton FORMULA [--kind finite|monitor|buchi] [--format text|hoa|dot]

``finite``: the LTLf DFA of ``--semantics finite`` (X weak, X[!] strong); ``monitor``: the
deterministic complete parity automaton of ``--semantics lasso`` and ``rv``; ``buchi``: a small
state-based Büchi automaton (nondeterministic, for reference). FORMULA is text or ``@file``.
"""
from __future__ import annotations

import argparse
from typing import Any

__all__ = ["register", "run"]


def register(sub: Any) -> None:
    """Add the ``automaton`` subcommand."""
    p = sub.add_parser("automaton", help="print the automaton the monitor uses",
                       description=__doc__.split("\n\n")[2])
    p.add_argument("formula", help="LTL formula (Spot syntax) or @FILE")
    p.add_argument("--kind", choices=("finite", "monitor", "buchi"), default="finite",
                   help="finite: LTLf DFA (default); monitor: deterministic parity automaton "
                   "(lasso, rv); buchi: state-based Büchi automaton")
    p.add_argument("--format", choices=("text", "hoa", "dot"), default="text",
                   help="output format (default: text)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Print the automaton; 0 on success."""
    from ltlkit._spot.automata import render
    from ltlkit.cli._common import read_formula

    print(render(read_formula(args.formula), args.kind, args.format).rstrip("\n"))
    return 0
