"""A differentiable satisfaction surrogate: smooth finite-trace robustness over workspace regions.

:class:`Surrogate` compiles a :class:`~ltlkit.Formula` and a :class:`~ltlkit.Workspace` once and
maps trajectories ``(B, T, d)`` (torch) to a robustness ``(B,)`` at step 0, in the style of
STLCG (Leung, Aréchiga, Pavone: signal temporal logic as computation graphs):

- **propositions** from signed distances: a box or polygon ``{x : A x <= b}`` gives
  ``min_i (b_i - A_i x)`` (exact sign: positive strictly inside, negative outside), a disc
  ``r - |x - c|``; a proposition held by several regions takes the max over them;
- **Boolean operators** ``! & | -> <-> xor`` as ``-ρ``, min, max and their combinations;
- **temporal operators** over the *finite* trace (LTLf, the Monitor's default ``finite``
  semantics, as Spot's ``from_ltlf`` reads it): ``F``/``G`` the max/min over the remaining
  steps, ``φ U ψ`` by the backward recursion ``u_t = max(ψ_t, min(φ_t, u_{t+1}))`` with
  ``u_{T-1} = ψ_{T-1}``, ``R``, ``W`` and ``M`` through their dualities; ``X`` is the weak next
  (true at the last step, ``+BIG``) and ``X[!]`` the strong one (``-BIG``); ``X[n]`` and
  ``F[lo:hi]``/``G[lo:hi]`` are expanded into nested ``X`` as Spot does.

With ``temperature`` 0 every min/max is exact and the robustness's sign is the Monitor's verdict
(up to points within ``TOLERANCE`` of a border); with ``temperature`` τ > 0 they are log-sum-exp
soft versions (``τ·log Σ exp(x/τ)``, off by at most ``τ·log n`` over ``n`` terms), smooth for
gradients. The robustness is in workspace units (a signed distance), so a margin of a few
centimetres means "inside by that much". Other semantics (``lasso``, ``rv``) are not modelled:
there the surrogate is a guide only, and the Monitor alone decides.

:func:`refine` (:mod:`ltlkit.neural.evaluation.refinement`, re-exported here) takes
line-searched, time-smoothed gradient steps on it inside the velocity and acceleration bounds.
"""
from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import torch
from torch import Tensor

from ltlkit.errors import ConfigError, FormulaError
from ltlkit.formula import Formula
from ltlkit.grammar.ast import Atom, Binary, Bounded, Const, NextN, Node, Unary
from ltlkit.neural.evaluation.refinement import Refinement, clamp_to_bounds, refine
from ltlkit.workspace import Workspace

__all__ = ["BIG", "Refinement", "Surrogate", "clamp_to_bounds", "refine"]

#: robustness of ``true`` (and of a weak next at the last step); ``false`` is ``-BIG``
BIG = 10.0
#: the most nodes a compiled formula may have once X[n] and F[lo:hi] are expanded
MAX_NODES = 4096

_Signal = Callable[[dict[str, Tensor]], Tensor]  # atom signals (B, T) -> node signal (B, T)


class Surrogate:
    """Smooth robustness of ``formula`` over ``workspace`` (finite-trace semantics).

    ``temperature`` is the soft min/max's τ in workspace units (0: exact min/max). Raises
    :class:`~ltlkit.errors.FormulaError` for a proposition that the workspace does not define
    or a formula that expands beyond :data:`MAX_NODES` nodes.
    """

    def __init__(self, formula: str | Formula, workspace: Workspace | str | None, *,
                 temperature: float = 0.01) -> None:
        if not (isinstance(temperature, (int, float)) and math.isfinite(temperature)
                and temperature >= 0):
            raise ConfigError(f"temperature must be a number >= 0, got {temperature!r}")
        self.formula = Formula.coerce(formula)
        self.temperature = float(temperature)
        self._regions: dict[str, list[_RegionTensors]] = {}
        self.workspace = None if workspace is None else Workspace.resolve(workspace)
        if self.workspace is not None:  # None: the formula part only (trace_from_atoms)
            unknown = sorted(set(self.formula.aps) - set(self.workspace.aps))
            if unknown:
                raise FormulaError(f"formula {self.formula} uses propositions that workspace "
                                   f"{self.workspace.name!r} does not define: "
                                   f"{', '.join(unknown)}")
            self._regions = {ap: [_region_tensors(r) for r in self.workspace.regions_with(ap)]
                             for ap in self.formula.aps}
        self._nodes = 0
        self._eval = self._compile(self.formula.node)

    def __repr__(self) -> str:
        name = None if self.workspace is None else self.workspace.name
        return (f"Surrogate({str(self.formula)!r}, workspace={name!r}, "
                f"temperature={self.temperature:g})")

    def atoms(self, points: Tensor) -> dict[str, Tensor]:
        """Signed distance ``(B, T)`` of points ``(B, T, d)`` to each proposition's regions."""
        if self.workspace is None:
            raise ConfigError("this surrogate has no workspace: use trace_from_atoms")
        out = {}
        for ap, regions in self._regions.items():
            dists = [_signed_distance(points, r) for r in regions]  # each (B, T)
            out[ap] = dists[0] if len(dists) == 1 else torch.stack(dists, -1).amax(-1)
        return out

    def trace(self, points: Tensor, *, temperature: float | None = None) -> Tensor:
        """Robustness ``(B, T)`` of the formula at every step (the suffix from step t);
        ``temperature`` overrides the surrogate's for this call (0: exact)."""
        dim = self.workspace.dim if self.workspace is not None else points.shape[-1]
        if points.ndim != 3 or points.shape[-1] != dim:
            raise ConfigError(f"points must be (B, T, {dim}), got {tuple(points.shape)}")
        if temperature is None:
            return self._eval(self.atoms(points))
        kept = self.temperature
        self.temperature = float(temperature)
        try:
            return self._eval(self.atoms(points))
        finally:
            self.temperature = kept

    def trace_from_atoms(self, atoms: dict[str, Tensor]) -> Tensor:
        """Robustness ``(B, T)`` from proposition signals ``(B, T)`` (:meth:`atoms`, perhaps
        of other layouts with the same propositions: the formula part does not depend on
        the geometry)."""
        return self._eval(atoms)

    def robustness(self, points: Tensor, *, temperature: float | None = None) -> Tensor:
        """Robustness ``(B,)`` of each trajectory ``(B, T, d)``: > 0 reads satisfied
        (``temperature`` as in :meth:`trace`)."""
        return self.trace(points, temperature=temperature)[:, 0]

    __call__ = robustness

    # -- compilation -------------------------------------------------------------------------
    def _smax(self, a: Tensor, b: Tensor) -> Tensor:
        if self.temperature == 0:
            return torch.maximum(a, b)
        tau = self.temperature
        return tau * torch.logaddexp(a / tau, b / tau)

    def _smin(self, a: Tensor, b: Tensor) -> Tensor:
        return -self._smax(-a, -b)

    def _suffix_max(self, x: Tensor) -> Tensor:
        """max over k >= t, (B, T) -> (B, T)."""
        rev = x.flip(-1)
        if self.temperature == 0:
            return torch.cummax(rev, -1).values.flip(-1)
        tau = self.temperature
        return (tau * torch.logcumsumexp(rev / tau, -1)).flip(-1)

    def _until(self, phi: Tensor, psi: Tensor) -> Tensor:
        """``phi U psi`` (strong): u_t = max(psi_t, min(phi_t, u_{t+1})), u_{T-1} = psi_{T-1}."""
        steps = [psi[:, -1]]
        for t in range(psi.shape[1] - 2, -1, -1):
            steps.append(self._smax(psi[:, t], self._smin(phi[:, t], steps[-1])))
        return torch.stack(steps[::-1], -1)

    def _compile(self, node: Node) -> _Signal:  # one branch per operator
        self._nodes += 1
        if self._nodes > MAX_NODES:
            raise FormulaError(f"formula {self.formula} expands to more than {MAX_NODES} "
                               f"nodes (X[n], F[lo:hi]); too large for the surrogate")
        if isinstance(node, Const):
            value = BIG if node.value else -BIG
            return lambda s: _like(s, value)
        if isinstance(node, Atom):
            name = node.name
            return lambda s: s[name]
        if isinstance(node, NextN):
            inner: Node = node.arg
            for _ in range(node.n):
                inner = Unary("X[!]" if node.strong else "X", inner)
            return self._compile(inner)
        if isinstance(node, Bounded):
            return self._compile(_expand_bounded(node))
        if isinstance(node, Unary):
            f = self._compile(node.arg)
            if node.op == "!":
                return lambda s: -f(s)
            if node.op in ("X", "X[!]"):
                end = BIG if node.op == "X" else -BIG
                return lambda s: _shift(f(s), end)
            if node.op == "F":
                return lambda s: self._suffix_max(f(s))
            return lambda s: -self._suffix_max(-f(s))  # G
        assert isinstance(node, Binary)
        a, b = self._compile(node.left), self._compile(node.right)
        op = node.op
        if op == "&":
            return lambda s: self._smin(a(s), b(s))
        if op == "|":
            return lambda s: self._smax(a(s), b(s))
        if op == "->":
            return lambda s: self._smax(-a(s), b(s))
        if op in ("<->", "xor"):
            sign = 1.0 if op == "<->" else -1.0

            def iff(s: dict[str, Tensor]) -> Tensor:
                x, y = a(s), b(s)
                return sign * self._smin(self._smax(-x, y), self._smax(x, -y))
            return iff
        if op == "U":
            return lambda s: self._until(a(s), b(s))
        if op == "W":  # a W b = (a U b) | G a
            return lambda s: self._smax(self._until(a(s), b(s)), -self._suffix_max(-a(s)))
        if op == "M":  # a M b = b U (a & b)
            return lambda s: self._until(b(s), self._smin(a(s), b(s)))
        # a R b = !(!a U !b)
        return lambda s: -self._until(-a(s), -b(s))


def _expand_bounded(node: Bounded) -> Node:
    """``F[lo:hi] φ`` / ``G[lo:hi] φ`` as nested X (Spot's expansion); ``hi`` None: X^lo F φ."""
    x_op = "X[!]" if node.strong else "X"
    if node.hi is None:
        inner: Node = Unary(node.op, node.arg)
    else:
        inner = node.arg
        join = "|" if node.op == "F" else "&"
        for _ in range(node.hi - node.lo):
            inner = Binary(join, node.arg, Unary(x_op, inner))  # type: ignore[arg-type]
    for _ in range(node.lo):
        inner = Unary(x_op, inner)  # type: ignore[arg-type]
    return inner


def _like(signals: dict[str, Tensor], value: float) -> Tensor:
    ref = next(iter(signals.values()), None)
    if ref is None:
        raise FormulaError("a formula without propositions has no trajectory to score")
    return torch.full_like(ref, value)


def _shift(x: Tensor, end: float) -> Tensor:
    """``x_{t+1}`` at step t, ``end`` at the last step, (B, T) -> (B, T)."""
    return torch.cat([x[:, 1:], torch.full_like(x[:, :1], end)], dim=1)


@dataclass(frozen=True)
class _RegionTensors:
    kind: str  # "disc" or "cell"
    A: Tensor  # (m, d) outward unit normals (cell)
    b: Tensor  # (m,)
    center: Tensor  # (d,) (disc)
    radius: float


def _region_tensors(region: Any) -> _RegionTensors:
    d = region.dim
    if region.kind == "disc":
        return _RegionTensors("disc", torch.zeros(0, d), torch.zeros(0),
                              torch.tensor(region.center, dtype=torch.float64),
                              float(region.radius))
    A, b = region.halfspaces()
    return _RegionTensors("cell", torch.as_tensor(A, dtype=torch.float64),
                          torch.as_tensor(b, dtype=torch.float64), torch.zeros(d), 0.0)


def _signed_distance(points: Tensor, r: _RegionTensors) -> Tensor:
    """(B, T): positive inside the region, negative outside (exact sign)."""
    if r.kind == "disc":
        c = r.center.to(points)
        return r.radius - torch.sqrt(((points - c) ** 2).sum(-1) + 1e-12)
    A, b = r.A.to(points), r.b.to(points)
    return (b - points @ A.T).amin(-1)  # (B, T, m) -> (B, T)
