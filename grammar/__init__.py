"""ltlkit.grammar: the Lark LTL grammar (``ltl.lark``), its parser, AST and printer, the LTL
tokenizer and the grammar-constrained decoding constraint."""
