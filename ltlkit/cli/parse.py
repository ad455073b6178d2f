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
    """The facts ``ltlkit parse`` reports about ``text``.

    Raises FormulaSyntaxError, or FormulaError for a formula over the parse limits
    (:data:`~ltlkit.formula.MAX_TEXT_LENGTH`, ``MAX_NODES``, ``MAX_DEPTH``). A formula that
    parses but that Spot cannot classify within its limits (``MAX_LENGTH`` nodes,
    ``TIME_LIMIT`` seconds) is still described: ``class`` is None and a note says which
    limit was hit.
    """
    import warnings

    from ltlkit.errors import TranslationError
    from ltlkit.formula import NEXT_NOTE, LtlWarning, parse

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", LtlWarning)  # reported below instead
        formula = parse(text)
    notes = [NEXT_NOTE] if formula.has_next else []
    try:
        kind: str | None = formula.classification
        classes = list(formula.classes)
    except TranslationError as exc:
        kind, classes = None, []
        notes.append(f"class not computed: {exc}")
    return {
        "formula": str(formula),
        "aps": list(formula.aps),
        "class": kind,
        "classes": classes,
        "spot": formula.to_spot_text(),
        "warnings": list(formula.warnings),
        "notes": notes,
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
    print(f"class:    {info['class'] or 'not computed (see the note)'}")
    for warning in info["warnings"]:
        print(f"warning:  {warning}")
    for note in info["notes"]:
        print(f"note:     {note}")
    return 0
