"""Loader for the Lang2LTL symbolic NL->LTL pairs (prefix notation -> ltlkit.parse)."""
from __future__ import annotations

import pytest

from ltlkit.errors import DataError
from ltlkit.formula import parse
from ltlkit.neural.data.nl2ltl import load_nl2ltl, prefix_to_infix


@pytest.mark.parametrize("prefix, infix", [
    ("F a", "F a"),
    ("& F a F b", "F a & F b"),
    ("G i a F b", "G(a -> F b)"),
    ("U ! a b", "!a U b"),
    ("M a | ! a G | a G ! a", "a M (!a | G(a | G !a))"),
    ("e a X b", "a <-> X b"),
])
def test_prefix_to_infix(prefix, infix):
    assert parse(prefix_to_infix(prefix)).equivalent(infix)


@pytest.mark.parametrize("bad, message", [
    ("& a", "ends early"), ("a b", "left over"), ("F ?", "unexpected token"), ("", "ends early"),
])
def test_prefix_errors(bad, message):
    with pytest.raises(DataError, match=message):
        prefix_to_infix(bad)


def test_real_file_parses_completely(shared_dir):
    root = shared_dir / "nl2ltl"
    if not root.is_dir():
        pytest.skip(f"{root} not found")
    pairs, report = load_nl2ltl(root)
    assert report.rows_read == 1156 and report.parsed == 1156 and not report.failed
    first = pairs[0]
    assert first.utterance == "visit a" and first.formula.equivalent("F a")
    assert first.props == ("a",) and first.pattern_type == "visit"
    assert len({str(p.formula) for p in pairs}) <= 47


def test_bad_rows_are_reported(tmp_path):
    path = tmp_path / "pairs.csv"
    path.write_text("pattern_type,props,utterance,ltl_formula\n"
                    "visit,['a'],go to a,F a\n"
                    "visit,['a'],broken,& a\n"
                    "visit,['a'],,F a\n")
    pairs, report = load_nl2ltl(path)
    assert [p.utterance for p in pairs] == ["go to a"]
    assert [r for r, _ in report.failed] == [2, 3]
    assert "ends early" in report.failed[0][1]


def test_bad_files(tmp_path):
    (tmp_path / "x.csv").write_text("a,b\n1,2\n")
    with pytest.raises(DataError, match="header must start with"):
        load_nl2ltl(tmp_path)
    with pytest.raises(DataError, match="not found"):
        load_nl2ltl(tmp_path / "missing.csv")
    empty = tmp_path / "empty"
    empty.mkdir()
    with pytest.raises(DataError, match="no CSV"):
        load_nl2ltl(empty)
