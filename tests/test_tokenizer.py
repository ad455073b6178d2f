"""LTLTokenizer: vocabulary, encode/decode round trips, bad input."""
from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

from ltlkit import parse
from ltlkit.errors import ConfigError, FormulaError, FormulaSyntaxError
from ltlkit.grammar import LTLTokenizer
from ltlkit.grammar.tokenizer import OPERATOR_SPELLINGS, SPECIAL_TOKENS

APS = ["a", "b", "pot", "burner_left", "Fridge", "true", "U", "burner left", 'say "hi"']

FORMULAS = [
    "a", "true", "false", "!a", "a & b", "a | b", "a xor b", "a -> b", "a <-> b",
    "a U b", "a R b", "a W b", "a M b", "X a", "X[!] a", "F a", "G a",
    "G(a -> F b)", "(a U b) U pot", "a U (b U pot)", "!(a & !b) | X[!] F G burner_left",
    '"Fridge" & "true" & "U"', '"burner left" W "say \\"hi\\""', "1 | 0", "GF a", "Ⓧ a",
    "a -> b -> (a <-> b)",
]


@pytest.fixture(scope="module")
def tok() -> LTLTokenizer:
    return LTLTokenizer(APS)


def test_vocabulary_layout(tok: LTLTokenizer) -> None:
    assert (tok.pad_id, tok.sos_id, tok.eos_id) == (0, 1, 2)
    assert tok.vocab[:3] == SPECIAL_TOKENS
    assert tok.vocab_size == len(tok) == 3 + len(OPERATOR_SPELLINGS) + len(APS)
    assert len(set(tok.vocab)) == tok.vocab_size
    assert tok.vocab[tok.ap_ids["pot"]] == "pot"


@pytest.mark.parametrize(("ap", "spelling", "terminal"), [
    ("pot", "pot", "AP"), ("burner_left", "burner_left", "AP"),
    ("Fridge", '"Fridge"', "QUOTED_AP"), ("true", '"true"', "QUOTED_AP"),
    ("U", '"U"', "QUOTED_AP"), ("burner left", '"burner left"', "QUOTED_AP"),
    ('say "hi"', '"say \\"hi\\""', "QUOTED_AP"),
])
def test_ap_spellings(tok: LTLTokenizer, ap: str, spelling: str, terminal: str) -> None:
    i = tok.ap_ids[ap]
    assert (tok.vocab[i], tok.terminals[i]) == (spelling, terminal)


def test_every_operator_spelling_lexes_to_its_terminal() -> None:
    from ltlkit.grammar.lexer import tokenize

    for terminal, spelling in OPERATOR_SPELLINGS.items():
        text = {"X_BRACKET": "X[ !] a", "STRONG_RBRACKET": "X[ !] a", "RPAR": "( a )",
                "LPAR": "( a )"}.get(terminal, f"a {spelling} a" if terminal in (
                    "AND", "OR", "XOR", "IMPLIES", "EQUIV", "U", "R", "W", "M") else
                    f"{spelling} a" if terminal in ("NOT", "X", "F", "G") else spelling)
        assert terminal in [t.type for t in tokenize(text)], (terminal, text)


@pytest.mark.parametrize("text", FORMULAS)
def test_round_trips(tok: LTLTokenizer, text: str) -> None:
    ids = tok.encode(text)
    assert ids[0] == tok.sos_id and ids[-1] == tok.eos_id
    f = tok.decode(ids)
    assert f == parse(text)
    assert tok.encode(tok.decode_text(ids)) == ids  # token for token
    assert tok.decode(tok.encode(f)) == f  # through the canonical text
    assert tok.encode(f) == tok.encode(str(f))


def test_encode_keeps_text_as_written(tok: LTLTokenizer) -> None:
    assert tok.tokens(tok.encode("((a))")) == ["<sos>", "(", "(", "a", ")", ")", "<eos>"]
    assert tok.tokens(tok.encode(parse("((a))"))) == ["<sos>", "a", "<eos>"]


def test_decode_accepts_padding_torch_and_numpy(tok: LTLTokenizer) -> None:
    import torch

    ids = tok.encode("a U b") + [tok.pad_id] * 3
    for form in (ids, np.array(ids), torch.tensor(ids), ids[1:]):
        assert str(tok.decode(form)) == "a U b"


def test_batches(tok: LTLTokenizer) -> None:
    arr = tok.encode_batch(["a", "G(a -> F b)"])
    assert arr.shape == (2, 9) and arr.dtype == np.int64
    assert list(arr[0]) == [1, tok.ap_ids["a"], 2] + [0] * 6
    assert tok.encode_batch(["a"], length=5).shape == (1, 5)
    out = tok.decode_batch(np.array([[*tok.encode("a"), 0, 0], [1, 4, 2, 0, 0]]),
                           errors="none")
    assert str(out[0]) == "a" and out[1] is None
    with pytest.raises(FormulaError, match="needs 9 tokens, more than length=4"):
        tok.encode_batch(["G(a -> F b)"], length=4)


def test_serialization(tok: LTLTokenizer) -> None:
    again = LTLTokenizer.from_dict(tok.to_dict())
    assert again == tok and again.vocab == tok.vocab and hash(again) == hash(tok)


BAD_ENCODE = [
    (FormulaError, "proposition 'zz' .* not in the vocabulary", "a & zz"),
    (FormulaError, "outside the decoding vocabulary", "F[1:3] a"),
    (FormulaError, "outside the decoding vocabulary", "X[2] a"),
    (FormulaError, "outside the decoding vocabulary", "a=0"),
    (FormulaSyntaxError, "unexpected", "a &"),
    (FormulaError, "expected an LTL formula", 42),
]


@pytest.mark.parametrize(("cls", "message", "value"), BAD_ENCODE)
def test_bad_encode(tok: LTLTokenizer, cls: type, message: str, value: object) -> None:
    with pytest.raises(cls, match=message):
        tok.encode(value)  # type: ignore[arg-type]


BAD_DECODE = [
    (FormulaError, "unexpected token <pad> at formula position 1", [1, 3, 0, 22, 2]),
    (FormulaError, "unexpected token <sos> at formula position 0", [1, 1, 22, 2]),
    (FormulaError, "only <pad> may follow <eos>", [1, 22, 2, 22]),
    (FormulaError, "outside the vocabulary", [1, 999, 2]),
    (FormulaError, "1-D", [[1, 22, 2]]),
    (FormulaSyntaxError, "unexpected", [1, 22, 4, 2]),
]


@pytest.mark.parametrize(("cls", "message", "ids"), BAD_DECODE)
def test_bad_decode(tok: LTLTokenizer, cls: type, message: str, ids: list) -> None:
    with pytest.raises(cls, match=message):
        tok.decode(ids)


@pytest.mark.parametrize(("aps", "message"), [
    (["a", "a"], "duplicate atomic propositions: a"),
    (["a", ""], "non-empty strings"),
    ([3], "non-empty strings"),
])
def test_bad_aps(aps: list, message: str) -> None:
    with pytest.raises(ConfigError, match=message):
        LTLTokenizer(aps)


def test_import_grammar_does_not_import_torch() -> None:
    code = ("import sys, ltlkit.grammar as g; g.LTLTokenizer(['a']); g.GrammarConstraint("
            "g.LTLTokenizer(['a']), 8); import ltlkit.grammar.decoding; "
            "print('torch' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True)
    assert out.stdout.strip() == "False"
