"""Load a reference implementation from ../shared/baselines (beside the repository)."""
from __future__ import annotations

import importlib.util
import os
from pathlib import Path
from types import ModuleType


def _find() -> Path:
    """``$LTLKIT_BASELINES``, else the first ``shared/baselines`` beside the repository or
    beside one of its parent folders (a worktree may sit one level deeper than the main one)."""
    if os.environ.get("LTLKIT_BASELINES"):
        return Path(os.environ["LTLKIT_BASELINES"])
    parents = Path(__file__).resolve().parents
    for folder in parents[2:]:
        if (folder / "shared" / "baselines").is_dir():
            return folder / "shared" / "baselines"
    return parents[2] / "shared" / "baselines"


BASELINES = _find()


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
