"""Load a reference implementation from ../shared/baselines (beside the repository)."""
from __future__ import annotations

import importlib.util
from pathlib import Path
from types import ModuleType

BASELINES = Path(__file__).resolve().parents[2] / "shared" / "baselines"


def load(name: str) -> ModuleType:
    """The baseline module ``name`` (e.g. ``"spot_words"``); exits with a clear message when
    ../shared/baselines is not there (the benchmarks compare against it, ltlkit never needs it)."""
    path = BASELINES / f"{name}.py"
    spec = importlib.util.spec_from_file_location(name, path)
    if not path.is_file() or spec is None or spec.loader is None:
        raise SystemExit(f"baseline {name!r} not found at {path}: the benchmarks need "
                         f"../shared/baselines beside the repository")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module
