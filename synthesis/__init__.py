"""ltlkit.synthesis: product-automaton planning, OSQP/CasADi smoothers and verify-and-repair."""
