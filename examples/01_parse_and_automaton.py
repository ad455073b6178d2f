"""Example 1: parse an LTL formula and draw the automaton that checks it.

ltlkit reads formulas in Spot's syntax with its own Lark grammar, so a typo gets a caret
message instead of a wrong formula, and Spot's surprising lexing (``Fridge`` is ``F ridge``)
comes with a warning. The monitor then runs a deterministic automaton: here we print it and
draw it.
"""
import warnings

import matplotlib.pyplot as plt
from _common import OUT

import ltlkit
from ltlkit.automaton import automaton

# 1. Parse: canonical text, propositions, and the class in the Manna-Pnueli hierarchy.
spec = ltlkit.parse("F (onion & F cutting_board) & G !stove")
print(f"formula  {spec}\naps      {', '.join(spec.aps)}\nclass    {spec.classification}")

# 2. Formulas are values: combine them, negate them, ask Spot about them.
safe = ltlkit.parse("G !stove")
print("spec implies G !stove:", spec.implies(safe))
print("negation:", spec.negate())

# 3. A syntax error names the line, column and what was expected, with a caret.
try:
    ltlkit.parse("F (onion & ) | G !stove")
except ltlkit.FormulaSyntaxError as exc:
    print(f"syntax error at column {exc.column}:\n{exc.get_context()}")

# 4. Spot lexes "Fridge" as F(ridge): ltlkit agrees with Spot and warns.
with warnings.catch_warnings(record=True) as caught:
    warnings.simplefilter("always")
    print("Fridge parses as", ltlkit.parse("Fridge"))
print("warning:", caught[0].message if caught else "none")

# 5. The automata: the LTLf DFA of `finite` semantics, and a Büchi automaton for comparison.
dfa = automaton(spec, "finite")
buchi = automaton("G F bowl", "buchi")
print(dfa)
fig, axes = plt.subplots(1, 2, figsize=(12, 6), constrained_layout=True)
dfa.draw(axes[0])
buchi.draw(axes[1])
fig.savefig(OUT / "01_parse_and_automaton.png", dpi=110)
print("plot:", OUT / "01_parse_and_automaton.png")
