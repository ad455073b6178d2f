"""Helper propositions ltlkit hands to Spot never capture a user's proposition of that name.

``spot.from_ltlf`` / ``spot.to_finite`` rewrite an LTLf formula over an extra ``alive``
proposition; a user proposition (or workspace region) called ``alive`` must keep its meaning
under every semantics. Oracle: Spot itself over infinite words, with its own helper name
(``zzend``) that no test formula uses.
"""
from __future__ import annotations

import itertools
import json
from pathlib import Path

import numpy as np
import pytest
import spot

from ltlkit._spot.formulas import HELPER_AP, fresh_ap
from ltlkit.automaton import automaton
from ltlkit.cli import main
from ltlkit.monitor import INCONCLUSIVE, SATISFIED, VIOLATED, Monitor

#: every helper name ltlkit may introduce: the base name and the fresh names it falls back on
HELPER_NAMES = [HELPER_AP, "_" + HELPER_AP, "__" + HELPER_AP]
ORACLE_END = "zzend"  # the oracle's own from_ltlf helper
FORMULAS = ["F {h}", "G {h}", "X[!] {h}", "X {h}", "{h} U b", "b U {h}", "G(b -> F {h})",
            "F G {h}", "G F {h}", "!{h}", "F(b & X[!] {h})", "{h} W b"]


def _traces(aps: list[str]) -> tuple[np.ndarray, np.ndarray]:
    """Every trace of length 1..3 over ``aps``, padded: vals (B, 3, len(aps)), lengths (B,)."""
    letters = list(itertools.product([False, True], repeat=len(aps)))
    rows, lengths = [], []
    for T in (1, 2, 3):
        for word in itertools.product(letters, repeat=T):
            rows.append(list(word) + [word[-1]] * (3 - T))
            lengths.append(T)
    return np.array(rows, dtype=bool), np.array(lengths)


def _letter(aps: list[str], row: np.ndarray) -> spot.formula:
    return spot.formula.And([spot.formula.ap(a) if v else spot.formula.Not(spot.formula.ap(a))
                             for a, v in zip(aps, row, strict=True)])


def _word(steps: list[spot.formula], cycle: spot.formula) -> spot.twa_graph:
    text = ";".join([f"({s})" for s in steps] + [f"cycle{{{cycle}}}"])
    return spot.parse_word(text).as_automaton()


def _oracle(f: spot.formula, semantics: str, aps: list[str], row: np.ndarray) -> int:
    """Spot's verdict on one trace ``row (T, n_ap)``."""
    letters = [_letter(aps, r) for r in row]
    if semantics == "finite":
        end = spot.formula.ap(ORACLE_END)
        pos = spot.translate(spot.from_ltlf(f, ORACLE_END))
        word = _word([spot.formula.And([end, s]) for s in letters], spot.formula.Not(end))
        return SATISFIED if pos.intersects(word) else VIOLATED
    pos = spot.translate(f)
    if semantics == "lasso":
        return SATISFIED if pos.intersects(_word(letters[:-1], letters[-1])) else VIOLATED
    extended = _word(letters, spot.formula.tt())
    neg = spot.translate(spot.formula.Not(f))
    if not neg.intersects(extended):
        return SATISFIED
    return VIOLATED if not pos.intersects(extended) else INCONCLUSIVE


def test_fresh_ap_avoids_every_proposition():
    f = spot.formula(f"{HELPER_AP} & _{HELPER_AP} & X b")
    name = fresh_ap(f)
    assert name not in {HELPER_AP, "_" + HELPER_AP, "b"}
    assert fresh_ap(spot.formula("b")) == HELPER_AP


@pytest.mark.parametrize("semantics", ["finite", "lasso", "rv"])
@pytest.mark.parametrize("name", HELPER_NAMES)
def test_helper_name_as_user_proposition_matches_spot(name, semantics):
    aps = sorted([name, "b"])
    vals, lengths = _traces(aps)
    for template in FORMULAS:
        text = template.format(h=name)
        batch = Monitor(text, semantics, aps=aps).check_batch(vals, lengths)
        f = spot.formula(text)
        for i, T in enumerate(lengths):
            want = _oracle(f, semantics, aps, vals[i, :T])
            assert batch.codes[i] == want, (text, semantics, vals[i, :T].astype(int).tolist())


@pytest.mark.parametrize("name", HELPER_NAMES)
def test_all_helper_names_together(name):
    """A formula over several helper-like names at once still means what it says."""
    others = [n for n in HELPER_NAMES if n != name]
    text = f"F {name} & G !{others[0]} & (b U {others[1]})"
    m = Monitor(text, "finite")
    trace = [[others[1]], ["b", name]]
    assert m.check(trace).ok
    assert not m.check([[others[1]], ["b"]]).ok          # never `name`
    assert not m.check([[others[1], others[0], name]]).ok  # breaks G !others[0]


@pytest.mark.parametrize("name", HELPER_NAMES)
def test_finite_automaton_of_helper_name_is_that_of_any_name(name):
    for template in FORMULAS:
        mine, plain = automaton(template.format(h=name)), automaton(template.format(h="zq"))
        assert (mine.states, mine.initial, mine.accepting, len(mine.edges)) == \
            (plain.states, plain.initial, plain.accepting, len(plain.edges)), template


# -- through the CLI ---------------------------------------------------------------------

WORKSPACE = f"""name: helpers
bounds: [[0, 0], [1, 1]]
regions:
  - {{name: {HELPER_AP}, kind: box, lo: [0.8, 0.8], hi: [0.95, 0.95]}}
  - {{name: _{HELPER_AP}, kind: box, lo: [0.05, 0.8], hi: [0.2, 0.95]}}
  - {{name: home, kind: box, lo: [0.0, 0.0], hi: [0.2, 0.2]}}
"""


@pytest.fixture
def files(tmp_path: Path) -> dict[str, Path]:
    out = {"ws": tmp_path / "ws.yaml", "away": tmp_path / "away.csv",
           "into": tmp_path / "into.csv", "empty": tmp_path / "empty.json",
           "inside": tmp_path / "inside.json"}
    out["ws"].write_text(WORKSPACE)
    out["away"].write_text("x,y\n0.1,0.1\n0.15,0.12\n0.2,0.15\n0.25,0.2\n")  # never in alive
    out["into"].write_text("x,y\n0.7,0.7\n0.75,0.75\n0.8,0.8\n0.85,0.85\n")  # ends in alive
    out["empty"].write_text(json.dumps([[], []]))
    out["inside"].write_text(json.dumps([[], [HELPER_AP]]))
    return out


@pytest.mark.parametrize("semantics, empty_code", [("finite", 1), ("lasso", 1), ("rv", 1)])
def test_cli_check_trace_with_helper_name(files, capsys, semantics, empty_code):
    f = f"F {HELPER_AP}"
    assert main(["check", f, str(files["empty"]), "--semantics", semantics,
                 "--json"]) == empty_code
    assert json.loads(capsys.readouterr().out)["verdict"] != "satisfied"
    assert main(["check", f, str(files["inside"]), "--semantics", semantics, "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["verdict"] == "satisfied"


@pytest.mark.parametrize("name", [HELPER_AP, "_" + HELPER_AP])
def test_cli_check_workspace_region_named_like_helper(files, capsys, name):
    ws = str(files["ws"])
    assert main(["check", f"F {name}", str(files["away"]), "--workspace", ws]) == 1
    assert capsys.readouterr().out.startswith("violated")
    assert main(["check", f"G !{name}", str(files["away"]), "--workspace", ws]) == 0


def test_cli_smooth_does_not_certify_a_trajectory_outside_the_region(files, capsys, tmp_path):
    out, cert = tmp_path / "out.csv", tmp_path / "cert.json"
    code = main(["smooth", str(files["away"]), "--vmax", "1", "--amax", "5", "--formula",
                 f"F {HELPER_AP}", "--workspace", str(files["ws"]), "--out", str(out),
                 "--certificate", str(cert)])
    capsys.readouterr()
    assert code == 1
    assert not cert.exists() and not out.exists()


def test_cli_smooth_certifies_a_trajectory_that_enters_the_region(files, capsys, tmp_path):
    out, cert = tmp_path / "out.csv", tmp_path / "cert.json"
    code = main(["smooth", str(files["into"]), "--vmax", "1", "--amax", "5", "--formula",
                 f"F {HELPER_AP} & G !_{HELPER_AP}", "--workspace", str(files["ws"]),
                 "--out", str(out), "--certificate", str(cert)])
    capsys.readouterr()
    assert code == 0
    assert json.loads(cert.read_text())["verdict"] == "satisfied"
    points = np.loadtxt(out, delimiter=",", skiprows=1)[:, :2]  # (T, 2)
    inside = np.all((points >= 0.8 - 1e-9) & (points <= 0.95 + 1e-9), axis=1)
    assert inside.any()  # the geometry, not the monitor, says it enters the region
