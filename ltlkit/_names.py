"""Proposition-name rules, shared by regions, traces and trajectories (imports no ltlkit type).

An atomic proposition is an identifier that Spot reads back unchanged: letters, digits and
``_``, not starting with a digit, and not an LTL keyword.
"""
from __future__ import annotations

import re

__all__ = ["AP_PATTERN", "check_ap_name"]

#: What an atomic proposition may be called (an identifier; Spot reads it back unchanged).
AP_PATTERN = re.compile(r"[A-Za-z_][A-Za-z0-9_]*\Z")
_RESERVED = frozenset({"true", "false", "F", "G", "X", "U", "R", "W", "M"})


def check_ap_name(name: object) -> str | None:
    """Why ``name`` cannot be an atomic proposition, or None when it can."""
    if not isinstance(name, str):
        return f"proposition {name!r} is not a string"
    if not AP_PATTERN.match(name):
        return (f"invalid proposition name {name!r} (letters, digits and _, not starting "
                "with a digit)")
    if name in _RESERVED:
        return f"proposition name {name!r} is an LTL keyword"
    return None
