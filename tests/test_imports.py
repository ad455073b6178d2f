"""Import hygiene: only ltlkit._spot imports spot; ``import ltlkit`` (and the CLI and parse)
never import torch, casadi or numba, nor does a small smoothing batch; the grammar file ships
as package data."""
from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
PACKAGE_DIRS = ("ltlkit", "grammar", "synthesis", "neural")
_SPOT_IMPORT = re.compile(r"^\s*(import\s+spot\b|from\s+spot\b)|import_module\(\s*['\"]spot\b",
                          re.MULTILINE)


def _sources():
    for folder in PACKAGE_DIRS:
        yield from sorted((REPO / folder).rglob("*.py"))


def test_only_the_spot_bridge_imports_spot():
    offenders = [str(p.relative_to(REPO)) for p in _sources()
                 if _SPOT_IMPORT.search(p.read_text(encoding="utf-8"))
                 and p.parent != REPO / "ltlkit" / "_spot"]
    assert offenders == []
    assert _SPOT_IMPORT.search((REPO / "ltlkit/_spot/formulas.py").read_text())  # detector works


def _modules_after(code: str) -> set[str]:
    probe = code + "\nimport sys\nprint(' '.join(sys.modules))"
    out = subprocess.run([sys.executable, "-c", probe],
                         capture_output=True, text=True, check=True, cwd=REPO, timeout=120)
    return set(out.stdout.split())


@pytest.mark.parametrize("code", [
    "import ltlkit",
    "import ltlkit; ltlkit.parse('G(a -> F b)').classification",
    "from ltlkit.cli import build_parser; build_parser()",
])
def test_light_imports_never_pull_torch_or_casadi(code):
    loaded = _modules_after(code)
    assert not {"torch", "casadi", "numba", "ray", "rosbags"} & loaded


def test_a_smoothing_batch_loads_neither_osqp_nor_the_compiled_kernel():
    """Plain batches of any size take the batched numpy solver (solver="auto")."""
    loaded = _modules_after("import numpy as np\nfrom ltlkit.synthesis import Smoother\n"
                            "Smoother(20, 0.1, 1.0, 2.0).project(np.zeros((40, 20, 2)))")
    assert not {"osqp", "scipy", "numba"} & loaded


def test_a_tiny_smoothing_batch_needs_no_solver_set_up():
    """A few plain trajectories (ltlkit smooth on one file) take the numpy-only exact path."""
    loaded = _modules_after("import numpy as np\nfrom ltlkit.synthesis import Smoother\n"
                            "y = np.cumsum(np.full((4, 20, 2), 0.3), axis=1)\n"
                            "Smoother(20, 0.1, 1.0, 2.0).project(y)")
    assert not {"osqp", "scipy", "numba", "lark", "spot"} & loaded


def test_import_ltlkit_is_lazy():
    loaded = _modules_after("import ltlkit")
    assert not {"spot", "lark", "ltlkit.formula"} & loaded


def test_grammar_file_is_package_data():
    from importlib import resources
    text = resources.files("ltlkit.grammar").joinpath("ltl.lark").read_text(encoding="utf-8")
    assert "start: formula" in text
    pyproject = (REPO / "pyproject.toml").read_text()
    assert re.search(r'"ltlkit\.grammar"\s*=\s*\[[^\]]*"\*\.lark"', pyproject)
