"""Instruction → formula for :func:`ltlkit.generate`: which formula a call checks and where
it came from.

:func:`formula_for` routes: a given ``formula=``; in a workspace outside the kitchen's
vocabulary (:func:`kitchen_vocabulary`), :func:`ltlkit.translate` over its regions; else the
zero-shot template classifier (:class:`~ltlkit.neural.intent.IntentClassifier`, with the
pointing gesture and the layout rule, in session mode with a ``session``) and a trained
instruction→LTL decoder when the bundle has one (:func:`formula_from_instruction`). Either way
a formula naming a proposition the workspace lacks is a :class:`~ltlkit.errors.FormulaError`.
"""
from __future__ import annotations

from typing import Any

from ltlkit.errors import FormulaError
from ltlkit.formula import Formula
from ltlkit.workspace import Workspace

__all__ = ["formula_for", "formula_from_instruction", "kitchen_vocabulary", "task_of"]


def formula_for(instruction: str | None, formula: Any, bundle: Any, ws: Workspace,
                session: Any = None, start_ms: float | None = None, gesture: Any = None
                ) -> tuple[Formula, str | None, str]:
    """The formula of a :func:`~ltlkit.generate` call, its task (None when the formula is
    no kitchen task's template) and its source: ``"given"``, ``"translate"``, ``"decoder"``,
    ``"zero-shot"`` or ``"session"``."""
    if formula is not None:
        spec = Formula.coerce(formula)
        source, task = "given", task_of(spec)
    elif not kitchen_vocabulary(ws):
        # not the kitchen's vocabulary: its 28 task templates do not apply; translate over
        # this workspace
        from ltlkit.translation import translate

        assert instruction is not None
        spec = translate(instruction, ws).formula  # GroundingError when a span names nothing
        assert spec is not None  # strict translation grounds every span
        source, task = "translate", task_of(spec)
    else:
        assert instruction is not None
        spec, task, source = formula_from_instruction(instruction, bundle, session, start_ms,
                                                      gesture, ws)
    unknown = sorted(set(spec.aps) - set(ws.aps))
    if unknown:
        raise FormulaError(f"formula {spec} uses propositions that workspace {ws.name!r} "
                           f"does not define: {', '.join(unknown)}")
    return spec, task, source


def kitchen_vocabulary(ws: Workspace) -> bool:
    """Whether ``ws`` speaks the kitchen's propositions: each of its propositions is the
    kitchen's, or names a distractor copy that carries a kitchen proposition (``bowl_2``,
    true where ``bowl`` is, in a v2 episode layout)."""
    kitchen = set(Workspace.kitchen().aps)
    carries = {r.name: set(r.props) for r in ws.regions}
    return all(ap in kitchen or bool(carries.get(ap, set()) & kitchen) for ap in ws.aps)


def task_of(spec: Formula) -> str | None:
    """The NatSGLD task whose template is ``spec`` (so the generator can be asked), if any."""
    try:
        from ltlkit.neural.data.tasks import TASKS
    except ImportError:
        return None
    return next((t.label for t in TASKS if t.formula == spec), None)


def formula_from_instruction(text: str, bundle: Any, session: Any = None,
                             start_ms: float | None = None, gesture: Any = None,
                             ws: Workspace | None = None
                             ) -> tuple[Formula, str | None, str]:
    """Task and formula by the zero-shot classifier (with the pointing ``gesture`` in ``ws``
    when given); the decoder's formula when it has one. With a ``session``, the task is read
    in that context and a decoder formula that is not this task's template gives way to the
    template."""
    from ltlkit.neural.bundle import shared_embedder
    from ltlkit.neural.intent import IntentClassifier

    # the layout rules out tasks it lacks a proposition of; the gesture names the object
    seen: dict[str, Any] = {"workspace": ws} if gesture is None else {
        "gestures": [gesture], "workspace": ws}
    if session is None:
        intent = IntentClassifier(embedder=shared_embedder()).predict([text], **seen)[0]
    else:
        clf = IntentClassifier.for_sessions(shared_embedder())
        intent = clf.predict([text], session,
                             start_ms=None if start_ms is None else [start_ms],
                             **seen)[0]
    translate = getattr(bundle, "translate", None)
    decoded = translate([text]) if translate is not None else None
    if decoded:
        spec = Formula.coerce(decoded[0])
        if session is None or task_of(spec) == intent.task:
            return spec, intent.task, "decoder"
        return Formula.coerce(intent.formula), intent.task, "session"
    return Formula.coerce(intent.formula), intent.task, (
        "zero-shot" if session is None else "session")
