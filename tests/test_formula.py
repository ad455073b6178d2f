"""Formula: parse, canonical text, APs, Spot bridge, equivalence, implication, classes."""
from __future__ import annotations

import dataclasses
import json
import warnings

import pytest
import spot

from ltlkit.errors import FormulaError, FormulaSyntaxError
from ltlkit.formula import Formula, LtlWarning, parse
from ltlkit.grammar import ast


def test_parse_gives_canonical_text_and_sorted_aps():
    f = parse("G (request  ->  F grant)")
    assert str(f) == f.text == "G(request -> F grant)"
    assert f.aps == ("grant", "request")
    assert isinstance(f.node, ast.Unary) and f.node.op == "G"


def test_natsgld_annotation():
    f = parse("X ( F ( C_StovePot U StovePot ) & G ( C_StovePotKnob U StovePotKnob ) & "
              "F ( StovePotKnob U Stove_On ) )")
    assert str(f) == ("X(F(C_StovePot U StovePot) & G(C_StovePotKnob U StovePotKnob) & "
                      "F(StovePotKnob U Stove_On))")
    assert "Stove_On" in f.aps and len(f.aps) == 5


def test_formula_is_frozen_hashable_and_compares_by_tree():
    f, g = parse("a & b"), parse("(a)&&b")
    assert f == g and hash(f) == hash(g) and len({f, g}) == 1
    assert parse("b & a") != f  # same meaning, different tree
    with pytest.raises(dataclasses.FrozenInstanceError):
        f.node = ast.Atom("c")  # type: ignore[misc]


@pytest.mark.parametrize("bad", [None, 3, ["a"], ast.Atom])
def test_formula_rejects_non_nodes(bad):
    with pytest.raises(FormulaError, match="must be an AST node"):
        Formula(bad)  # type: ignore[arg-type]


def test_coerce():
    f = parse("F a")
    assert Formula.coerce(f) is f
    assert Formula.coerce("F a") == f
    assert Formula.coerce(ast.Unary("F", ast.Atom("a"))) == f
    assert repr(f) == "Formula('F a')"
    with pytest.raises(FormulaError, match="expected an LTL formula"):
        Formula.coerce(42)  # type: ignore[arg-type]
    with pytest.raises(FormulaSyntaxError, match="unexpected end of formula"):
        Formula.coerce("F")


def test_to_spot_and_from_spot_round_trip():
    f = parse("G(a -> X[!] b) & F[1:3] c")
    sf = f.to_spot()
    assert sf == spot.formula("G(a -> X[!]b) & F[1:3]c")
    back = Formula.from_spot(sf)
    assert back.to_spot() == sf
    assert Formula.from_spot(spot.formula("GFp0")).aps == ("p0",)
    with warnings.catch_warnings():
        warnings.simplefilter("error", LtlWarning)  # Spot prints F(ridge) as Fridge
        assert str(Formula.from_spot(spot.formula("F ridge"))) == "F ridge"
        assert str(Formula.from_spot("Fridge")) == "F ridge"
    assert parse("a M b").to_spot_text("spin") == "b U (a && b)"  # Spin has no M
    assert parse("G F a").to_spot_text() == "GFa"
    with pytest.raises(FormulaError, match="syntax must be"):
        f.to_spot_text("latex")


def test_equivalent_and_implies_infinite_and_finite():
    assert parse("!(a U b)").equivalent("!a R !b")
    assert not parse("F a").equivalent("G a")
    assert parse("G a").implies("F a")
    assert not parse("F a").implies("G a")
    # weak next: under finite semantics X a holds at the last step, so X a does not imply F a
    assert parse("X a").implies("F a", semantics="infinite")
    assert not parse("X a").implies("F a", semantics="finite")
    assert parse("X[!] a").implies("F a", semantics="finite")
    assert parse("X a").equivalent("!X[!] !a", semantics="finite")
    with pytest.raises(ValueError, match="semantics"):
        parse("a").equivalent("a", semantics="lasso")  # type: ignore[arg-type]


def test_finite_semantics_with_an_ap_named_alive():
    assert parse("F alive").equivalent("F alive", semantics="finite")
    assert not parse("G alive").equivalent("true", semantics="finite")


@pytest.mark.parametrize("text, cls", [
    ("a & X b", "safety guarantee"), ("G a", "safety"), ("F a", "guarantee"),
    ("a U b", "guarantee"), ("G a | F b", "obligation"), ("F G a", "persistence"),
    ("G F a", "recurrence"), ("G(a -> F b)", "recurrence"), ("G F a | F G b", "reactivity"),
])
def test_classification_as_spot_reports_it(text, cls):
    f = parse(text)
    assert f.classification == cls
    assert f.classes[-1] == "reactivity"
    assert cls.split()[0] in f.classes


def test_operators_build_formulas():
    a, b = parse("a"), parse("b")
    assert str(a & b) == "a & b"
    assert str(a | "F c") == "a | F c"
    assert str("F c" & a) == "F c & a"
    assert str(~(a | b)) == "!(a | b)"
    assert (~~a) == a
    assert a.negate().negate() == a
    assert str(a.implies_formula(b)) == "a -> b"
    assert (a & b).equivalent(parse("b & a"))


def test_parse_warns_on_surprising_split_and_keeps_the_note():
    with pytest.warns(LtlWarning, match="Fridge"):
        f = parse("G !Fridge_Open")
    assert f.aps == ("ridge_Open",)
    assert f.warnings and "double quotes" in f.warnings[0]
    with warnings.catch_warnings():
        warnings.simplefilter("error", LtlWarning)
        assert parse('G !"Fridge_Open"').aps == ("Fridge_Open",)
        assert parse("GFa").warnings == ()


def test_has_next():
    assert parse("a U X b").has_next and parse("F[0:2] a").has_next
    assert not parse("G(a -> F b)").has_next


@pytest.mark.parametrize("bad, fragment", [
    ("", "empty formula"), ("a &&", "unexpected end of formula"), ("a b", "unexpected"),
    ("G(a", r"expected '\)'"), ("{a}", "PSL braces"),
])
def test_parse_errors(bad, fragment):
    with pytest.raises(FormulaSyntaxError, match=fragment):
        parse(bad)


def test_parse_rejects_non_text():
    with pytest.raises(FormulaError, match="expected LTL text"):
        parse(b"G a")  # type: ignore[arg-type]


def test_formula_pickles_and_copies():
    import copy
    import pickle
    f = parse('G(a -> F[1:3!] "x y") & X[2] b')
    g = pickle.loads(pickle.dumps(f))  # DataLoader workers pickle samples holding formulas
    assert g == f and hash(g) == hash(f) and str(g) == str(f)
    assert copy.deepcopy(f.node) == f.node


# -- bounded work: parse limits, classification limits ----------------------------------------

def _nested_until(n: int) -> str:
    return "(b U " * n + "a" + ")" * n


OVER_LIMIT = [  # (message naming the limit, over-limit text)
    (r"text too long: 18,001 characters \(limit MAX_TEXT_LENGTH = 10,000\)", _nested_until(3000)),
    (r"text too long: 10,001 characters", "a" * 10_001),
    (r"too large: 5,001 syntax-tree nodes \(limit MAX_NODES = 5,000\)", "a&" * 2500 + "a"),
    (r"nested too deeply: 1,001 levels of operators \(limit MAX_DEPTH = 1,000\)",
     "!" * 1001 + "a"),
    (r"nested too deeply: 1,001 levels", _nested_until(1001)),
    (r"nested too deeply: 1,201 levels",  # & and | alternate: every one is a level
     "a & " * 10 + "(b | c & " * 600 + "d" + ")" * 600),
]


@pytest.mark.parametrize("message, text", OVER_LIMIT)
def test_parse_refuses_formulas_over_the_limits(message, text):
    with pytest.raises(FormulaError, match=message):
        parse(text)


def test_parse_accepts_formulas_at_the_limits():
    from ltlkit.formula import MAX_DEPTH, MAX_NODES

    assert len(parse("!" * MAX_DEPTH + "a").aps) == 1
    assert len(parse("a&" * ((MAX_NODES - 1) // 2) + "a").aps) == 1
    deep = parse(_nested_until(MAX_DEPTH))
    assert deep.aps == ("a", "b") and deep.to_spot() == spot.formula(_nested_until(MAX_DEPTH))
    wide = parse(" & ".join(f"p{i}" for i in range(1200)))  # one n-ary level, as in Spot
    assert len(wide.aps) == 1200


def test_long_conjunctions_reach_spot_as_one_n_ary_node():
    text = " & ".join(f"p{i}" for i in range(1200))  # quadratic when built link by link
    f = parse(text)
    assert f.to_spot() == spot.formula(text)
    assert f.to_spot_text() == str(spot.formula(text))
    mixed = "a & (b | c | d) & e | f & g"
    assert parse(mixed).to_spot() == spot.formula(mixed)


def test_spot_is_never_handed_text_that_could_crash_it():
    """Spot's recursive parser segfaults on ~30,000 nested operators; a subprocess so that a
    regression fails this test instead of killing the test run."""
    import subprocess
    import sys

    code = ("from ltlkit.errors import FormulaError\nfrom ltlkit.monitor import Monitor\n"
            "try:\n    Monitor('X' * 40000 + ' a')\nexcept FormulaError as exc:\n"
            "    print(exc)\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         timeout=120, check=False)
    assert out.returncode == 0 and "MAX_TEXT_LENGTH" in out.stdout, out.stderr[-500:]


def test_classification_over_the_size_limit_is_a_translation_error():
    from ltlkit.errors import TranslationError

    deep = parse(_nested_until(300))  # 601 nodes > MAX_LENGTH = 400
    with pytest.raises(TranslationError, match=r"too large to classify \(601 > 400 nodes"):
        _ = deep.classification
    with pytest.raises(TranslationError, match="MAX_LENGTH"):
        _ = deep.classes


def test_classification_over_the_time_limit_is_a_translation_error(monkeypatch):
    from ltlkit._spot import formulas
    from ltlkit.errors import TranslationError

    monkeypatch.setattr(formulas, "TIME_LIMIT", 0.3)
    hard = parse(" & ".join(f"F q{i}" for i in range(13)))  # Spot needs 2^13 states
    with pytest.raises(TranslationError, match=r"classify the formula within 0\.3 s"):
        _ = hard.classification


def test_classes_match_spot_over_random_formulas():
    for f in spot.randltl(["a", "b", "c"], 150, seed=11, tree_size=(4, 16)):
        want = tuple({"G": "guarantee", "S": "safety", "O": "obligation", "P": "persistence",
                      "R": "recurrence", "T": "reactivity"}[c]
                     for c in str(spot.mp_class(f, "w")))
        got = Formula.from_spot(f)
        assert got.classes == want, str(f)
        assert got.classification == {"B": "safety guarantee", "S": "safety",
                                      "G": "guarantee", "O": "obligation",
                                      "P": "persistence", "R": "recurrence",
                                      "T": "reactivity"}[spot.mp_class(f)], str(f)


def test_cli_parse_reports_the_limit_it_hit(capsys, tmp_path):
    from ltlkit.cli import main

    path = tmp_path / "deep.ltl"
    path.write_text(_nested_until(1000))  # parses; too large for Spot to classify
    assert main(["parse", f"@{path}", "--json"]) == 0
    info = json.loads(capsys.readouterr().out)
    assert info["class"] is None and info["classes"] == [] and info["aps"] == ["a", "b"]
    assert any("class not computed" in n and "MAX_LENGTH" in n for n in info["notes"])
    assert main(["parse", f"@{path}"]) == 0
    assert "class:    not computed" in capsys.readouterr().out
    path.write_text(_nested_until(3000))
    assert main(["parse", f"@{path}"]) == 2
    assert "MAX_TEXT_LENGTH" in capsys.readouterr().err
    assert main(["parse", "!" * 1001 + "a"]) == 2
    assert "MAX_DEPTH = 1,000" in capsys.readouterr().err
