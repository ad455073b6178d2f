"""Formula: parse, canonical text, APs, Spot bridge, equivalence, implication, classes."""
from __future__ import annotations

import dataclasses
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
