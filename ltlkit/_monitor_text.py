"""Texts of :mod:`ltlkit.monitor`: verdict reasons and the unknown-proposition message."""
from __future__ import annotations

import difflib
from collections.abc import Sequence
from typing import TYPE_CHECKING

from ltlkit._monitor_run import INCONCLUSIVE, SATISFIED, VIOLATED

if TYPE_CHECKING:  # pragma: no cover
    from ltlkit.trajectory import Trace

__all__ = ["reason_text", "unknown_aps_message"]

_NAMES = {SATISFIED: "satisfied", INCONCLUSIVE: "inconclusive", VIOLATED: "violated"}


def reason_text(semantics: str, code: int, decided: bool, at: str,
                valuation: frozenset[str], formula: str, *, note_next: bool = False) -> str:
    """One line: the verdict ``code`` under ``semantics``, decided at ``at`` (a step, maybe
    with a position) where ``valuation`` held; ``decided``: certain there, not by the end."""
    holds = ", ".join(sorted(valuation)) + " true" if valuation else "nothing true"
    if code == INCONCLUSIVE:
        return (f"inconclusive at {at} (end of trace, {holds}): some infinite extensions "
                f"satisfy {formula} and some violate it")
    if decided:
        what = "no continuation can satisfy" if code == VIOLATED else \
            "every continuation satisfies"
        if semantics != "finite":
            what = what.replace("continuation", "infinite continuation")
        text = f"{_NAMES[code]} at {at} ({holds}): {what} {formula}"
    elif semantics == "finite":
        text = (f"violated: the trace ends at {at} ({holds}) before {formula} is satisfied"
                if code == VIOLATED else f"satisfied at the end of the trace, {at} ({holds})")
    else:  # lasso, decided by the repeated last letter
        does = "does not satisfy" if code == VIOLATED else "satisfies"
        text = f"{_NAMES[code]}: staying at {at} ({holds}) forever {does} {formula}"
    if note_next:
        text += " (finite semantics: X is the weak next, X[!] the strong next)"
    return text


_LISTED = 8  # unknown propositions named one by one in the message; beyond, a count


def unknown_aps_message(trace: Trace, aps: Sequence[str], formula: str, *,
                        strict: bool = False) -> str | None:
    """Why ``trace`` mentions propositions outside ``aps`` (a monitor's, normally the
    formula's), or None when it mentions none or was labelled through a workspace.

    Names the trace's file (``trace.source``) and, per proposition, the closest of ``aps``
    (``"did you mean 'bowl'?"``). The text ends by saying what happens: ignored (a warning) or,
    when ``strict``, nothing (the caller raises).
    """
    if trace.workspace is not None:  # labelled through a workspace: its vocabulary, not typos
        return None
    known = set(aps)
    unknown = [a for a in trace.aps if a not in known]
    if not unknown:
        return None
    named = []
    for ap in unknown[:_LISTED]:
        close = difflib.get_close_matches(ap, list(aps), n=1)
        named.append(repr(ap) + (f" (did you mean {close[0]!r}?)" if close else ""))
    if len(unknown) > _LISTED:
        named.append(f"and {len(unknown) - _LISTED} more")
    where = f"{trace.source}: " if trace.source else ""
    text = f"{where}the trace mentions {', '.join(named)}, which {formula!r} does not use"
    if strict:
        return text
    return (text + f"; {'it is' if len(unknown) == 1 else 'they are'} ignored, and the "
            "formula's propositions that the trace never mentions are false")
