"""Automata as plain data, for reading and drawing (teaching, debugging a specification).

    >>> aut = automaton("F (onion & F pot) & G !stove")
    >>> aut.states, aut.initial, aut.accepting
    (3, 0, (2,))

``kind="finite"`` is the LTLf DFA the ``finite`` monitor runs (X weak, X[!] strong);
``"monitor"`` the deterministic parity automaton of ``lasso`` and ``rv``; ``"buchi"`` a small
state-based Büchi automaton (nondeterministic, for reference).
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Literal

import numpy as np

if TYPE_CHECKING:
    from matplotlib.axes import Axes

__all__ = ["Automaton", "Edge", "automaton"]

AutomatonKind = Literal["finite", "monitor", "buchi"]


@dataclass(frozen=True)
class Edge:
    """One transition: ``src --guard--> dst``; ``marks`` are acceptance sets (Büchi/parity)."""

    src: int
    dst: int
    guard: str
    marks: tuple[int, ...] = ()


@dataclass(frozen=True)
class Automaton:
    """An automaton of a formula: states ``0..states-1``, edges with Boolean guards."""

    formula: str
    kind: AutomatonKind
    states: int
    initial: int
    accepting: tuple[int, ...]
    acceptance: str
    edges: tuple[Edge, ...]

    def __str__(self) -> str:
        head = (f"{self.kind} automaton of {self.formula}: {self.states} states, initial "
                f"{self.initial}, accepting {list(self.accepting)}")
        lines = [head]
        for e in self.edges:
            marks = f" {{{','.join(map(str, e.marks))}}}" if e.marks else ""
            lines.append(f"  {e.src} --[{e.guard}]--> {e.dst}{marks}")
        return "\n".join(lines)

    def draw(self, ax: Axes | None = None) -> Axes:
        """Draw states on a circle (double ring = accepting, arrow into the initial state) and
        edges labelled with their guards. Returns the matplotlib Axes."""
        import matplotlib.pyplot as plt

        if ax is None:
            _, ax = plt.subplots(figsize=(6, 6), constrained_layout=True)
        angle = np.pi / 2 - 2 * np.pi * np.arange(self.states) / max(self.states, 1)
        pos = np.stack([np.cos(angle), np.sin(angle)], axis=1) * (self.states > 1)  # (n, 2)
        labels: dict[tuple[int, int], list[str]] = {}
        for e in self.edges:
            labels.setdefault((e.src, e.dst), []).append(e.guard)
        for (src, dst), guards in labels.items():
            _draw_edge(ax, pos, src, dst, " | ".join(guards))
        for s, (x, y) in enumerate(pos):
            ax.add_patch(plt.Circle((x, y), 0.13, fc="#e8eef7", ec="#1f3b63", lw=1.5, zorder=3))
            if s in self.accepting:
                ax.add_patch(plt.Circle((x, y), 0.105, fc="none", ec="#1f3b63", lw=1.2,
                                        zorder=4))
            ax.text(x, y, str(s), ha="center", va="center", zorder=5, fontsize=11)
        x0, y0 = pos[self.initial]
        ax.annotate("", (x0 - 0.13, y0), (x0 - 0.4, y0),
                    arrowprops={"arrowstyle": "->", "lw": 1.5})
        ax.set_xlim(-1.6, 1.6)
        ax.set_ylim(-1.6, 1.6)
        ax.set_aspect("equal")
        ax.axis("off")
        ax.set_title(f"{self.kind} automaton of {self.formula}", fontsize=9)
        return ax


def _draw_edge(ax: Any, pos: np.ndarray, src: int, dst: int, text: str) -> None:
    from matplotlib.patches import Circle

    if len(text) > 40:
        text = text[:37] + "..."
    if src == dst:  # a self-loop: a small loop outside the circle
        x, y = pos[src]
        out = np.array([x, y]) / (np.hypot(x, y) or 1.0) if (x or y) else np.array([0.0, 1.0])
        cx, cy = np.array([x, y]) + 0.2 * out
        ax.add_patch(Circle((float(cx), float(cy)), 0.1, fc="none", ec="#555", lw=1.0, zorder=2))
        tx, ty = np.array([x, y]) + 0.38 * out
        ax.text(tx, ty, text, ha="center", va="center", fontsize=7, color="#333")
        return
    ax.annotate("", pos[dst], pos[src], arrowprops={
        "arrowstyle": "-|>", "lw": 1.0, "color": "#555", "shrinkA": 14, "shrinkB": 14,
        "connectionstyle": "arc3,rad=0.15"})
    mid = (pos[src] + pos[dst]) / 2
    normal = np.array([pos[dst][1] - pos[src][1], pos[src][0] - pos[dst][0]]) * 0.1
    ax.text(*(mid + normal), text, ha="center", va="center", fontsize=7, color="#333",
            bbox={"fc": "white", "ec": "none", "alpha": 0.8, "pad": 1})


def automaton(formula: Any, kind: AutomatonKind = "finite") -> Automaton:
    """The automaton of ``kind`` for ``formula`` (text or :class:`~ltlkit.Formula`)."""
    from ltlkit._spot.automata import graph

    text = str(formula)
    g = graph(text, kind)
    edges = tuple(Edge(*e) for e in g["edges"])
    return Automaton(formula=text, kind=kind, states=g["states"], initial=g["initial"],
                     accepting=tuple(g["accepting"]), acceptance=g["acceptance"], edges=edges)
