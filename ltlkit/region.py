"""Regions of a workspace: axis-aligned boxes, discs/balls and convex polygons.

Each region is an atomic proposition named after it (plus any extra ``props`` it carries).
**Borders are inclusive**: a point on the boundary is inside, with an absolute tolerance of
:data:`TOLERANCE` = 1e-9. :meth:`Region.halfspaces` gives an inner convex cell ``A x <= b``
(the region itself for boxes and polygons; an inscribed polygon or box for discs and balls).
Import it from :mod:`ltlkit.workspace` (or ``ltlkit``), which re-exports it.
"""
from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np

from ltlkit._names import check_ap_name
from ltlkit.errors import WorkspaceError

__all__ = ["DISC_SIDES", "TOLERANCE", "Region", "RegionKind"]

RegionKind = Literal["box", "disc", "polygon"]
#: Absolute tolerance of membership tests: borders are inclusive up to this distance.
TOLERANCE = 1e-9
#: Sides of the regular polygon inscribed in a disc by :meth:`Region.halfspaces`.
DISC_SIDES = 16
_KINDS = ("box", "disc", "polygon")


def _vector(value: Any, what: str) -> tuple[float, ...]:
    if isinstance(value, (list, tuple)) and value and all(
            type(v) in (int, float) for v in value):  # the usual case, without numpy
        try:
            out = tuple(float(v) for v in value)
        except OverflowError:  # an int beyond the float range
            out = (math.inf,)
        if all(math.isfinite(v) for v in out):
            return out
        raise WorkspaceError(f"{what} must be finite, got {value!r:.80}")
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise WorkspaceError(f"{what} must be a list of numbers, got {value!r}") from None
    if arr.ndim != 1 or arr.size == 0:
        raise WorkspaceError(f"{what} must be a non-empty list of numbers, got {value!r}")
    if not np.isfinite(arr).all():
        raise WorkspaceError(f"{what} must be finite, got {value!r}")
    return tuple(float(v) for v in arr)


@dataclass(frozen=True)
class Region:
    """A named region; build one with :meth:`box`, :meth:`disc` or :meth:`polygon`.

    ``kind="box"`` needs ``lo`` and ``hi`` (any dimension, ``hi > lo`` on every axis);
    ``kind="disc"`` (alias ``"ball"``) needs ``center`` and ``radius > 0``;
    ``kind="polygon"`` needs ``vertices``, at least three 2-D points of a convex polygon with
    positive area (stored counter-clockwise). ``props`` are extra propositions true inside the
    region; ``color`` is a plotting hint. ``aliases`` are other ways people name the region
    ("chopping board" for ``cutting_board``) and ``description`` says what it is in words; both
    serve :func:`ltlkit.translate` only (grounding utterances) and are not propositions. Invalid
    shapes or fields raise :class:`~ltlkit.errors.WorkspaceError`.
    """

    name: str
    kind: RegionKind
    lo: tuple[float, ...] | None = None
    hi: tuple[float, ...] | None = None
    center: tuple[float, ...] | None = None
    radius: float | None = None
    vertices: tuple[tuple[float, float], ...] | None = None
    props: tuple[str, ...] = ()
    color: str | None = None
    aliases: tuple[str, ...] = ()
    description: str = ""

    def __post_init__(self) -> None:
        why = check_ap_name(self.name)
        if why:
            raise WorkspaceError(f"region name: {why}")
        kind = "disc" if self.kind == "ball" else self.kind
        if kind not in _KINDS:
            raise WorkspaceError(f"region {self.name!r}: unknown kind {self.kind!r} "
                                 "(expected box, disc, ball or polygon)")
        object.__setattr__(self, "kind", kind)
        wanted = {"box": ("lo", "hi"), "disc": ("center", "radius"),
                  "polygon": ("vertices",)}[kind]
        for f in ("lo", "hi", "center", "radius", "vertices"):
            given = getattr(self, f) is not None
            if given != (f in wanted):
                need = " and ".join(wanted)
                raise WorkspaceError(f"region {self.name!r}: a {kind} takes {need}"
                                     + (f", not {f}" if given else f"; {f} is missing"))
        getattr(self, f"_check_{kind}")()
        props = (self.props,) if isinstance(self.props, str) else tuple(self.props)
        for p in props:
            why = check_ap_name(p)
            if why:
                raise WorkspaceError(f"region {self.name!r}: props: {why}")
        if len(set(props)) != len(props) or self.name in props:
            raise WorkspaceError(f"region {self.name!r}: props repeat a name: {list(props)}")
        object.__setattr__(self, "props", props)
        self._check_words()

    def _check_words(self) -> None:
        """``aliases``: distinct non-empty strings; ``description``: a string."""
        aliases = (self.aliases,) if isinstance(self.aliases, str) else self.aliases
        if not isinstance(aliases, (tuple, list)):
            raise WorkspaceError(f"region {self.name!r}: aliases: must be a list of strings, "
                                 f"got {type(aliases).__name__}")
        clean = []
        for a in aliases:
            if not isinstance(a, str) or not a.strip():
                raise WorkspaceError(f"region {self.name!r}: aliases: each alias must be a "
                                     f"non-empty string, got {a!r:.80}")
            clean.append(" ".join(a.split()))
        if len({a.lower() for a in clean}) != len(clean):
            raise WorkspaceError(f"region {self.name!r}: aliases: an alias is given twice: "
                                 f"{clean!r:.160}")
        if not isinstance(self.description, str):
            raise WorkspaceError(f"region {self.name!r}: description: must be a string, got "
                                 f"{type(self.description).__name__}")
        object.__setattr__(self, "aliases", tuple(clean))

    def _check_box(self) -> None:
        lo = _vector(self.lo, f"region {self.name!r}: lo")
        hi = _vector(self.hi, f"region {self.name!r}: hi")
        if len(lo) != len(hi):
            raise WorkspaceError(f"region {self.name!r}: lo has {len(lo)} coordinates but hi "
                                 f"has {len(hi)} (dimension mismatch)")
        for k, (a, b) in enumerate(zip(lo, hi, strict=True)):
            if not b > a:
                raise WorkspaceError(f"region {self.name!r}: degenerate box: hi <= lo on axis "
                                     f"{k} ({b:g} <= {a:g})")
        object.__setattr__(self, "lo", lo)
        object.__setattr__(self, "hi", hi)

    def _check_disc(self) -> None:
        center = _vector(self.center, f"region {self.name!r}: center")
        try:
            r = float(self.radius)  # type: ignore[arg-type]
        except (TypeError, ValueError):
            raise WorkspaceError(f"region {self.name!r}: radius must be a number, "
                                 f"got {self.radius!r}") from None
        if not (math.isfinite(r) and r > 0):
            raise WorkspaceError(f"region {self.name!r}: degenerate disc: radius must be > 0, "
                                 f"got {self.radius!r}")
        object.__setattr__(self, "center", center)
        object.__setattr__(self, "radius", r)

    def _check_polygon(self) -> None:
        try:
            v = np.asarray(self.vertices, dtype=float)  # (k, 2)
        except (TypeError, ValueError):
            raise WorkspaceError(f"region {self.name!r}: vertices must be a list of [x, y] "
                                 "points") from None
        if v.ndim != 2 or v.shape[1] != 2:
            raise WorkspaceError(f"region {self.name!r}: polygon vertices must be 2-D points "
                                 f"[x, y], got shape {v.shape}")
        if not np.isfinite(v).all():
            raise WorkspaceError(f"region {self.name!r}: vertices must be finite")
        if len(v) > 3 and np.allclose(v[0], v[-1]):
            v = v[:-1]  # closed ring: drop the repeated first vertex
        if len(v) < 3:
            raise WorkspaceError(f"region {self.name!r}: a polygon needs at least 3 vertices, "
                                 f"got {len(v)}")
        edges = np.roll(v, -1, axis=0) - v  # (k, 2)
        area = 0.5 * float(np.sum(v[:, 0] * np.roll(v[:, 1], -1) - np.roll(v[:, 0], -1) * v[:, 1]))
        scale = float(np.ptp(v, axis=0).max())
        if abs(area) <= 1e-12 * max(scale, 1.0) ** 2 or np.any(np.linalg.norm(edges, axis=1) == 0):
            raise WorkspaceError(f"region {self.name!r}: degenerate polygon (zero area or "
                                 "repeated vertices)")
        if area < 0:
            v, edges = v[::-1], np.roll(v[::-1], -1, axis=0) - v[::-1]
        cross = edges[:, 0] * np.roll(edges, -1, axis=0)[:, 1] - \
            edges[:, 1] * np.roll(edges, -1, axis=0)[:, 0]  # (k,) turn at each vertex
        if np.any(cross < -1e-12 * scale**2):
            k = int(np.argmax(cross < -1e-12 * scale**2))
            raise WorkspaceError(f"region {self.name!r}: polygon is not convex (reflex turn at "
                                 f"vertex {(k + 1) % len(v)})")
        object.__setattr__(self, "vertices", tuple((float(x), float(y)) for x, y in v))

    # -- constructors --------------------------------------------------------------------

    @classmethod
    def box(cls, name: str, lo: Sequence[float], hi: Sequence[float], *,
            props: Iterable[str] = (), color: str | None = None,
            aliases: Iterable[str] = (), description: str = "") -> Region:
        """An axis-aligned box ``lo <= x <= hi``."""
        return cls(name, "box", lo=tuple(lo), hi=tuple(hi), props=tuple(props), color=color,
                   aliases=tuple(aliases), description=description)

    @classmethod
    def disc(cls, name: str, center: Sequence[float], radius: float, *,
             props: Iterable[str] = (), color: str | None = None,
             aliases: Iterable[str] = (), description: str = "") -> Region:
        """A disc (a ball in 3-D) ``|x - center| <= radius``."""
        return cls(name, "disc", center=tuple(center), radius=radius, props=tuple(props),
                   color=color, aliases=tuple(aliases), description=description)

    @classmethod
    def polygon(cls, name: str, vertices: Sequence[Sequence[float]], *,
                props: Iterable[str] = (), color: str | None = None,
                aliases: Iterable[str] = (), description: str = "") -> Region:
        """A convex polygon (2-D) given by its vertices in either orientation."""
        pts = tuple((float(v[0]), float(v[1])) if len(v) == 2 else tuple(v)
                    for v in vertices)
        return cls(name, "polygon", vertices=pts,  # type: ignore[arg-type]
                   props=tuple(props), color=color, aliases=tuple(aliases),
                   description=description)

    # -- geometry ------------------------------------------------------------------------

    @property
    def dim(self) -> int:
        """Spatial dimension."""
        if self.kind == "box":
            return len(self.lo or ())
        if self.kind == "disc":
            return len(self.center or ())
        return 2

    @property
    def aps(self) -> tuple[str, ...]:
        """The propositions true inside this region: its name, then its props."""
        return (self.name, *self.props)

    @property
    def bbox(self) -> tuple[np.ndarray, np.ndarray]:
        """Axis-aligned bounding box ``(lo (d,), hi (d,))``."""
        if self.kind == "box":
            return np.array(self.lo), np.array(self.hi)
        if self.kind == "disc":
            c = np.array(self.center)
            return c - self.radius, c + self.radius
        v = np.array(self.vertices)
        return v.min(axis=0), v.max(axis=0)

    @property
    def centroid(self) -> np.ndarray:
        """Centre of mass ``(d,)``; always inside the region (it is convex)."""
        if self.kind == "box":
            return (np.array(self.lo) + np.array(self.hi)) / 2.0
        if self.kind == "disc":
            return np.array(self.center)
        v = np.array(self.vertices)  # (k, 2)
        w = np.roll(v, -1, axis=0)
        cross = v[:, 0] * w[:, 1] - w[:, 0] * v[:, 1]  # (k,)
        return ((v + w) * cross[:, None]).sum(axis=0) / (3.0 * cross.sum())

    @property
    def measure(self) -> float:
        """Length, area or volume."""
        if self.kind == "box":
            return float(np.prod(np.array(self.hi) - np.array(self.lo)))
        if self.kind == "disc":
            d, r = self.dim, float(self.radius)  # type: ignore[arg-type]
            return math.pi ** (d / 2) / math.gamma(d / 2 + 1) * r**d
        v = np.array(self.vertices)
        return 0.5 * float(np.sum(v[:, 0] * np.roll(v[:, 1], -1) - np.roll(v[:, 0], -1) * v[:, 1]))

    def contains(self, points: Any) -> np.ndarray:
        """Membership ``(...)`` bool of points ``(..., d)``; borders inclusive (``TOLERANCE``)."""
        p = np.asarray(points, dtype=float)
        if p.ndim == 0 or p.shape[-1] != self.dim:
            raise WorkspaceError(f"region {self.name!r} is {self.dim}-D but the points have "
                                 f"shape {p.shape} (dimension mismatch)")
        if self.kind == "box":
            lo, hi = np.array(self.lo), np.array(self.hi)
            return np.all((p >= lo - TOLERANCE) & (p <= hi + TOLERANCE), axis=-1)
        if self.kind == "disc":
            r = float(self.radius)  # type: ignore[arg-type]
            d2 = np.sum((p - np.array(self.center)) ** 2, axis=-1)
            return d2 <= (r + TOLERANCE) ** 2
        A, b = self.halfspaces()
        return np.all(p @ A.T <= b + TOLERANCE, axis=-1)

    def halfspaces(self) -> tuple[np.ndarray, np.ndarray]:
        """An inner convex cell ``{x : A x <= b}`` as ``(A (m, d), b (m,))``, rows of A unit.

        Boxes and polygons: the region itself (2d rows for a box, one row per edge for a
        polygon). Discs: the inscribed regular polygon with :data:`DISC_SIDES` sides; balls in
        3-D or more: the inscribed cube (half side ``r / sqrt(d)``); a 1-D disc is its interval.
        """
        d = self.dim
        if self.kind == "box" or (self.kind == "disc" and d != 2):
            lo, hi = self.bbox
            if self.kind == "disc" and d > 2:
                c, h = np.array(self.center), float(self.radius) / math.sqrt(d)  # type: ignore
                lo, hi = c - h, c + h
            eye = np.eye(d)
            return np.vstack([eye, -eye]), np.concatenate([hi, -lo])
        if self.kind == "disc":
            theta = 2 * np.pi * (np.arange(DISC_SIDES) + 0.5) / DISC_SIDES  # (m,)
            A = np.stack([np.cos(theta), np.sin(theta)], axis=1)  # (m, 2)
            r = float(self.radius) * math.cos(math.pi / DISC_SIDES)  # type: ignore[arg-type]
            return A, A @ np.array(self.center) + r
        v = np.array(self.vertices)  # (k, 2) counter-clockwise
        e = np.roll(v, -1, axis=0) - v  # (k, 2)
        n = np.stack([e[:, 1], -e[:, 0]], axis=1)
        n /= np.linalg.norm(n, axis=1, keepdims=True)  # outward unit normals
        return n, np.sum(n * v, axis=1)

    def sample(self, n: int, rng: np.random.Generator | int | None = None) -> np.ndarray:
        """``n`` points ``(n, d)`` drawn uniformly from the inner cell of :meth:`halfspaces`."""
        gen = np.random.default_rng(rng)
        A, b = self.halfspaces()
        lo, hi = self.bbox
        out = np.zeros((0, self.dim))
        while out.shape[0] < n:
            cand = gen.uniform(lo, hi, size=(max(2 * n, 16), self.dim))  # (m, d)
            out = np.vstack([out, cand[np.all(cand @ A.T <= b, axis=1)]])
        return out[:n]

    def to_dict(self) -> dict[str, Any]:
        """The region as a file entry (see ``docs/workspace.md``)."""
        doc: dict[str, Any] = {"name": self.name, "kind": self.kind}
        if self.kind == "box":
            doc.update(lo=list(self.lo or ()), hi=list(self.hi or ()))
        elif self.kind == "disc":
            doc.update(center=list(self.center or ()), radius=self.radius)
        else:
            doc["vertices"] = [list(v) for v in self.vertices or ()]
        if self.props:
            doc["props"] = list(self.props)
        if self.color:
            doc["color"] = self.color
        if self.aliases:
            doc["aliases"] = list(self.aliases)
        if self.description:
            doc["description"] = self.description
        return doc
