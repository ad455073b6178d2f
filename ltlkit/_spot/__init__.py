"""The only place in ltlkit that imports Spot (``spottl``, module ``spot``).

Spot's quirks stay here: ``formulas`` holds formula-level calls (parse, print, equivalence,
classification, conversion to and from ltlkit's AST), ``automata`` the translations to Büchi,
monitor and LTLf automata and their export to explicit tables. A test checks that no other
module imports ``spot``.
"""
