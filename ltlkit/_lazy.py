"""Lazy public names for a package ``__init__`` (PEP 562), shared by ltlkit, ltlkit.grammar
and ltlkit.neural: a name's module is imported the first time the name is touched, then
cached in the package, so importing a package never pulls in torch, casadi or Spot."""
from __future__ import annotations

import importlib
import sys
from collections.abc import Callable
from typing import Any


def lazy_exports(package: str, exports: dict[str, str], names: list[str], *,
                 prefix: str = "") -> tuple[Callable[[str], Any], Callable[[], list[str]]]:
    """``(__getattr__, __dir__)`` for ``package``: ``exports`` maps a public name to the module
    (``prefix + module``) that defines it; ``names`` is the package's ``__all__``."""

    def __getattr__(name: str) -> Any:
        module = exports.get(name)
        if module is None:
            raise AttributeError(f"module {package!r} has no attribute {name!r}")
        value = getattr(importlib.import_module(prefix + module), name)
        setattr(sys.modules[package], name, value)
        return value

    def __dir__() -> list[str]:
        return names

    return __getattr__, __dir__
