"""Workspace files (YAML or JSON): parsing with field-level errors, and writing.

The schema is documented in ``docs/workspace.md``. Every error names the source file and the
field, e.g. ``kitchen.yaml: regions[3] (pot): radius: must be a number``.
"""
from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from ltlkit import _io
from ltlkit.errors import WorkspaceError
from ltlkit.region import Region
from ltlkit.workspace import Workspace

__all__ = ["from_dict", "load", "parse_text", "save"]

_TOP = {"name", "description", "bounds", "regions", "dim"}
_COMMON = {"name", "kind", "props", "color"}
_SHAPE = {"box": {"lo", "hi"}, "disc": {"center", "radius"}, "ball": {"center", "radius"},
          "polygon": {"vertices"}}


def load(path: Path) -> Workspace:
    """Read a ``.yaml``/``.yml``/``.json`` file."""
    suffix = path.suffix.lower()
    if suffix not in (".yaml", ".yml", ".json"):
        raise WorkspaceError(f"{path}: unsupported workspace format {suffix!r} "
                             "(use .yaml, .yml or .json)")
    text = _io.read_text(path, WorkspaceError) if path.exists() else None
    if text is None:
        raise WorkspaceError(f"{path}: file not found")
    return parse_text(text, str(path), "json" if suffix == ".json" else "yaml",
                      default_name=path.stem)


def parse_text(text: str, source: str, fmt: str, *, default_name: str = "workspace") -> Workspace:
    """Parse YAML or JSON text; ``source`` names it in errors."""
    if not text.strip():
        raise WorkspaceError(f"{source}: empty file")
    if fmt == "json":
        try:
            doc = json.loads(text)
        except json.JSONDecodeError as exc:
            raise WorkspaceError(f"{source}: invalid JSON at line {exc.lineno}, column "
                                 f"{exc.colno}: {exc.msg}") from None
    else:
        import yaml

        loader = getattr(yaml, "CSafeLoader", yaml.SafeLoader)
        try:
            doc = yaml.load(text, Loader=loader)  # a safe loader (C if available)
        except yaml.YAMLError as exc:
            mark = getattr(exc, "problem_mark", None)
            where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark else ""
            problem = getattr(exc, "problem", None) or str(exc)
            raise WorkspaceError(f"{source}: invalid YAML{where}: {problem}") from None
    return from_dict(doc, source, default_name=default_name)


def from_dict(doc: Any, source: str, *, default_name: str = "workspace") -> Workspace:
    """Validate a document field by field and build the Workspace."""
    if not isinstance(doc, dict):
        raise WorkspaceError(f"{source}: expected a mapping with 'regions', got "
                             f"{type(doc).__name__}")
    unknown = sorted(set(doc) - _TOP)
    if unknown:
        raise WorkspaceError(f"{source}: unknown field {unknown[0]!r} (expected one of "
                             f"{', '.join(sorted(_TOP))})")
    name = doc.get("name", default_name)
    if not isinstance(name, str) or not name:
        raise WorkspaceError(f"{source}: field 'name': must be a non-empty string")
    description = doc.get("description", "")
    if not isinstance(description, str):
        raise WorkspaceError(f"{source}: field 'description': must be a string")
    regions_doc = doc.get("regions")
    if not isinstance(regions_doc, list) or not regions_doc:
        raise WorkspaceError(f"{source}: field 'regions': must be a non-empty list of regions")
    regions = [_region(entry, f"{source}: regions[{i}]") for i, entry in enumerate(regions_doc)]
    bounds = doc.get("bounds")
    if bounds is not None:
        if isinstance(bounds, dict) and set(bounds) == {"lo", "hi"}:
            bounds = (bounds["lo"], bounds["hi"])
        if not (isinstance(bounds, (list, tuple)) and len(bounds) == 2):
            raise WorkspaceError(f"{source}: field 'bounds': expected [lo, hi] or "
                                 "{lo: [...], hi: [...]}")
    dim = doc.get("dim")
    if dim is not None and (not isinstance(dim, int) or isinstance(dim, bool) or dim < 1):
        raise WorkspaceError(f"{source}: field 'dim': must be a positive integer")
    try:
        ws = Workspace(tuple(regions), bounds=bounds,  # type: ignore[arg-type]
                       name=name, description=description)
    except WorkspaceError as exc:
        raise WorkspaceError(f"{source}: {exc}") from None
    if dim is not None and ws.dim != dim:
        raise WorkspaceError(f"{source}: field 'dim': says {dim} but the regions are "
                             f"{ws.dim}-D (dimension mismatch)")
    return ws


def _region(entry: Any, where: str) -> Region:
    if not isinstance(entry, dict):
        raise WorkspaceError(f"{where}: expected a mapping with name and kind")
    label = f"{where} ({entry['name']})" if isinstance(entry.get("name"), str) else where
    for key in ("name", "kind"):
        if key not in entry:
            raise WorkspaceError(f"{label}: missing field {key!r}")
    kind = entry["kind"]
    if kind not in _SHAPE:
        raise WorkspaceError(f"{label}: field 'kind': unknown kind {kind!r} (expected box, "
                             "disc, ball or polygon)")
    allowed = _COMMON | _SHAPE[kind]
    unknown = sorted(set(entry) - allowed)
    if unknown:
        raise WorkspaceError(f"{label}: unknown field {unknown[0]!r} for a {kind} (expected "
                             f"{', '.join(sorted(allowed))})")
    for key in sorted(_SHAPE[kind]):
        if key not in entry:
            raise WorkspaceError(f"{label}: missing field {key!r} for a {kind}")
    props = entry.get("props", [])
    if isinstance(props, str):
        props = [props]
    if not isinstance(props, list):
        raise WorkspaceError(f"{label}: field 'props': must be a list of proposition names")
    color = entry.get("color")
    if color is not None and not isinstance(color, str):
        raise WorkspaceError(f"{label}: field 'color': must be a string")
    for key in _SHAPE[kind] - {"radius"}:
        if not isinstance(entry[key], list):
            raise WorkspaceError(f"{label}: field {key!r}: must be a list")
    if "radius" in entry and (isinstance(entry["radius"], bool)
                              or not isinstance(entry["radius"], (int, float))):
        raise WorkspaceError(f"{label}: field 'radius': must be a number, got "
                             f"{entry['radius']!r}")
    shape = {k: entry[k] for k in _SHAPE[kind]}
    if "vertices" in shape:
        shape["vertices"] = tuple(tuple(v) if isinstance(v, list) else v
                                  for v in shape["vertices"])
    try:
        return Region(entry["name"], kind, props=tuple(props), color=color, **shape)
    except WorkspaceError as exc:
        raise WorkspaceError(f"{label}: {exc}") from None


def save(ws: Workspace, path: Path) -> Path:
    """Write YAML or JSON by suffix."""
    suffix = path.suffix.lower()
    doc = ws.to_dict()
    if suffix == ".json":
        path.write_text(json.dumps(doc, indent=2) + "\n")
    elif suffix in (".yaml", ".yml"):
        import yaml

        path.write_text(yaml.safe_dump(doc, sort_keys=False, default_flow_style=None))
    else:
        raise WorkspaceError(f"{path}: unsupported workspace format {suffix!r} "
                             "(use .yaml, .yml or .json)")
    return path
