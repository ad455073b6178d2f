"""``ltlkit parse FORMULA [--json]``: canonical form, propositions, class and warnings."""
from __future__ import annotations

import argparse
import json

__all__ = ["register", "run"]


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``parse`` subcommand."""
    p = sub.add_parser(
        "parse", help="parse an LTL formula (Spot syntax) and describe it",
        description="Parse an LTL formula in Spot's syntax; print its canonical form, atomic "
                    "propositions, Manna-Pnueli class and any warnings.")
    p.add_argument("formula", help="the formula, e.g. 'G(request -> F grant)', or @FILE")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=run)


def describe(text: str) -> dict:
    """The facts ``ltlkit parse`` reports about ``text`` (raises FormulaSyntaxError)."""
    import warnings

    from ltlkit.formula import NEXT_NOTE, LtlWarning, parse

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", LtlWarning)  # reported below instead
        formula = parse(text)
    return {
        "formula": str(formula),
        "aps": list(formula.aps),
        "class": formula.classification,
        "classes": list(formula.classes),
        "spot": formula.to_spot_text(),
        "warnings": list(formula.warnings),
        "notes": [NEXT_NOTE] if formula.has_next else [],
    }


def run(args: argparse.Namespace) -> int:
    """Print the description of ``args.formula``; 0 on success (errors exit 2 via main)."""
    from ltlkit.cli._common import read_formula

    info = describe(read_formula(args.formula))
    if args.json:
        print(json.dumps(info))
        return 0
    print(f"formula:  {info['formula']}")
    print(f"aps:      {', '.join(info['aps']) if info['aps'] else '(none)'}")
    print(f"class:    {info['class']}")
    for warning in info["warnings"]:
        print(f"warning:  {warning}")
    for note in info["notes"]:
        print(f"note:     {note}")
    return 0
