"""The LTL grammar against Spot, the oracle: round trips, differential acceptance, fuzzing,
precedence, lexing of fused operators, printer quoting and the bad-input messages."""
from __future__ import annotations

import random
import re
import warnings

import pytest
import spot
import spot.gen as sg
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from ltlkit._spot.formulas import node_to_spot
from ltlkit.errors import FormulaSyntaxError
from ltlkit.grammar import ast
from ltlkit.grammar.lexer import LtlWarning, tokenize
from ltlkit.grammar.parser import lalr_parser, parse_node, parse_with_warnings
from ltlkit.grammar.printer import CANONICAL, quote_ap, to_text

_LBT_WORD = re.compile(r"[ \t\n\r]*([a-zA-Z._][a-zA-Z0-9._]*)[ \t\n\r]*")


def spot_reading(text: str):
    """What spot.formula makes of ``text`` in ltlkit's language, or None if Spot rejects it.

    Spot's infix parser with any reported error counts as a rejection (Spot recovers from
    some errors); spot.formula's LBT fallback is honoured for a lone word (``FG``), the one
    LBT input ltlkit accepts.
    """
    parsed = spot.parse_infix_psl(text)
    if not parsed.errors and parsed.f is not None:
        return parsed.f
    word = _LBT_WORD.fullmatch(text)
    if word and len(word.group(1)) >= 2:
        return spot.formula(text)
    return None


def ours(text: str):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", LtlWarning)
        try:
            return parse_node(text)
        except FormulaSyntaxError:
            return None


def assert_same_as_spot(text: str) -> None:
    expected = spot_reading(text)
    node = ours(text)
    assert (node is None) == (expected is None), (text, expected, node)
    if node is not None:
        printed = to_text(node)
        assert spot.formula(printed) == expected, (text, printed, str(expected))
        assert ours(printed) == node, (text, printed)  # printing is stable


# --- round trip over spot.randltl and the DAC patterns ------------------------------------

def _random_formulas() -> list[spot.formula]:
    out = []
    for seed in range(4):
        aps = ["p0", "p1", "p2"] if seed % 2 else ["a", "b_1", "Fridge", "Xa", "x.y", "true1"]
        for size in (5, 15, 30):
            out += list(spot.randltl(aps, 170, seed=seed, tree_size=size, simplify=0))
    return out


def test_round_trip_randltl_and_dac_patterns_in_spot_and_spin_syntax():
    formulas = _random_formulas()
    dac = list(sg.ltl_patterns(sg.LTL_DAC_PATTERNS))
    assert len(formulas) >= 2000 and len(dac) == 55
    ops = {spot.formula(f).kindstr() for f in formulas for f in _subformulas(f)}
    assert {"U", "R", "W", "M", "X", "F", "G", "Xor", "Implies", "Equiv", "And", "Or",
            "Not", "tt", "ff"} <= ops
    checked, disagreements = 0, []
    for i, f in enumerate(formulas + dac):
        for syntax in ("spot", "spin", "full") if i % 4 == 0 else ("spot", "spin"):
            text = f.to_str("spot", True) if syntax == "full" else f.to_str(syntax)
            expected = spot.formula(text)
            node = ours(text)
            checked += 1
            if node is None or spot.formula(to_text(node)) != expected:
                disagreements.append((text, node))
    assert checked >= 2 * (len(formulas) + len(dac))
    assert disagreements == []


def _subformulas(f: spot.formula):
    stack = [f]
    while stack:
        g = stack.pop()
        yield g
        stack.extend(g)


# --- differential acceptance on token soups -----------------------------------------------

_NAMES = ["a", "b", "p0", "Fa", "GFa", "Fridge", "Uab", "FG", "X1", "F0", "true", "false",
          "True", "FALSE", "1", "0", "xor", "xorx", "U", "W", "M", "R", "V", "X", "F", "G",
          "_x", "x.y", ".", '"q r"', '"Fa"', '""', "a_b", "Ma", "Wb", "inf", "to", "t"]
_OPS = ["!", "~", "&", "&&", "/\\", "*", "|", "||", "\\/", "+", "^", "xor", "->", "-->",
        "=>", "<->", "<-->", "<=>", "U", "R", "V", "W", "M", "X", "F", "G", "[]", "<>", "()",
        "X[", "F[", "G[", "]", "!]", "[", "(", ")", "(", ")", "=0", "=1", ":", "..", ",",
        "$", "2", "3", "0", "254", "255", "→", "∧", "¬", "◇", "Ⓧ", "/*c*/"]
_BIN = {"&": ["&", "&&", "/\\", "*", "∧"], "|": ["|", "||", "\\/", "+"],
        "^": ["^", "xor", "⊕"], "->": ["->", "-->", "=>", "→"], "<->": ["<->", "<-->", "<=>"],
        "U": ["U"], "R": ["R", "V"], "W": ["W"], "M": ["M"]}
_UN = ["!", "~", "X", "F", "G", "[]", "<>", "()", "X[!]", "X[2]", "X[0]", "X[3!]", "F[1:3]",
       "F[2..]", "G[0:$]", "F[3,1]", "G[1 to 2!]", "Ⓧ", "¬"]
_GAPS = ["", " ", " ", "\n", "\t"]


def _soup(rng: random.Random) -> str:
    parts = [rng.choice(_NAMES if rng.random() < 0.45 else _OPS)
             for _ in range(rng.randint(1, 9))]
    return "".join((rng.choice(_GAPS) if i else "") + p for i, p in enumerate(parts))


def _shaped(rng: random.Random, depth: int) -> str:
    """A formula-shaped string with random spellings and random (often no) spacing."""
    gap = rng.choice(_GAPS[:4])
    if depth == 0 or rng.random() < 0.25:
        name = rng.choice(_NAMES[:18])
        return name + (rng.choice(["=0", "=1"]) if rng.random() < 0.1 else "")
    r = rng.random()
    if r < 0.35:
        return rng.choice(_UN) + gap + _shaped(rng, depth - 1)
    if r < 0.5:
        return "(" + gap + _shaped(rng, depth - 1) + ")"
    op = rng.choice(list(_BIN))
    return _shaped(rng, depth - 1) + gap + rng.choice(_BIN[op]) + gap + _shaped(rng, depth - 1)


def test_differential_acceptance_on_token_soups():
    rng = random.Random(20261213)
    texts = [_soup(rng) for _ in range(3000)] + [_shaped(rng, rng.randint(1, 5))
                                                  for _ in range(1500)]
    accepted, disagreements = 0, []
    for text in texts:
        expected, node = spot_reading(text), ours(text)
        if (node is None) != (expected is None):
            disagreements.append((text, str(expected), node))
        elif node is not None:
            accepted += 1
            if spot.formula(to_text(node)) != expected:
                disagreements.append((text, str(expected), to_text(node)))
    assert accepted > 1000  # the soups exercise both sides
    assert disagreements == []


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.text(alphabet='aFGXUWRMVbxor!~&|^-<>=()[]01:.$"_ \n', max_size=24))
def test_fuzz_ltl_alphabet_agrees_with_spot(text):
    assert_same_as_spot(text)


@settings(max_examples=300, deadline=None)
@given(st.text(max_size=40))
def test_fuzz_arbitrary_text_raises_only_formula_syntax_error(text):
    try:
        node, _ = parse_with_warnings(text)
    except FormulaSyntaxError as err:
        assert err.line >= 1 and err.column >= 1
        assert "^" in err.get_context()
    else:
        assert parse_with_warnings(to_text(node))[0] == node


# --- precedence, associativity and Spot's lexing ------------------------------------------

@pytest.mark.parametrize("text", [
    "a -> b <-> c", "a <-> b -> c", "a -> b -> c", "a U b U c", "a R b U c", "a U b W c",
    "a M b R c", "a & b | c", "a | b & c", "a ^ b | c", "a | b ^ c", "a ^ b & c",
    "a xor b xor c", "F a U b", "a U F b U c", "!a U b", "X a U b", "a U b & c", "a * b | c",
    "a | b * c", "a * b U c", "a + b & c", "a -> b | c", "a | b -> c", "!a -> b",
    "G a -> F b", "X[2] a U b", "F[1:2] a | b", "a=0 U b=1", "!(a U b) W c",
])
def test_precedence_matches_spot(text):
    assert_same_as_spot(text)


@pytest.mark.parametrize("text, shape", [
    ("a -> b <-> c", "Binary('->', a, Binary('<->', b, c))"),
    ("a U b U c", "Binary('U', a, Binary('U', b, c))"),
    ("a & b & c", "Binary('&', Binary('&', a, b), c)"),
    ("F a U b", "Binary('U', Unary('F', a), b)"),
])
def test_tree_shapes(text, shape):
    a, b, c = ast.Atom("a"), ast.Atom("b"), ast.Atom("c")
    expected = eval(shape, {"Binary": ast.Binary, "Unary": ast.Unary, "a": a, "b": b, "c": c})
    assert parse_node(text) == expected


@pytest.mark.parametrize("text, canonical", [
    ("GFa", "G F a"), ("Uab", "Uab"), ("a Uab", "a U ab"), ("aUb", "aUb"), ("F1a", "F1a"),
    ("FG1", "F G1"), ("Xtrue", "X true"), ("X[]a", "X G a"), ("()a", "X a"),
    ("X[3]a", "X[3] a"), ("F[3..1]a", "F[1:3] a"), ("G[2:$!]a", "G[2:$!] a"),
    ("F[2 to 4] a", "F[2:4] a"), ("X [!] a", "X[!] a"), ("Ⓧa", "X[!] a"), ("a=1", "a"),
    ("a=0", "!a"), ("□◇a", "G F a"), ("a /* c */ & b", "a & b"), ('"a b"', '"a b"'),
    ("FG", '"FG"'), ("xor", '"xor"'), ("True", "true"), ("0", "false"), ('" a"', '"\\ a"'),
])
def test_spot_lexing_and_canonical_text(text, canonical):
    assert to_text(ours(text)) == canonical
    assert_same_as_spot(text)


@pytest.mark.parametrize("text", [
    "X/*c*/a", "a/*x*/Ub", "(a)/*x*/Ub", "X /* */ [2] a", '"a\\"b"', '"\\\\"', "a\r\n&\rb",
    "tRuE & fAlSe", "X[ 2 ]a", "X[ !]a", "F[2:]a", "F[ 2 .. 3 ]a", "F[2to3]a", "F[2:inf]a",
    "F[2..inf!]a", "a\u0305 U b", '"a"\u0305', "X[0000003]a", "X[99999999999999999999]a",
    "p=0Uq=1", "p=0UFXp=1", "aWFb", "a WFb", "(a)xor(b)", "(a)xorb", "a ⟹ b", "a∪b",
    "⬜♢a", "Ⓧ a", "a ↦ b", '""', '"a""b"', 'a"b"', 'X"a"', "F..", "X[2]X[2]", '"/**"',
    '"\\/**"', "  xor  ", "first_match", "Falsex", "XFALSEa", "Xfalsea", "G0a", "1 0",
])
def test_lexing_corner_cases_match_spot(text):
    assert_same_as_spot(text)


def test_surprising_split_warns_and_plain_shorthand_does_not():
    with pytest.warns(LtlWarning, match="'Fridge' is read as 'F ridge'"):
        parse_node("Fridge & GFa")
    with warnings.catch_warnings():
        warnings.simplefilter("error", LtlWarning)
        assert to_text(parse_node("GFa & Xp0 & Fb")) == "G F a & X p0 & F b"
        assert to_text(parse_node('"Fridge"')) == '"Fridge"'


def test_natsgld_annotation_parses():
    text = ("X ( F ( C_StovePot U StovePot ) & G ( C_StovePotKnob U StovePotKnob ) & "
            "F ( StovePotKnob U Stove_On ) )")
    node = parse_node(text)
    assert ast.atoms(node) == ("C_StovePot", "C_StovePotKnob", "StovePot", "StovePotKnob",
                               "Stove_On")
    assert_same_as_spot(text)


@pytest.mark.parametrize("name", ["a", "Fa", "U", "true", "xor", "a b", 'q"r', "a\\b", " x",
                                  "  ", "x ", "/**", "1a", "F1", "first_match", "", "é"])
def test_quote_ap_round_trips_through_spot(name):
    text = quote_ap(name)
    assert ours(text) == ast.Atom(name)
    assert str(spot.formula(text)) == str(spot.formula.ap(name))


# --- the grammar as a contract for the decoder -------------------------------------------

def test_lalr_terminals_and_canonical_spellings():
    parser = lalr_parser()
    assert parser.options.parser == "lalr"
    names = {t.name for t in parser.terminals}
    assert set(CANONICAL) | {"AP", "QUOTED_AP", "NUMBER", "STRONG_X"} == names
    for terminal, text in CANONICAL.items():
        context = {"RBRACKET": "X[1", "STRONG_RBRACKET": "X[1", "SEP": "F[1",
                   "UNBOUNDED": "F[1:", "POST_NEG": "a", "POST_POS": "a", "RPAR": "(a",
                   "U": "a ", "R": "a ", "W": "a ", "M": "a "}.get(terminal, "")
        assert tokenize(context + text)[-1].type == terminal, terminal
    interactive = parser.parse_interactive("")
    assert {"AP", "QUOTED_AP", "NOT", "LPAR", "X_BRACKET"} <= set(interactive.accepts())


# --- bad inputs ---------------------------------------------------------------------------

BAD_INPUTS = [
    ("empty formula", ["", "   ", "\n\t", "/* only a comment */"]),
    ("unexpected end of formula", ["a &", "G", "a U", "!", "X[2]", "F[1:2]", "X[!]", "()"]),
    ("expected ')'", ["(a", "((a & b)"]),
    ("unexpected ')'", ["a)", "a & )", "(a))"]),
    ("unexpected atomic proposition 'b'", ["a b", "(a) b", "X a b"]),
    ("unexpected '=0'", ["a=0=0", "(a)=0", "1=0"]),
    ("F[n:m] and G[n:m] take two bounds", ["F[2]a", "G[3] b"]),
    ("X[n] takes a single number", ["X[1:2]a"]),
    ("exceeds the maximum supported repetition (254)",
     ["X[255]a", "F[1:999]a", "X[99999999999999999999999]a"]),
    ("PSL braces", ["{a}", "{a;b}|->c", "a & {b}!"]),
    ("not supported", ["a;b", "a[*]", "a |-> b", "a ##1 b", "first_match(a)", "a:b"]),
    ("invalid character", ["a # b", "a @ b", "a\fb", "a\x00", "a = b", "F[a]b"]),
    ("unclosed string", ['"abc', 'a & "b']),
    ("unclosed comment", ["a /* b", "/**/a", "a /* /* */"]),
]


@pytest.mark.parametrize("fragment, texts", BAD_INPUTS)
def test_bad_inputs_have_clear_messages(fragment, texts):
    for text in texts:
        # Spot rejects them too, except PSL braces: Spot's, outside ltlkit's LTL subset
        assert (spot_reading(text) is None) != (fragment == "PSL braces"), text
        with pytest.raises(FormulaSyntaxError, match=re.escape(fragment)):
            parse_node(text)


def test_error_position_expected_words_and_caret():
    with pytest.raises(FormulaSyntaxError) as info:
        parse_node("G(a ->\n   & b)")
    err = info.value
    assert (err.line, err.column) == (2, 4)
    assert any("operand" in word for word in err.expected)
    assert err.get_context().splitlines() == ["   & b)", "   ^"]
    assert isinstance(err, ValueError)


# --- the AST ------------------------------------------------------------------------------

_A = ast.Atom("a")


@pytest.mark.parametrize("build, fragment", [
    (lambda: ast.Unary("Y", _A), "unknown unary operator 'Y'"),
    (lambda: ast.Binary("&&", _A, _A), "unknown binary operator '&&'"),
    (lambda: ast.Binary("&", _A, "b"), "right operand of & must be an LTL node"),
    (lambda: ast.NextN(255, _A), r"must be an integer in 0\.\.254"),
    (lambda: ast.NextN(-1, _A), "X\\[n\\]: n must be an integer"),
    (lambda: ast.NextN(2, _A, strong=1), "strong must be a bool"),
    (lambda: ast.Bounded("X", 1, 2, _A), "bounded operator must be F or G"),
    (lambda: ast.Bounded("F", 3, 1, _A), "hi must be >= lo"),
    (lambda: ast.Atom("a\nb"), "cannot contain line breaks"),
    (lambda: ast.Atom(3), "Atom name must be a str"),
    (lambda: ast.Const(1), "Const value must be a bool"),
])
def test_ast_validates_its_fields(build, fragment):
    from ltlkit.errors import FormulaError
    with pytest.raises(FormulaError, match=fragment):
        build()


def test_deep_formulas_parse_print_compare_and_hash():
    for text in ["!" * 3000 + "a", " & ".join(["a"] * 3000), "a U " * 2000 + "b",
                 "(" * 2000 + "a" + ")" * 2000]:
        node = parse_node(text)
        again = parse_node(to_text(node))
        assert again == node and hash(again) == hash(node)
    assert parse_node("a U " * 2000 + "b") != parse_node("a U " * 1999 + "c")


def test_ast_helpers():
    node = parse_node("G(a -> F[1:2] b) & X[!] c")
    assert ast.atoms(node) == ("a", "b", "c")
    assert ast.is_temporal(node) and not ast.is_temporal(parse_node("a & !b"))
    assert [type(n).__name__ for n in ast.walk(node)][:3] == ["Binary", "Unary", "Binary"]
    assert ast.children(node)[1] == ast.Unary("X[!]", ast.Atom("c"))


_names = st.sampled_from(["a", "b", "Fa", "U", "true", "x y", 'q"', "a\\", " s", "/**", "p0"])
_counts = st.integers(0, 4)
_nodes = st.recursive(
    st.one_of(st.builds(ast.Atom, _names), st.builds(ast.Const, st.booleans())),
    lambda inner: st.one_of(
        st.builds(ast.Unary, st.sampled_from(ast.UNARY_OPS), inner),
        st.builds(ast.Binary, st.sampled_from(ast.BINARY_OPS), inner, inner),
        st.builds(ast.NextN, _counts, inner, st.booleans()),
        st.builds(lambda op, lo, span, arg, strong: ast.Bounded(
            op, lo, None if span < 0 else lo + span, arg, strong),
            st.sampled_from(["F", "G"]), _counts, st.integers(-1, 3), inner, st.booleans()),
    ), max_leaves=12)


@settings(max_examples=300, deadline=None)
@given(_nodes)
def test_printer_text_is_what_spot_builds_from_the_tree(node):
    text = to_text(node)
    assert spot.formula(text) == node_to_spot(node), text
    assert parse_node(text) == node
