"""Automata as plain data: the DFA the finite monitor runs, drawn for teaching."""
from __future__ import annotations

import matplotlib

matplotlib.use("Agg")

import numpy as np

from ltlkit import Monitor
from ltlkit.automaton import automaton


def test_finite_automaton_of_a_sequence():
    aut = automaton("F (onion & F pot) & G !stove")
    assert (aut.states, aut.initial, aut.accepting) == (3, 0, (2,))
    guards = {(e.src, e.dst): e.guard for e in aut.edges}
    assert guards[(1, 2)] == "pot & !stove"
    assert "onion" in guards[(0, 1)]


def test_automaton_agrees_with_the_monitor_on_acceptance():
    text = "F (onion & F pot) & G !stove"
    monitor = Monitor(text, aps=("onion", "pot", "stove"))
    trace = np.array([[1, 0, 0], [0, 1, 0]], dtype=bool)  # onion, then pot
    assert monitor.check(trace).verdict == "satisfied"
    assert monitor.check(trace[:1]).verdict == "violated"


def test_buchi_automaton_and_drawing():
    aut = automaton("G F bowl", "buchi")
    assert aut.accepting and all(e.guard in ("bowl", "!bowl") for e in aut.edges)
    ax = aut.draw()
    assert len(ax.patches) >= aut.states
    assert "G F bowl" in str(aut)
