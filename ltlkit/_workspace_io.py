"""Workspace files (YAML or JSON): parsing with field-level errors, and writing.

The schema is documented in ``docs/workspace.md``. Every error names the source file and the
field, e.g. ``kitchen.yaml: regions[3] (pot): radius: must be a number``.

Untrusted files stay cheap to read: YAML is read with a safe loader that also refuses aliases
(``*name``: a few lines of them expand to an exponentially large value) and keys given twice in
one mapping (as JSON's loader does too); a file is at most :data:`MAX_BYTES`, a name at most
:data:`MAX_NAME` characters, and values quoted in error messages are cut short.
"""
from __future__ import annotations

import json
import math
from pathlib import Path
from typing import TYPE_CHECKING, Any

from ltlkit import _io
from ltlkit.errors import WorkspaceError
from ltlkit.region import Region

if TYPE_CHECKING:  # pragma: no cover
    from ltlkit.workspace import Workspace

__all__ = ["from_dict", "load", "parse_text", "save"]

_TOP = {"name", "description", "bounds", "regions", "dim"}
_COMMON = {"name", "kind", "props", "color", "aliases", "description"}
_SHAPE = {"box": {"lo", "hi"}, "disc": {"center", "radius"}, "ball": {"center", "radius"},
          "polygon": {"vertices"}}
MAX_BYTES = 4 << 20  # the largest workspace file read (4 MiB)
MAX_NAME = 128  # characters in a workspace, region or proposition name
MAX_TEXT = 4096  # characters in a description or color
MAX_ALIASES = 64  # aliases of one region
_short = _io.short


def load(path: Path, cls: type[Workspace]) -> Workspace:
    """Read a ``.yaml``/``.yml``/``.json`` file into a ``cls`` (the Workspace class: passed in,
    so this module sits below the type it builds)."""
    suffix = path.suffix.lower()
    if suffix not in (".yaml", ".yml", ".json"):
        raise WorkspaceError(f"{path}: unsupported workspace format {suffix!r} "
                             "(use .yaml, .yml or .json)")
    try:
        text = _io.read_text(path, WorkspaceError, limit=MAX_BYTES)
    except WorkspaceError as exc:
        raise WorkspaceError(_io.prefixed(path, exc)) from None
    return parse_text(text, str(path), "json" if suffix == ".json" else "yaml", cls,
                      default_name=path.stem)


def parse_text(text: str, source: str, fmt: str, cls: type[Workspace], *,
               default_name: str = "workspace") -> Workspace:
    """Parse YAML or JSON text into a ``cls``; ``source`` names it in errors."""
    if not text.strip():
        raise WorkspaceError(f"{source}: empty file")
    if len(text) > MAX_BYTES:
        raise WorkspaceError(f"{source}: too large ({len(text):,} characters; at most "
                             f"{MAX_BYTES:,})")
    if fmt == "json":
        try:
            doc = _io.loads_json(text, WorkspaceError)  # a key given twice is refused
        except WorkspaceError as exc:
            raise WorkspaceError(f"{source}: {exc}") from None
    else:
        doc = _load_yaml(text, source)
    return from_dict(doc, source, cls, default_name=default_name)


def _load_yaml(text: str, source: str) -> Any:
    try:
        return _io.loads_yaml(text, WorkspaceError)  # safe; no aliases, no repeated keys
    except WorkspaceError as exc:
        raise WorkspaceError(f"{source}: {_clip(str(exc))}") from None


def _clip(text: str, size: int = 300) -> str:
    return text if len(text) <= size else text[:size] + "..."


def _unknown(keys: Any, allowed: set[str]) -> list[Any]:
    return sorted((k for k in keys if k not in allowed), key=str)


def _text(value: Any, what: str, limit: int) -> str:
    """``value`` if it is a string of at most ``limit`` characters, else a WorkspaceError."""
    if not isinstance(value, str):
        raise WorkspaceError(f"{what}: must be a string, got {_short(value)}")
    if len(value) > limit:
        raise WorkspaceError(f"{what}: longer than {limit} characters ({_short(value)})")
    return value


def _numbers(value: Any, what: str, *, count: int | None = None) -> list[float]:
    """A list of finite numbers (``count`` of them when given), else a WorkspaceError."""
    if not isinstance(value, list) or not value or (count is not None and len(value) != count):
        size = "a non-empty list" if count is None else f"a list of {count}"
        raise WorkspaceError(f"{what} must be {size} of numbers, got {_short(value)}")
    out = []
    for v in value:
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise WorkspaceError(f"{what} must be a list of numbers, got {_short(value)}")
        try:
            f = float(v)
        except OverflowError:  # an integer beyond float range
            f = math.inf
        if not math.isfinite(f):
            raise WorkspaceError(f"{what} must be finite, got {_short(value)}")
        out.append(f)
    return out


def from_dict(doc: Any, source: str, cls: type[Workspace], *,
              default_name: str = "workspace") -> Workspace:
    """Validate a document field by field and build the Workspace (a ``cls``)."""
    if not isinstance(doc, dict):
        raise WorkspaceError(f"{source}: expected a mapping with 'regions', got "
                             f"{type(doc).__name__}")
    unknown = _unknown(doc, _TOP)
    if unknown:
        raise WorkspaceError(f"{source}: unknown field {_short(unknown[0])} (expected one of "
                             f"{', '.join(sorted(_TOP))})")
    name = doc.get("name", default_name)
    if not isinstance(name, str) or not name:
        raise WorkspaceError(f"{source}: field 'name': must be a non-empty string")
    name = _text(name, f"{source}: field 'name'", MAX_NAME)
    description = _text(doc.get("description", ""), f"{source}: field 'description'", MAX_TEXT)
    regions_doc = doc.get("regions")
    if not isinstance(regions_doc, list) or not regions_doc:
        raise WorkspaceError(f"{source}: field 'regions': must be a non-empty list of regions")
    regions = [_region(entry, f"{source}: regions[{i}]") for i, entry in enumerate(regions_doc)]
    bounds = doc.get("bounds")
    if bounds is not None:
        if isinstance(bounds, dict) and set(bounds) == {"lo", "hi"}:
            bounds = [bounds["lo"], bounds["hi"]]
        if not (isinstance(bounds, list) and len(bounds) == 2):
            raise WorkspaceError(f"{source}: field 'bounds': expected [lo, hi] or "
                                 "{lo: [...], hi: [...]}")
        bounds = tuple(tuple(_numbers(b, f"{source}: field 'bounds': {side}"))
                       for b, side in zip(bounds, ("lo", "hi"), strict=True))
    dim = doc.get("dim")
    if dim is not None and (not isinstance(dim, int) or isinstance(dim, bool) or dim < 1):
        raise WorkspaceError(f"{source}: field 'dim': must be a positive integer")
    try:
        ws = cls(tuple(regions), bounds=bounds,  # type: ignore[arg-type]
                       name=name, description=description)
    except WorkspaceError as exc:
        raise WorkspaceError(f"{source}: {_clip(str(exc))}") from None
    if dim is not None and ws.dim != dim:
        raise WorkspaceError(f"{source}: field 'dim': says {dim} but the regions are "
                             f"{ws.dim}-D (dimension mismatch)")
    return ws


def _region(entry: Any, where: str) -> Region:
    if not isinstance(entry, dict):
        raise WorkspaceError(f"{where}: expected a mapping with name and kind")
    name = entry.get("name")
    label = f"{where} ({name})" if isinstance(name, str) and len(name) <= MAX_NAME else where
    for key in ("name", "kind"):
        if key not in entry:
            raise WorkspaceError(f"{label}: missing field {key!r}")
    _text(name, f"{label}: field 'name'", MAX_NAME)
    kind = entry["kind"]
    if not isinstance(kind, str) or kind not in _SHAPE:
        raise WorkspaceError(f"{label}: field 'kind': unknown kind {_short(kind)} (expected "
                             "box, disc, ball or polygon)")
    allowed = _COMMON | _SHAPE[kind]
    unknown = _unknown(entry, allowed)
    if unknown:
        raise WorkspaceError(f"{label}: unknown field {_short(unknown[0])} for a {kind} "
                             f"(expected {', '.join(sorted(allowed))})")
    for key in sorted(_SHAPE[kind]):
        if key not in entry:
            raise WorkspaceError(f"{label}: missing field {key!r} for a {kind}")
    props = entry.get("props", [])
    if isinstance(props, str):
        props = [props]
    if not isinstance(props, list):
        raise WorkspaceError(f"{label}: field 'props': must be a list of proposition names")
    for p in props:
        _text(p, f"{label}: field 'props'", MAX_NAME)
    color = entry.get("color")
    if color is not None:
        _text(color, f"{label}: field 'color'", MAX_TEXT)
    aliases = entry.get("aliases", [])
    if isinstance(aliases, str):
        aliases = [aliases]
    if not isinstance(aliases, list):
        raise WorkspaceError(f"{label}: field 'aliases': must be a list of strings, got "
                             f"{_short(aliases)}")
    if len(aliases) > MAX_ALIASES:
        raise WorkspaceError(f"{label}: field 'aliases': at most {MAX_ALIASES} aliases, got "
                             f"{len(aliases)}")
    for i, a in enumerate(aliases):
        _text(a, f"{label}: field 'aliases'[{i}]", MAX_NAME)
        if not a.strip():
            raise WorkspaceError(f"{label}: field 'aliases'[{i}]: must not be empty")
    description = _text(entry.get("description", ""), f"{label}: field 'description'",
                        MAX_TEXT)
    for key in _SHAPE[kind] - {"radius"}:
        if not isinstance(entry[key], list):
            raise WorkspaceError(f"{label}: field {key!r}: must be a list")
    if "radius" in entry and (isinstance(entry["radius"], bool)
                              or not isinstance(entry["radius"], (int, float))):
        raise WorkspaceError(f"{label}: field 'radius': must be a number, got "
                             f"{_short(entry['radius'])}")
    shape: dict[str, Any] = {k: entry[k] for k in _SHAPE[kind]}
    for key in ("lo", "hi", "center"):
        if key in shape:
            shape[key] = tuple(_numbers(shape[key], f"{label}: {key}"))
    if "vertices" in shape:
        shape["vertices"] = tuple(tuple(_numbers(v, f"{label}: vertices[{i}]", count=2))
                                  for i, v in enumerate(shape["vertices"]))
    try:
        return Region(entry["name"], entry["kind"], props=tuple(props), color=color,
                      aliases=tuple(aliases), description=description, **shape)
    except (WorkspaceError, OverflowError) as exc:
        raise WorkspaceError(f"{label}: {_clip(str(exc))}") from None


def save(ws: Workspace, path: Path) -> Path:
    """Write YAML or JSON by suffix, atomically (a failed write leaves an earlier file intact);
    :class:`WorkspaceError` naming the file when it cannot be written."""
    suffix = path.suffix.lower()
    doc = ws.to_dict()
    if suffix == ".json":
        _io.write_text(path, json.dumps(doc, indent=2) + "\n", WorkspaceError)
    elif suffix in (".yaml", ".yml"):
        import yaml

        _io.write_text(path, yaml.safe_dump(doc, sort_keys=False, default_flow_style=None),
                       WorkspaceError)
    else:
        raise WorkspaceError(f"{path}: unsupported workspace format {suffix!r} "
                             "(use .yaml, .yml or .json)")
    return path
