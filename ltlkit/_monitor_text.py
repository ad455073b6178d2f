"""Texts of :mod:`ltlkit.monitor`: verdict reasons and the unknown-proposition message."""
from __future__ import annotations

import difflib
from collections.abc import Sequence
from typing import TYPE_CHECKING

from ltlkit._monitor_run import INCONCLUSIVE, SATISFIED, VIOLATED

if TYPE_CHECKING:  # pragma: no cover
    from ltlkit.trajectory import Trace

__all__ = ["loop_refused", "reason_text", "unknown_aps_message"]

_NAMES = {SATISFIED: "satisfied", INCONCLUSIVE: "inconclusive", VIOLATED: "violated"}


def loop_refused(semantics: str, loop: int, what: str) -> str:
    """Why ``what`` (a trace with a loop at step ``loop``) is not read under ``semantics``."""
    return (f"{what} has a loop (step {loop}): an infinite word, which semantics "
            f"{semantics!r} does not read; check it under 'lasso', or drop the loop "
            "(Trace.with_loop(None)) to read its steps as a finite trace")


def _steps(first: int, last: int) -> str:
    return f"step {first}" if first == last else f"steps {first}..{last}"


def _lasso_text(code: int, decided: bool, at: str, holds: str, formula: str, *, loop: int,
                length: int, step: int, lap: int) -> str:
    """A lasso verdict over ``u · v^ω`` (``v`` the steps from ``loop``), naming the prefix or
    the cycle (and the lap past the first) the deciding step is in."""
    name = _NAMES[code]
    cycle = _steps(loop, length - 1)
    if decided:
        if step < loop:
            part = f"in the prefix at {at} (prefix {_steps(0, loop - 1)}; {holds})"
        else:
            lap_text = f", lap {lap + 1}" if lap else ""
            part = f"in the cycle at {at} (cycle {cycle}{lap_text}; {holds})"
        what = ("no infinite continuation can satisfy" if code == VIOLATED
                else "every infinite continuation satisfies")
        return f"{name} {part}: {what} {formula}"
    does = "does not satisfy" if code == VIOLATED else "satisfies"
    if loop == length - 1:
        return f"{name}: staying at {at} ({holds}) forever {does} {formula}"
    after = f" after the prefix ({_steps(0, loop - 1)})" if loop else ""
    return f"{name}: repeating the cycle ({cycle}) forever{after} {does} {formula}"


def reason_text(semantics: str, code: int, decided: bool, at: str,
                valuation: frozenset[str], formula: str, *, note_next: bool = False,
                loop: int | None = None, length: int = 0, step: int = 0, lap: int = 0) -> str:
    """One line: the verdict ``code`` under ``semantics``, decided at ``at`` (a step, maybe
    with a position) where ``valuation`` held; ``decided``: certain there, not by the end.
    With a ``loop`` (lasso over ``u · v^ω``, ``length`` steps) the line names the prefix or
    the cycle ``step`` is in, and its ``lap`` past the first."""
    holds = ", ".join(sorted(valuation)) + " true" if valuation else "nothing true"
    if loop is not None:
        return _lasso_text(code, decided, at, holds, formula, loop=loop, length=length,
                           step=step, lap=lap)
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
