"""``ltlkit parse``: canonical form, APs, class, warnings, notes; exit 2 on a syntax error."""
from __future__ import annotations

import json

import pytest

from ltlkit.cli import main


def test_parse_prints_canonical_form_aps_and_class(capsys):
    assert main(["parse", "G(a->Fb)"]) == 0
    out = capsys.readouterr().out.splitlines()
    assert out[0].split() == ["formula:", "G(a", "->", "F", "b)"]
    assert "aps:      a, b" in out
    assert "class:    recurrence" in out
    assert not any(line.startswith("note:") for line in out)


def test_parse_json(capsys):
    assert main(["parse", "--json", "X[!] door U Fridge"]) == 0
    info = json.loads(capsys.readouterr().out)
    assert info["formula"] == "X[!] door U F ridge"
    assert info["aps"] == ["door", "ridge"]
    assert info["class"] == "guarantee"
    assert "reactivity" in info["classes"]
    assert len(info["warnings"]) == 1 and "Fridge" in info["warnings"][0]
    assert any("weak next" in note for note in info["notes"])


def test_parse_shows_warning_and_next_note(capsys):
    assert main(["parse", "G(Fridge -> X a)"]) == 0
    out = capsys.readouterr().out
    assert "warning:  'Fridge' is read as 'F ridge'" in out
    assert "note:     under finite-trace semantics X is the weak next" in out


@pytest.mark.parametrize("text, fragment", [
    ("a & (b", "expected ')'"), ("   ", "empty formula"), ("a b", "unexpected atomic"),
    ("F[2]a", "take two bounds"),
])
def test_parse_syntax_error_exits_2_with_caret(capsys, text, fragment):
    assert main(["parse", text]) == 2
    captured = capsys.readouterr()
    assert captured.out == ""
    assert captured.err.startswith("ltlkit: error: ")
    assert fragment in captured.err
    assert captured.err.rstrip().endswith("^")


def test_parse_debug_reraises():
    from ltlkit.errors import FormulaSyntaxError
    with pytest.raises(FormulaSyntaxError):
        main(["--debug", "parse", "a &"])


@pytest.mark.parametrize("content, code, words", [
    ("G(a -> F b)\n", 0, "formula:  G(a -> F b)"),
    ("\ufeffF done\n", 0, "formula:  F done"),        # a BOM is not part of the formula
    ("", 2, "f.ltl: empty formula file"),
    ("  \n\n", 2, "f.ltl: empty formula file"),
    (None, 2, "f.ltl: cannot read formula file"),
    ("a &\n", 2, "unexpected end"),
])
def test_parse_reads_an_at_file(tmp_path, capsys, content, code, words):
    path = tmp_path / "f.ltl"
    if content is not None:
        path.write_text(content, encoding="utf-8")
    assert main(["parse", f"@{path}"]) == code
    captured = capsys.readouterr()
    assert words in (captured.out if code == 0 else captured.err)
