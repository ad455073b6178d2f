"""``LTLTokenizer``: the token vocabulary neural models read and emit for LTL formulas.

One token per operator, parenthesis and constant of ``ltl.lark`` -- each terminal with one
canonical spelling, the one ltlkit's printer writes -- one token per atomic proposition, and
``<pad> <sos> <eos>`` (ids 0, 1, 2).

>>> tok = LTLTokenizer(["a", "b"])
>>> ids = tok.encode("G(a -> F b)")
>>> tok.decode_text(ids), str(tok.decode(ids))
('G ( a -> F b )', 'G(a -> F b)')

The vocabulary covers the unbounded operators ``! & | xor -> <-> U R W M X F G``, the strong
next ``X[!]`` (two tokens ``X[`` ``!]``, as the printer spells it), ``( )`` and
``true false``. Bounded operators (``X[n]``, ``F[n:m]``, ``G[n:m]``), whose ``NUMBER`` tokens
would need one token per value, and Wring's ``a=0`` / ``a=1`` suffixes are not in it: such
formulas raise :class:`~ltlkit.errors.FormulaError` in :meth:`LTLTokenizer.encode`, and the
decoding constraint never emits them.
"""
from __future__ import annotations

import warnings
from collections.abc import Iterable, Sequence
from typing import Any, Literal

import numpy as np

from ltlkit.errors import ConfigError, FormulaError, FormulaSyntaxError
from ltlkit.formula import Formula, parse
from ltlkit.grammar.lexer import tokenize

__all__ = ["OPERATOR_SPELLINGS", "SPECIAL_TOKENS", "LTLTokenizer"]

SPECIAL_TOKENS = ("<pad>", "<sos>", "<eos>")

# terminal of ltl.lark -> its one spelling in the vocabulary (the printer's canonical one)
OPERATOR_SPELLINGS: dict[str, str] = {
    "NOT": "!", "AND": "&", "OR": "|", "XOR": "xor", "IMPLIES": "->", "EQUIV": "<->",
    "U": "U", "R": "R", "W": "W", "M": "M", "X": "X", "F": "F", "G": "G",
    "X_BRACKET": "X[", "STRONG_RBRACKET": "!]",
    "LPAR": "(", "RPAR": ")", "TRUE": "true", "FALSE": "false",
}
# terminals of the text that encode() rewrites into vocabulary tokens
_REWRITE = {"STRONG_X": ("X_BRACKET", "STRONG_RBRACKET")}  # Ⓧ is X[!]
_AP_TERMINALS = ("AP", "QUOTED_AP")


def _as_int_list(ids: Any) -> list[int]:
    if hasattr(ids, "detach"):  # a torch tensor, without importing torch
        ids = ids.detach().cpu().numpy()
    arr = np.asarray(ids)
    if arr.ndim != 1:
        raise FormulaError(f"expected a 1-D sequence of token ids, got shape {arr.shape}")
    return [int(i) for i in arr]


class LTLTokenizer:
    """Token vocabulary for LTL formulas over the propositions ``aps``.

    Ids: ``<pad>`` 0, ``<sos>`` 1, ``<eos>`` 2, then the operators in
    :data:`OPERATOR_SPELLINGS` order, then one token per proposition in the order given.
    A proposition that Spot's scanner would not read as one name (``Fridge``, ``true``,
    ``a b``) is spelled double-quoted and maps to the grammar's ``QUOTED_AP`` terminal.

    Round trips: ``decode(encode(f)) == parse(f)``; for any id sequence ``ids`` the constraint
    accepts, ``encode(decode_text(ids)) == ids`` (token for token) and
    ``decode(encode(decode(ids))) == decode(ids)``.
    """

    pad_id = 0
    sos_id = 1
    eos_id = 2

    def __init__(self, aps: Iterable[str]) -> None:
        self.aps: tuple[str, ...] = tuple(aps) if not isinstance(aps, str) else (aps,)
        for ap in self.aps:
            if not isinstance(ap, str) or not ap:
                raise ConfigError(f"atomic propositions must be non-empty strings, got {ap!r}")
        if len(set(self.aps)) != len(self.aps):
            dup = sorted({a for a in self.aps if self.aps.count(a) > 1})
            raise ConfigError(f"duplicate atomic propositions: {', '.join(dup)}")
        spellings = list(SPECIAL_TOKENS) + list(OPERATOR_SPELLINGS.values())
        terminals: list[str | None] = [None] * 3 + list(OPERATOR_SPELLINGS)
        with warnings.catch_warnings():  # "Fridge is read as F ridge": that is the test
            warnings.simplefilter("ignore")  # (one context for all: entering one costs 10 us)
            plain = [self._plain_ap(ap) for ap in self.aps]
        for ap, is_plain in zip(self.aps, plain, strict=True):
            spell, term = (ap, "AP") if is_plain else self._spell_ap(ap, tokenize)
            spellings.append(spell)
            terminals.append(term)
        self.vocab: tuple[str, ...] = tuple(spellings)
        self.terminals: tuple[str | None, ...] = tuple(terminals)
        self.token_to_id: dict[str, int] = {s: i for i, s in enumerate(self.vocab)}
        self._op_ids = {t: 3 + k for k, t in enumerate(OPERATOR_SPELLINGS)}
        self._ap_ids = {ap: 3 + len(OPERATOR_SPELLINGS) + k for k, ap in enumerate(self.aps)}

    @staticmethod
    def _plain_ap(ap: str) -> bool:
        """Whether Spot's scanner reads ``ap`` unquoted as that one name (warnings are the
        caller's to silence)."""
        try:
            toks = tokenize(f"( {ap} )")
        except FormulaSyntaxError:
            return False
        return len(toks) == 3 and toks[1].type == "AP" and str(toks[1]) == ap

    @staticmethod
    def _spell_ap(ap: str, tokenize: Any) -> tuple[str, str]:
        """The spelling of ``ap`` that Spot's scanner reads back as that one name."""
        try:
            with warnings.catch_warnings():  # "Fridge is read as F ridge": that is the test
                warnings.simplefilter("ignore")
                toks = tokenize(f"( {ap} )")
            if len(toks) == 3 and toks[1].type == "AP" and str(toks[1]) == ap:
                return ap, "AP"
        except FormulaSyntaxError:
            pass
        quoted = '"' + ap.replace("\\", "\\\\").replace('"', '\\"') + '"'
        toks = tokenize(f"( {quoted} )")
        if len(toks) == 3 and toks[1].type == "QUOTED_AP" and str(toks[1]) == ap:
            return quoted, "QUOTED_AP"
        raise ConfigError(f"atomic proposition {ap!r} cannot be written in Spot's syntax")

    # -- sizes -------------------------------------------------------------------------------
    @property
    def vocab_size(self) -> int:
        """Number of tokens (V)."""
        return len(self.vocab)

    def __len__(self) -> int:
        return len(self.vocab)

    @property
    def ap_ids(self) -> dict[str, int]:
        """Proposition name -> token id."""
        return dict(self._ap_ids)

    def __repr__(self) -> str:
        return f"LTLTokenizer(aps={list(self.aps)!r})"

    def __eq__(self, other: object) -> bool:
        return isinstance(other, LTLTokenizer) and other.aps == self.aps

    def __hash__(self) -> int:
        return hash(self.aps)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready description (checkpoints store it); :meth:`from_dict` inverts it."""
        return {"aps": list(self.aps)}

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> LTLTokenizer:
        """The tokenizer :meth:`to_dict` described."""
        if not isinstance(data, dict) or "aps" not in data:
            raise ConfigError("a tokenizer description needs an 'aps' list")
        return cls(data["aps"])

    # -- encoding ----------------------------------------------------------------------------
    def encode(self, formula: str | Formula) -> list[int]:
        """``<sos>`` + tokens of ``formula`` + ``<eos>``.

        A :class:`~ltlkit.formula.Formula` is encoded from its canonical text; a str as
        written (its parentheses and operator order kept), after checking that it parses.
        Raises :class:`FormulaSyntaxError` for text that does not parse and
        :class:`FormulaError` for a proposition or operator outside the vocabulary.
        """
        if isinstance(formula, Formula):
            text = str(formula)
        elif isinstance(formula, str):
            text = formula
            parse(text)
        else:
            raise FormulaError(f"expected an LTL formula (str or Formula), got "
                               f"{type(formula).__name__}")
        ids = [self.sos_id]
        for tok in tokenize(text):
            ids.extend(self._ids_of(tok.type, str(tok), text))
        ids.append(self.eos_id)
        return ids

    def _ids_of(self, terminal: str, value: str, text: str) -> list[int]:
        if terminal in _AP_TERMINALS:
            if value not in self._ap_ids:
                raise FormulaError(f"proposition {value!r} in {text!r} is not in the "
                                   f"vocabulary ({', '.join(self.aps) or 'no propositions'})")
            return [self._ap_ids[value]]
        if terminal in self._op_ids:
            return [self._op_ids[terminal]]
        if terminal in _REWRITE:
            return [self._op_ids[t] for t in _REWRITE[terminal]]
        raise FormulaError(f"{value!r} in {text!r} is outside the decoding vocabulary "
                           "(bounded operators X[n], F[n:m], G[n:m] and a=0 / a=1 are not "
                           "tokens)")

    def encode_batch(self, formulas: Sequence[str | Formula], *,
                     length: int | None = None) -> np.ndarray:
        """Encoded formulas right-padded with ``<pad>``: int64 array (B, L).

        ``L`` is ``length`` if given (a longer encoding raises FormulaError), else the
        longest encoding.
        """
        rows = [self.encode(f) for f in formulas]
        width = max([len(r) for r in rows] + [0]) if length is None else length
        out = np.full((len(rows), width), self.pad_id, dtype=np.int64)  # (B, L)
        for b, row in enumerate(rows):
            if len(row) > width:
                raise FormulaError(f"formula {b} needs {len(row)} tokens, more than "
                                   f"length={width}")
            out[b, :len(row)] = row
        return out

    # -- decoding ----------------------------------------------------------------------------
    def tokens(self, ids: Any) -> list[str]:
        """The spellings of ``ids`` (any ids, specials included)."""
        seq = _as_int_list(ids)
        bad = [i for i in seq if not 0 <= i < len(self.vocab)]
        if bad:
            raise FormulaError(f"token id {bad[0]} is outside the vocabulary (V={len(self)})")
        return [self.vocab[i] for i in seq]

    def formula_ids(self, ids: Any) -> list[int]:
        """The formula part of ``ids``: an optional leading ``<sos>`` dropped, cut at the
        first ``<eos>`` (which, if present, may only be followed by ``<pad>``)."""
        seq = _as_int_list(ids)
        if seq and seq[0] == self.sos_id:
            seq = seq[1:]
        if self.eos_id in seq:
            cut = seq.index(self.eos_id)
            if any(i != self.pad_id for i in seq[cut + 1:]):
                raise FormulaError(f"only <pad> may follow <eos>, got ids {seq[cut + 1:]}")
            seq = seq[:cut]
        for pos, i in enumerate(seq):
            if not 0 <= i < len(self.vocab):
                raise FormulaError(f"token id {i} at formula position {pos} is outside the "
                                   f"vocabulary (V={len(self.vocab)})")
            if i in (self.pad_id, self.sos_id, self.eos_id):
                raise FormulaError(f"unexpected token {self.vocab[i]} at formula position {pos}")
        return seq

    def decode_text(self, ids: Any) -> str:
        """The formula text of ``ids``: its tokens joined by single spaces."""
        return " ".join(self.vocab[i] for i in self.formula_ids(ids))

    def decode(self, ids: Any) -> Formula:
        """The :class:`~ltlkit.formula.Formula` that ``ids`` spell (see :meth:`formula_ids`).

        Raises :class:`FormulaSyntaxError` if the tokens do not form a formula.
        """
        return parse(self.decode_text(ids))

    def decode_batch(self, ids: Any, *, errors: Literal["raise", "none"] = "raise"
                     ) -> list[Formula | None]:
        """:meth:`decode` for each row of ``ids`` (B, L); ``errors="none"`` gives ``None``
        for rows that do not decode instead of raising."""
        if errors not in ("raise", "none"):
            raise ConfigError(f"errors must be 'raise' or 'none', got {errors!r}")
        if hasattr(ids, "detach"):
            ids = ids.detach().cpu().numpy()
        out: list[Formula | None] = []
        for row in np.asarray(ids):
            try:
                out.append(self.decode(row))
            except (FormulaError, FormulaSyntaxError):
                if errors == "raise":
                    raise
                out.append(None)
        return out
