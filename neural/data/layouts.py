"""Randomized kitchen layouts: the embedded kitchen with its objects moved, resized, some absent
and some duplicated as distractors.

:func:`random_layout` keeps the kitchen's structure (``docs/workspace.md``) and draws the rest:

- the **stove** moves and resizes inside the middle of the counter; its burners stay inside it
  (one per half) and the knobs stay in front of them;
- the **cookware row** beside the stove: the pan on its left, the pot on its right (the tasks
  say so), the lid beside the pot or at the far left;
- the **preparation row** in front: the cutting board and one utensil left of the knobs, the
  other utensil and the sink right of them (knife and spoon may swap sides);
- the **front row**: the bowl, and any distractor bowls;
- the **shelf**: its items in a random order, spaced along it.

Sizes are scaled within plausible ranges, positions are packed with free corridors between
neighbours (at least :data:`CORRIDOR` wide beside the stove, its knobs, the pan and the pot,
which tasks must avoid), and everything stays on its counter or shelf. Objects the caller needs
(``keep``: the propositions of the episode's task) are never absent. A distractor is a second
region, named ``<class>_2`` (``_3``...), that carries its class as a proposition: a point in
``bowl_2`` makes ``bowl`` true, so a formula over ``bowl`` is satisfied by either bowl.

Deterministic from the generator; :func:`layout_id` is a short stable id of the geometry.
"""
from __future__ import annotations

from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass

import numpy as np

from ltlkit.errors import ConfigError, DataError, WorkspaceError
from ltlkit.neural.data.demonstrations import START_CLUSTERS
from ltlkit.region import Region
from ltlkit.workspace import Workspace

__all__ = ["CORRIDOR", "LayoutConfig", "check_layout", "instances", "layout_id", "random_layout",
           "region_class"]

CORRIDOR = 0.05  # free gap beside regions that tasks avoid (stove, knobs, pan, pot)
_GAP = 0.04  # free gap between other neighbours on the counter
_SHELF_GAP = 0.012  # shelf items are reached from the aisle below them, not between them
_STRUCTURE = ("counter", "shelf", "stove", "burner_left", "burner_right", "knob_left",
              "knob_right", "sink")
_SHELF_ITEMS = ("onion", "tomato", "carrot", "potato", "celery", "apple", "basil", "salt",
                "pepper", "oil")
_OPTIONAL = ("pan", "pot", "lid", "cutting_board", "knife", "spoon", "bowl", *_SHELF_ITEMS)
_DUPLICABLE = ("bowl", *_SHELF_ITEMS)
_AVOIDED = frozenset({"stove", "knob_left", "knob_right", "pan", "pot"})
_KITCHEN_NAMES = frozenset(_STRUCTURE + _OPTIONAL)


@dataclass(frozen=True)
class LayoutConfig:
    """Options of :func:`random_layout`."""

    p_absent: float = 0.12  # chance that each optional object not in ``keep`` is absent
    max_absent: int = 3  # at most this many absent objects per layout
    copies: tuple[float, ...] = (0.45, 0.4, 0.15)  # P(0, 1, 2, ... distractor copies)
    bowl_weight: float = 3.0  # how much likelier the bowl is duplicated than a shelf item
    scale: tuple[float, float] = (0.85, 1.1)  # size factors of movable objects
    max_tries: int = 50  # redraws before giving up (a draw that does not fit is redrawn)

    def __post_init__(self) -> None:
        if not 0 <= self.p_absent <= 1 or self.max_absent < 0:
            raise ConfigError("LayoutConfig needs 0 <= p_absent <= 1 and max_absent >= 0")
        if not self.copies or min(self.copies) < 0 or sum(self.copies) <= 0:
            raise ConfigError("LayoutConfig.copies must be non-negative weights, not all 0")
        lo, hi = self.scale
        if not 0.5 <= lo <= hi <= 1.3 or self.bowl_weight < 0 or self.max_tries < 1:
            raise ConfigError("LayoutConfig needs 0.5 <= scale[0] <= scale[1] <= 1.3, "
                              "bowl_weight >= 0 and max_tries >= 1")


def layout_id(workspace: Workspace) -> str:
    """A short stable id of a layout's geometry (the first 12 hex digits of its content hash)."""
    return workspace.content_hash()[:12]


def region_class(region: Region) -> str:
    """The object class of a region: its name, or for a distractor (``bowl_2``) the kitchen
    region name it carries as a proposition."""
    if region.name in _KITCHEN_NAMES:
        return region.name
    return next((p for p in region.props if p in _KITCHEN_NAMES), region.name)


def instances(workspace: Workspace, cls: str) -> tuple[Region, ...]:
    """The regions of object class ``cls`` (the object and its distractor copies)."""
    return tuple(r for r in workspace.regions if region_class(r) == cls)


def random_layout(rng: np.random.Generator, base: Workspace | None = None, *,
                  keep: Iterable[str] = (), config: LayoutConfig | None = None) -> Workspace:
    """A random kitchen layout (see the module docstring) that passes :func:`check_layout`.

    ``base`` (default :meth:`Workspace.kitchen`) gives the objects' nominal sizes, colours and
    props; it must have the kitchen's region names. ``keep``: propositions that must stay
    present (the task's). Raises DataError when no draw fits in ``config.max_tries``.
    """
    base = base if base is not None else Workspace.kitchen()
    cfg = config or LayoutConfig()
    missing = [n for n in _KITCHEN_NAMES if n not in base.names]
    if missing:
        raise ConfigError(f"random_layout needs a kitchen-like base workspace; "
                          f"{base.name!r} lacks {sorted(missing)}")
    keep = frozenset(keep)
    for _ in range(cfg.max_tries):
        try:
            ws = _draw(rng, base, keep, cfg)
            check_layout(ws)
        except (_NoFit, WorkspaceError):
            continue
        return ws
    raise DataError(f"random_layout: no layout fitted in {cfg.max_tries} draws")


def check_layout(workspace: Workspace, *, starts: Sequence[Sequence[float]] = START_CLUSTERS
                 ) -> None:
    """Raise WorkspaceError unless the layout is usable: the start clusters (and 0.04 around
    them) are free, no two objects overlap (except burners inside the stove and anything on
    the counter or shelf), and objects that tasks avoid keep a corridor of ``CORRIDOR / 2``."""
    ring = np.array([[np.cos(a), np.sin(a)] for a in np.linspace(0, 2 * np.pi, 8,
                                                                 endpoint=False)])
    for s in starts:
        pts = np.vstack([np.asarray(s, dtype=float), np.asarray(s) + 0.04 * ring])  # (9, 2)
        hit = workspace.membership(pts).any(0)  # (n_regions,)
        if hit.any():
            raise WorkspaceError(f"layout {workspace.name!r}: start {tuple(s)} is not free "
                                 f"({workspace.regions[int(np.argmax(hit))].name})")
    items = [r for r in workspace.regions if r.name not in ("counter", "shelf")]
    classes = [region_class(r) for r in items]
    boxes = np.array([r.bbox for r in items])  # (n, 2, 2): lo, hi per item
    # sep[i, j]: the largest axis gap between the bounding boxes (negative when they overlap)
    sep = np.max(np.maximum(boxes[None, :, 0] - boxes[:, None, 1],
                            boxes[:, None, 0] - boxes[None, :, 1]), axis=-1)  # (n, n)
    avoided = np.array([c in _AVOIDED for c in classes])
    need = np.where(avoided[:, None] | avoided[None, :], CORRIDOR / 2, 0.005)  # (n, n)
    burner = np.array([c.startswith("burner_") for c in classes])
    stove = np.array([c == "stove" for c in classes])
    nested = (burner[:, None] & stove[None, :]) | (stove[:, None] & burner[None, :])
    bad = np.triu((sep < need) & ~nested, k=1)
    if bad.any():
        i, j = (int(v[0]) for v in np.nonzero(bad))
        raise WorkspaceError(f"layout {workspace.name!r}: {items[i].name} and {items[j].name} "
                             f"are closer than {need[i, j]}")


class _NoFit(Exception):
    """A draw whose objects do not fit their row (redrawn)."""


def _shape(r: Region, center: Sequence[float], scale: float | Sequence[float], *,
           name: str | None = None, props: Sequence[str] | None = None) -> Region:
    """``r`` moved to ``center`` and scaled about its centroid (per axis for a box)."""
    c = np.round(np.asarray(center, dtype=float), 4)
    name = name or r.name
    props = tuple(r.props if props is None else props)
    if r.kind == "box":
        half = (np.array(r.hi) - np.array(r.lo)) / 2 * np.asarray(scale, dtype=float)
        return Region.box(name, np.round(c - half, 4).tolist(), np.round(c + half, 4).tolist(),
                          props=props, color=r.color)
    s = float(np.mean(scale))
    if r.kind == "disc":
        return Region.disc(name, c, round(float(r.radius) * s, 4), props=props,  # type: ignore
                           color=r.color)
    v = (np.array(r.vertices) - r.centroid) * s + c
    return Region.polygon(name, np.round(v, 4).tolist(), props=props, color=r.color)


def _size(r: Region, scale: float | Sequence[float]) -> np.ndarray:
    """Width and height ``(2,)`` of ``r`` scaled."""
    lo, hi = r.bbox
    return (hi - lo) * (np.asarray(scale, dtype=float) if r.kind == "box" else float(
        np.mean(scale)))


def _pack(rng: np.random.Generator, widths: Sequence[float], lo: float, hi: float,
          gap: float) -> list[float]:
    """Left edges of items of ``widths`` packed in order into ``[lo, hi]`` with at least
    ``gap`` between neighbours (the free space split at random); _NoFit if they cannot fit."""
    free = hi - lo - sum(widths) - gap * (len(widths) - 1)
    if free < 0:
        raise _NoFit
    share = rng.dirichlet(np.ones(len(widths) + 1)) * free  # (n + 1,)
    edges, x = [], lo + share[0]
    for w, s in zip(widths, share[1:], strict=True):
        edges.append(x)
        x += w + gap + s
    return edges


def _draw(rng: np.random.Generator, base: Workspace, keep: frozenset[str],
          cfg: LayoutConfig) -> Workspace:
    optional = [n for n in _OPTIONAL if n not in keep]
    absent = {n for n in optional if rng.random() < cfg.p_absent}
    if len(absent) > cfg.max_absent:
        absent = set(rng.choice(sorted(absent), cfg.max_absent, replace=False).tolist())
    k = int(rng.choice(len(cfg.copies), p=np.asarray(cfg.copies) / sum(cfg.copies)))
    pool = [n for n in _DUPLICABLE if n not in absent]
    w = np.array([cfg.bowl_weight if n == "bowl" else 1.0 for n in pool])
    dupes = list(rng.choice(pool, min(k, len(pool)), replace=False, p=w / w.sum())) if k else []

    def sc() -> float:
        return float(rng.uniform(*cfg.scale))

    R = base.region
    out: dict[str, Region] = {"counter": R("counter"), "shelf": R("shelf")}
    # stove, burners inside it, knobs in front of the burners
    cx, width = rng.uniform(0.45, 0.55), rng.uniform(0.22, 0.25)
    ylo, yhi = rng.uniform(0.44, 0.47), rng.uniform(0.68, 0.715)
    out["stove"] = Region.box("stove", np.round([cx - width / 2, ylo], 4).tolist(),
                              np.round([cx + width / 2, yhi], 4).tolist(), color=R("stove").color)
    radius = min(rng.uniform(0.038, 0.046), width / 4 - 0.012)
    knob = rng.uniform(0.05, 0.06)
    knob_top = ylo - rng.uniform(0.05, 0.07)
    for side, sign in (("left", -1), ("right", 1)):
        bx = cx + sign * width / 4
        burner = R(f"burner_{side}")
        out[f"burner_{side}"] = _shape(burner, (bx, (ylo + yhi) / 2),
                                       radius / float(burner.radius))  # type: ignore[arg-type]
        k0 = R(f"knob_{side}")
        out[f"knob_{side}"] = _shape(k0, (bx, knob_top - knob / 2),
                                     knob / float(_size(k0, 1.0)[0]))
    stove_lo, stove_hi = cx - width / 2, cx + width / 2
    # cookware row beside the stove
    lid_left = rng.random() < 0.25
    _row(out, rng, base, ["lid", "pan"] if lid_left else ["pan"], absent,
         (0.03, stove_lo - CORRIDOR), (0.55, 0.64), 0.725, CORRIDOR, sc)
    _row(out, rng, base, ["pot"] if lid_left else ["pot", "lid"], absent,
         (stove_hi + CORRIDOR, 0.97), (0.55, 0.64), 0.725, CORRIDOR, sc)
    # preparation row in front of the cookware
    top = ylo - CORRIDOR
    utensils = ["spoon", "knife"] if rng.random() < 0.3 else ["knife", "spoon"]
    kl, kr = out["knob_left"].bbox[0][0], out["knob_right"].bbox[1][0]
    _prep_row(out, rng, base, ["cutting_board", utensils[0]], absent, (0.03, kl - CORRIDOR),
              top, sc)
    _prep_row(out, rng, base, [utensils[1], "sink"], absent, (kr + CORRIDOR, 0.97), top, sc)
    # front row: the bowl and its copies
    bowls = [("bowl", "bowl")] if "bowl" not in absent else []
    bowls += [(f"bowl_{j + 2}", "bowl") for j in range(dupes.count("bowl"))]
    _front_row(out, rng, base, bowls, sc)
    # shelf items in a random order, with copies
    shelf = [(n, n) for n in _SHELF_ITEMS if n not in absent]
    shelf += [(f"{n}_2", n) for n in dupes if n != "bowl"]
    _shelf_row(out, rng, base, [shelf[i] for i in rng.permutation(len(shelf))], sc)
    order = [n for r in base.regions for n in [r.name] + [f"{r.name}_{j}" for j in (2, 3)]
             if n in out]
    return Workspace(tuple(out[n] for n in order), bounds=base.bounds, name="kitchen-layout",
                     description="a random layout of the embedded kitchen")


def _row(out: dict[str, Region], rng: np.random.Generator, base: Workspace, names: list[str],
         absent: set[str], span: tuple[float, float], ys: tuple[float, float], top: float,
         gap: float, sc: Callable[[], float]) -> None:
    names = [n for n in names if n not in absent]
    if not names:
        return
    scales = [sc() for _ in names]
    sizes = [_size(base.region(n), s) for n, s in zip(names, scales, strict=True)]
    edges = _pack(rng, [float(s[0]) for s in sizes], *span, gap)
    for n, s, size, x in zip(names, scales, sizes, edges, strict=True):
        y = min(rng.uniform(*ys), top - size[1] / 2)
        out[n] = _shape(base.region(n), (x + size[0] / 2, y), s)


def _prep_row(out: dict[str, Region], rng: np.random.Generator, base: Workspace,
              names: list[str], absent: set[str], span: tuple[float, float], top: float,
              sc: Callable[[], float]) -> None:
    """Items standing on the counter front (bottom 0.245-0.26) below ``top`` (a box may be
    shortened, the board only scaled as a whole)."""
    names = [n for n in names if n not in absent]
    if not names:
        return
    bottoms = [rng.uniform(0.245, 0.26) for _ in names]
    scales: list[float | tuple[float, float]] = []
    for n, b in zip(names, bottoms, strict=True):
        r = base.region(n)
        s, height = sc(), float(_size(r, 1.0)[1])
        fit = (top - b) / height
        if fit < (0.6 if r.kind == "box" else 0.75):
            raise _NoFit
        scales.append((s, min(s, fit)) if r.kind == "box" else min(s, fit))
    sizes = [_size(base.region(n), f) for n, f in zip(names, scales, strict=True)]
    edges = _pack(rng, [float(z[0]) for z in sizes], *span, _GAP)
    for n, f, size, x, b in zip(names, scales, sizes, edges, bottoms, strict=True):
        out[n] = _shape(base.region(n), (x + size[0] / 2, b + size[1] / 2), f)


def _front_row(out: dict[str, Region], rng: np.random.Generator, base: Workspace,
               bowls: list[tuple[str, str]], sc: Callable[[], float]) -> None:
    if not bowls:
        return
    bowl = base.region("bowl")
    scales = [min(sc(), 0.04 / float(bowl.radius or 0.04)) for _ in bowls]
    sizes = [_size(bowl, s) for s in scales]
    edges = _pack(rng, [float(s[0]) for s in sizes], 0.06, 0.94, _GAP)
    for (name, cls), s, size, x in zip(bowls, scales, sizes, edges, strict=True):
        props = bowl.props if name == cls else (cls, *bowl.props)
        out[name] = _shape(bowl, (x + size[0] / 2, rng.uniform(0.185, 0.195)), s, name=name,
                           props=props)


def _shelf_row(out: dict[str, Region], rng: np.random.Generator, base: Workspace,
               items: list[tuple[str, str]], sc: Callable[[], float]) -> None:
    if not items:
        return
    scales = [sc() for _ in items]
    widths = [float(_size(base.region(c), s)[0]) for (_, c), s in zip(items, scales, strict=True)]
    room = 0.92 - _SHELF_GAP * (len(items) - 1)
    if sum(widths) > room:  # a full shelf: everything a little smaller
        shrink = room / sum(widths) * 0.98
        scales, widths = [s * shrink for s in scales], [w * shrink for w in widths]
    edges = _pack(rng, widths, 0.04, 0.96, _SHELF_GAP)
    for (name, cls), s, w, x in zip(items, scales, widths, edges, strict=True):
        r = base.region(cls)
        props = r.props if name == cls else (cls, *r.props)
        out[name] = _shape(r, (x + w / 2, rng.uniform(0.87, 0.89)), s, name=name, props=props)
