"""The one error hierarchy: library code raises only LtlkitError classes, one per kind of
mistake; a bad start point is the same ConfigError from generate, the planner and the CLI."""
from __future__ import annotations

import ast
import builtins
import math
from pathlib import Path

import numpy as np
import pytest

import ltlkit
from ltlkit.errors import (
    ConfigError,
    DataError,
    FormulaError,
    InternalError,
    LtlkitError,
    MissingDependencyError,
    TrajectoryError,
)

REPO = Path(__file__).resolve().parents[1]
LIBRARY = ("ltlkit", "grammar", "synthesis", "neural")
BUILTIN_ERRORS = frozenset(name for name, value in vars(builtins).items()
                           if isinstance(value, type) and issubclass(value, BaseException))


# -- no builtin exception raised directly ------------------------------------------------------

def _bound_names(tree: ast.Module) -> set[str]:
    """Names a module defines or imports itself (a local class may shadow a builtin)."""
    names: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, (ast.ClassDef, ast.FunctionDef, ast.AsyncFunctionDef)):
            names.add(node.name)
        elif isinstance(node, (ast.Import, ast.ImportFrom)):
            names.update((a.asname or a.name).split(".")[0] for a in node.names)
        elif isinstance(node, ast.Name) and isinstance(node.ctx, ast.Store):
            names.add(node.id)
    return names


def _raised_builtin(node: ast.Raise, bound: set[str]) -> str | None:
    """The builtin exception class ``node`` raises by name (``X``, ``X(...)``,
    ``builtins.X(...)``), else None."""
    exc = node.exc.func if isinstance(node.exc, ast.Call) else node.exc
    if isinstance(exc, ast.Name) and exc.id in BUILTIN_ERRORS and exc.id not in bound:
        return exc.id
    if (isinstance(exc, ast.Attribute) and isinstance(exc.value, ast.Name)
            and exc.value.id == "builtins" and exc.attr in BUILTIN_ERRORS):
        return exc.attr
    return None


def _abstract(fn: ast.FunctionDef | ast.AsyncFunctionDef, in_class: bool) -> bool:
    """A method whose whole body (after a docstring) is ``raise NotImplementedError``."""
    body = list(fn.body)
    if body and isinstance(body[0], ast.Expr) and isinstance(body[0].value, ast.Constant):
        body = body[1:]
    return in_class and len(body) == 1 and isinstance(body[0], ast.Raise)


def _allowed(name: str, node: ast.Raise, fn: ast.AST | None, in_class: bool) -> bool:
    """The precise allow-list: protocol exceptions where the protocol asks for them."""
    fn_name = getattr(fn, "name", None)
    if name == "AttributeError":  # PEP 562 module __getattr__ / attribute protocol
        return fn_name == "__getattr__"
    if name == "StopIteration":  # the iterator protocol
        return fn_name == "__next__"
    if name == "NotImplementedError":  # an abstract method, bare
        bare = isinstance(node.exc, ast.Name) or (
            isinstance(node.exc, ast.Call) and not node.exc.args and not node.exc.keywords)
        return bare and isinstance(fn, (ast.FunctionDef, ast.AsyncFunctionDef)) \
            and _abstract(fn, in_class)
    return False


def _offences(path: Path, root: Path = REPO) -> list[str]:
    tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
    bound = _bound_names(tree)
    found: list[str] = []

    def visit(node: ast.AST, fn: ast.AST | None, in_class: bool) -> None:
        for child in ast.iter_child_nodes(node):
            if isinstance(child, (ast.FunctionDef, ast.AsyncFunctionDef)):
                visit(child, child, isinstance(node, ast.ClassDef))
                continue
            if isinstance(child, ast.Raise) and child.exc is not None:
                name = _raised_builtin(child, bound)
                if name and not _allowed(name, child, fn, in_class):
                    found.append(f"{path.relative_to(root)}:{child.lineno}: raise {name}")
            visit(child, fn, in_class)

    visit(tree, None, False)
    return found


def test_library_raises_no_builtin_exception_directly():
    files = sorted(p for top in LIBRARY for p in (REPO / top).rglob("*.py"))
    assert len(files) > 50  # the walk found the library
    offences = [line for p in files for line in _offences(p)]
    assert not offences, ("raise an LtlkitError subclass (ltlkit/errors.py) instead:\n"
                          + "\n".join(offences))


@pytest.mark.parametrize("source, offending", [
    ("def f():\n    raise ValueError('x')\n", True),
    ("def f():\n    raise KeyError\n", True),
    ("import builtins\ndef f():\n    raise builtins.RuntimeError('x')\n", True),
    ("def __getattr__(name):\n    raise AttributeError(name)\n", False),
    ("def f(name):\n    raise AttributeError(name)\n", True),
    ("class A:\n    def f(self):\n        '''doc'''\n        raise NotImplementedError\n", False),
    ("class A:\n    def f(self):\n        raise NotImplementedError('not yet')\n", True),
    ("def f():\n    raise NotImplementedError\n", True),  # not a method
    ("class A:\n    def __next__(self):\n        raise StopIteration\n", False),
    ("class ValueError(Exception):\n    pass\ndef f():\n    raise ValueError('x')\n", False),
    ("def f(exc):\n    raise exc\n", False),
])
def test_scan_flags_exactly_the_builtin_raises(tmp_path, source, offending):
    path = tmp_path / "m.py"
    path.write_text(source)
    assert bool(_offences(path, tmp_path)) == offending


# -- each error class also is its builtin ------------------------------------------------------

def test_every_error_is_exported_and_subclasses_its_builtin():
    from ltlkit import errors

    for name in errors.__all__:
        cls = getattr(errors, name)
        assert getattr(ltlkit, name) is cls and name in ltlkit.__all__
        assert issubclass(cls, LtlkitError)
        plain = (Exception, BaseException, object)
        assert cls is LtlkitError or any(b.__module__ == "builtins" and b not in plain
                                         for b in cls.__mro__)  # also ValueError, ...
    assert issubclass(InternalError, RuntimeError)


@pytest.mark.parametrize("args, kwargs, message", [
    (("torch", "neural"), {}, "torch is required for this feature: pip install 'ltlkit[neural]'"),
    (("numba",), {}, "numba is required for this feature: pip install numba (a core "
                     "dependency of ltlkit)"),
    (("numba",), {"alternative": "use solver='osqp'"}, "pip install numba (a core dependency "
                                                        "of ltlkit), or use solver='osqp'"),
])
def test_missing_dependency_message(args, kwargs, message):
    err = MissingDependencyError(*args, **kwargs)
    assert message in str(err) and isinstance(err, ImportError) and err.name == args[0]


def test_missing_numba_is_a_missing_dependency(monkeypatch):
    from ltlkit.synthesis import _exact_kernel
    from ltlkit.synthesis.smoother import Smoother

    monkeypatch.setattr(_exact_kernel, "available", lambda: False)
    smoother = Smoother(T=37, dt=0.1, vmax=1.0, amax=4.0, solver="kernel")  # T: no cached kernel
    y = np.linspace(0.0, 1.0, 37)[:, None].repeat(2, axis=1)  # (T, 2)
    with pytest.raises(MissingDependencyError, match=r"pip install numba .*solver='osqp'"):
        smoother.project(y)


# -- bad values to public functions: the typed class, naming the mistake ------------------------

def _automaton(kind):
    from ltlkit.automaton import automaton

    return automaton("F a", kind=kind)


def _render(kind):
    from ltlkit._spot.automata import render

    return render("F a", kind, "hoa")


def _verdict(**change):
    from ltlkit.monitor import Verdict

    args = {"verdict": "satisfied", "semantics": "finite", "step": 0, "valuation": frozenset(),
            "reason": ""}
    return Verdict(**{**args, **change})


def _metric(name, *args, **kwargs):
    from ltlkit.neural.evaluation import metrics

    return getattr(metrics, name)(*args, **kwargs)


def _parse_node(value):
    from ltlkit.grammar.parser import parse_node

    return parse_node(value)


ZEROS = np.zeros((2, 3, 2))  # (B, T, d)

BAD_VALUES = [
    (ConfigError, "kind must be one of 'finite', 'monitor', 'buchi', got 'dfa'",
     lambda: _automaton("dfa")),
    (ConfigError, "kind must be one of 'finite', 'monitor', 'buchi', got 'dfa'",
     lambda: _render("dfa")),
    (ConfigError, "semantics must be 'infinite' or 'finite', got 'lasso'",
     lambda: ltlkit.parse("F a").equivalent("F a", semantics="lasso")),  # type: ignore[arg-type]
    (ConfigError, "semantics must be 'infinite' or 'finite', got 'rv'",
     lambda: ltlkit.parse("G a").implies("a", semantics="rv")),  # type: ignore[arg-type]
    (ConfigError, "verdict must be one of", lambda: _verdict(verdict="maybe")),
    (ConfigError, "semantics must be one of", lambda: _verdict(semantics="ltl")),
    (ConfigError, "step must be >= 0, got -1", lambda: _verdict(step=-1)),
    (FormulaError, "an LTL formula must be a str, got int", lambda: _parse_node(3)),
    (TrajectoryError, r"pred \(2, 3\) does not match ground truth \(2, 3, 2\)",
     lambda: _metric("ade", np.zeros((2, 3)), ZEROS)),
    (TrajectoryError, r"mask \(2, 2\) does not match trajectories \(2, 3\)",
     lambda: _metric("fde", ZEROS, ZEROS, np.ones((2, 2), bool))),
    (TrajectoryError, "at least one real step",
     lambda: _metric("ade", ZEROS, ZEROS, np.zeros((2, 3), bool))),
    (ConfigError, "reduce must be 'mean' or 'best', got 'min'",
     lambda: _metric("ade", ZEROS, ZEROS, reduce="min")),
    (DataError, "1 predictions for 2 references",
     lambda: _metric("exact_match", [["a"]], [["a"], ["b"]])),
    (DataError, "no sequences to score", lambda: _metric("prefix_accuracy", [], [])),
    (DataError, "no sequences to score", lambda: _metric("paren_balance", [])),
    (DataError, "no formulas to score", lambda: _metric("validity", [])),
    (FormulaError, "reference formula 'F \\(' does not parse",
     lambda: _metric("semantic_accuracy", ["F a"], ["F ("])),
]


@pytest.mark.parametrize("error, message, call", BAD_VALUES,
                         ids=[f"{e.__name__}:{m[:30]}" for e, m, _ in BAD_VALUES])
def test_bad_values_raise_typed_errors(error, message, call):
    with pytest.raises(error, match=message):
        call()


def test_bad_model_options_raise_typed_errors():
    pytest.importorskip("torch")
    from ltlkit.neural.models.traj_decoder import TrajectoryDecoder

    kw = {"d_model": 8, "n_heads": 2, "n_layers": 1, "ffn_mult": 2, "dropout": 0.0,
          "horizon": 4}
    with pytest.raises(ConfigError, match="parametrization must be one of"):
        TrajectoryDecoder(**kw, parametrization="angle")  # type: ignore[arg-type]


# -- a bad start point: one class, one message, from every path --------------------------------

BAD_STARTS = [  # (start for the Python API, the same for --start, the words of the message)
    ((2.0, 0.1), "2,0.1", "start (2, 0.1) lies outside the bounds of workspace `kitchen` "
                          "((0, 0) .. (1, 1))"),
    ((0.1,), "0.1", "start must have 2 coordinates for workspace `kitchen`, got 1"),
    ((0.1, 0.2, 0.3), "0.1,0.2,0.3", "start must have 2 coordinates for workspace `kitchen`, "
                                     "got 3"),
    ((math.nan, 0.1), "nan,0.1", "start must be finite, got (nan, 0.1)"),
    ("here", "here", "start must be 2 numbers, got 'here'"),
]


@pytest.mark.parametrize("start, text, message", BAD_STARTS, ids=[t for _, t, _ in BAD_STARTS])
def test_bad_start_is_one_error_from_generate_plan_and_cli(tmp_path, capsys, start, text,
                                                           message):
    from ltlkit.cli import main
    from ltlkit.synthesis import plan
    from ltlkit.workspace import Workspace, validate_start

    kitchen = Workspace.kitchen()
    with pytest.raises(ConfigError) as direct:
        validate_start(kitchen, start)
    assert str(direct.value) == message
    with pytest.raises(ConfigError) as planned:
        plan("F bowl", kitchen, start)
    with pytest.raises(ConfigError) as generated:
        ltlkit.generate(formula="F bowl", workspace="kitchen", start=start)
    assert type(planned.value) is type(generated.value) is ConfigError
    assert str(planned.value) == str(generated.value) == message
    for argv in (["plan", "F bowl", "--start", text],
                 ["generate", "--formula", "F bowl", "--start", text,
                  "--out", str(tmp_path / "t.csv")]):
        assert main(argv) == 2
        assert capsys.readouterr().err == f"ltlkit: error: {message}\n"
