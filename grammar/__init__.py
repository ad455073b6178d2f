"""ltlkit.grammar: the Lark LTL grammar (``ltl.lark``), its parser, AST and printer, the LTL
tokenizer and the grammar-constrained decoding constraint.

Names load on first use (``_EXPORTS``), so importing the package costs nothing until a name
is touched; torch is only ever imported by ``ltlkit.grammar.decoding``.
"""
from __future__ import annotations

from ltlkit._lazy import lazy_exports

# public name -> module of ltlkit.grammar that defines it
_EXPORTS = {
    # AST (grammar/ast.py)
    "Node": "ast", "Const": "ast", "Atom": "ast", "Unary": "ast", "Binary": "ast",
    "NextN": "ast", "Bounded": "ast", "walk": "ast", "atoms": "ast", "children": "ast",
    # lexer and parser (grammar/lexer.py, grammar/parser.py)
    "LtlWarning": "lexer", "SpotLexer": "lexer", "tokenize": "lexer",
    "parse_node": "parser", "parse_with_warnings": "parser", "lalr_parser": "parser",
    "grammar_text": "parser",
    # printer (grammar/printer.py)
    "to_text": "printer", "quote_ap": "printer", "CANONICAL": "printer",
    # decoding side (grammar/tokenizer.py, grammar/constraint.py)
    "LTLTokenizer": "tokenizer", "GrammarConstraint": "constraint", "DecodeState": "constraint",
}

__all__ = [
    "CANONICAL",
    "Atom",
    "Binary",
    "Bounded",
    "Const",
    "DecodeState",
    "GrammarConstraint",
    "LTLTokenizer",
    "LtlWarning",
    "NextN",
    "Node",
    "SpotLexer",
    "Unary",
    "atoms",
    "children",
    "grammar_text",
    "lalr_parser",
    "parse_node",
    "parse_with_warnings",
    "quote_ap",
    "to_text",
    "tokenize",
    "walk",
]


__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS, __all__,
                                   prefix="ltlkit.grammar.")


# decoding helpers (grammar/constraint.py, grammar/decoding.py; torch loads on first use)
_EXPORTS.update({"Unconstrained": "constraint", "greedy_decode": "decoding",
                 "sample_decode": "decoding", "beam_search": "decoding",
                 "LTLLogitsProcessor": "decoding"})
__all__ += ["LTLLogitsProcessor", "Unconstrained", "beam_search", "greedy_decode",
            "sample_decode"]
