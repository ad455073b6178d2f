"""``ltlkit.translate``: an instruction in English → an LTL formula over *your* propositions.

>>> t = ltlkit.translate("go to the sink, then the stove, never touch the knife", "kitchen")
>>> t.formula                     # F(sink & F stove) & G !knife
>>> t.groundings[0].proposition   # 'sink'

``propositions`` is a :class:`~ltlkit.workspace.Workspace` (its regions' names, ``aliases``
and ``description`` name them; ``"kitchen"`` or a workspace file path work too) or a list of
proposition names. The pipeline (:mod:`ltlkit.neural.translation.pipeline`): spans that name
places or objects (exact and fuzzy matches of names and aliases, then a small tagger) →
grounding (MiniLM similarity; a span that grounds nowhere raises
:class:`~ltlkit.errors.GroundingError`, or with ``strict=False`` is left in
``Translation.ungrounded`` with ``formula`` None) → the lifted formula over placeholders: a
formula ranker (a small model trained on the frozen MiniLM's word-piece states) picks among
the run's training formulas over that many placeholders, and a small seq2seq transformer,
decoding through the grammar constraint, answers where the ranker is not confident enough
(``Translator(confidence=...)``; by default the ranker always answers when it has a formula
over those placeholders) → substitution and Spot simplification. Every output is a valid
formula.

The model is a translator run (``ltlkit train translator --out RUN``); without ``model`` a
default one is trained once (about a minute or two, with a progress bar) and cached under
``$LTLKIT_CACHE/runs/translator-default`` (or ``~/.cache/ltlkit``). Needs the ``neural``
extra (torch, sentence-transformers, the bundled MiniLM).
"""
from __future__ import annotations

import functools
import os
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any, overload

from ltlkit.errors import ConfigError, GroundingError

if TYPE_CHECKING:  # pragma: no cover
    from ltlkit.neural.translation.pipeline import Translation, Translator

__all__ = ["MAX_BATCH", "MAX_CHARS", "translate", "translator"]

MAX_CHARS = 2000  # the longest utterance accepted (characters)
MAX_BATCH = 100_000  # the most utterances in one call


@functools.lru_cache(maxsize=4)
def _translator(run: str, beam_size: int) -> Translator:
    from ltlkit.neural.translation.pipeline import Translator

    return Translator(run, beam_size=beam_size)


def translator(model: str | Path | None = None, *, beam_size: int = 4,
               progress: bool = True) -> Translator:
    """The :class:`~ltlkit.neural.translation.pipeline.Translator` of a run folder (default:
    the cached default run, trained on first use)."""
    os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")
    if model is None:
        from ltlkit.neural.translation.train import train_default

        model = train_default(progress_bar=progress)
    return _translator(str(Path(model).resolve()), beam_size)


def _propositions(propositions: Any) -> Any:
    from ltlkit.workspace import Workspace

    if isinstance(propositions, (str, os.PathLike)):
        return Workspace.resolve(Path(propositions) if not isinstance(propositions, str)
                                 else propositions)
    return propositions


@overload
def translate(utterance: str, propositions: Any, *, model: str | Path | None = ...,
              beam_size: int = ..., strict: bool = ..., progress: bool = ...) -> Translation:
    ...


@overload
def translate(utterance: Sequence[str], propositions: Any, *,
              model: str | Path | None = ..., beam_size: int = ..., strict: bool = ...,
              progress: bool = ...) -> list[Translation]:
    ...


def translate(utterance: str | Sequence[str], propositions: Any, *,
              model: str | Path | None = None, beam_size: int = 4, strict: bool = True,
              progress: bool = True) -> Translation | list[Translation]:
    """Translate one utterance (→ a Translation) or a list of them (→ a list, batched).

    ``propositions``: a Workspace, ``"kitchen"``, a workspace file path, or a list of
    proposition names. ``strict`` (default): a span that grounds nowhere raises
    :class:`GroundingError` naming it; ``strict=False`` returns the Translation with
    ``formula=None`` and the span in ``ungrounded``. Every formula returned is valid
    (grammar-constrained) and uses only the given propositions.
    """
    single = isinstance(utterance, str)
    items = [utterance] if isinstance(utterance, str) else utterance
    if not isinstance(items, Sequence):
        raise ConfigError(f"utterance must be a string or a list of strings, got "
                          f"{type(utterance).__name__}")
    if len(items) > MAX_BATCH:
        raise ConfigError(f"at most {MAX_BATCH:,} utterances per call, got {len(items):,}")
    for i, u in enumerate(items):
        if not isinstance(u, str):
            raise ConfigError(f"utterance {i}: must be a string, got {type(u).__name__}")
        if not u.strip():
            raise ConfigError(f"utterance {i}: empty")
        if len(u) > MAX_CHARS:
            raise ConfigError(f"utterance {i}: longer than {MAX_CHARS} characters")
    props = _propositions(propositions)
    tr = translator(model, beam_size=beam_size, progress=progress)
    out = tr.translate(list(items), props)
    if strict:
        for t in out:
            if t.ungrounded:
                spans = [g for g in t.ungrounded]
                best = "; ".join(f"{g.span!r} (closest {g.candidates[0][0]!r}, similarity "
                                 f"{g.candidates[0][1]:.2f})" if g.candidates else repr(g.span)
                                 for g in spans)
                raise GroundingError(f"{t.utterance!r}: grounds nowhere among the "
                                     f"propositions: {best}", spans=[g.span for g in spans])
    return out[0] if single else out
