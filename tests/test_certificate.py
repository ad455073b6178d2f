"""Certificates: issue, JSON round trip, and verify() catching every kind of mismatch."""
from __future__ import annotations

import dataclasses
import json
import re

import numpy as np
import pytest

from ltlkit.certificate import Certificate
from ltlkit.errors import DataError
from ltlkit.region import Region
from ltlkit.trajectory import Trajectory
from ltlkit.workspace import Workspace

FORMULA = "G !box & F goal"


@pytest.fixture(scope="module")
def ws() -> Workspace:
    return Workspace((Region.box("box", (0.4, 0.4), (0.6, 0.6)),
                      Region.box("goal", (0.8, 0.8), (1.0, 1.0))),
                     bounds=((0.0, 0.0), (1.0, 1.0)), name="cert-test")


@pytest.fixture(scope="module")
def traj() -> Trajectory:
    t = np.linspace(0, 1, 30)[:, None]
    pts = np.hstack([0.1 + 0.8 * t, 0.1 + 0.8 * t ** 3])  # below the box, ends in goal
    return Trajectory(pts, dt=0.1)


@pytest.fixture(scope="module")
def cert(traj, ws) -> Certificate:
    return Certificate.issue(traj, FORMULA, ws, vmax=5.0, amax=20.0, solver_statuses=("solved",))


def test_issue_records_the_monitor_and_bounds(cert, traj, ws):
    assert cert.verdict == "satisfied" and cert.ok
    assert cert.workspace == "cert-test" and cert.workspace_hash == ws.content_hash()
    assert cert.length == 30 and cert.dt == pytest.approx(0.1)
    assert cert.bounds_ok and 0 < cert.max_speed <= 5.0
    assert cert.ltlkit_version
    assert cert.verify(traj, ws) == []


def test_json_round_trip(cert, tmp_path):
    assert Certificate.from_json(cert.to_json()) == cert
    path = cert.save(tmp_path / "c.json")
    assert Certificate.load(path) == cert
    assert json.loads(path.read_text())["schema"] == "ltlkit.certificate/1"


def test_verify_catches_a_moved_point(cert, traj, ws):
    pts = np.array(traj.points)
    pts[15] = (0.5, 0.5)  # inside the forbidden box
    problems = cert.verify(Trajectory(pts, dt=0.1), ws)
    assert any("monitor says violated" in p for p in problems)
    assert any("max speed" in p for p in problems)


def test_verify_catches_another_workspace(cert, traj, ws):
    other = Workspace((Region.box("box", (0.0, 0.0), (0.6, 0.6)),
                       Region.box("goal", (0.8, 0.8), (1.0, 1.0))),
                      bounds=((0.0, 0.0), (1.0, 1.0)), name="cert-test")
    problems = cert.verify(traj, other)
    assert problems and "hash" in problems[0]


def test_verify_catches_dt_length_and_bounds(cert, traj, ws):
    assert any("dt" in p for p in cert.verify(Trajectory(traj.points, dt=0.2), ws))
    assert any("points" in p for p in cert.verify(traj.points[:-1], ws))
    strict = dataclasses.replace(cert, vmax=0.5)
    assert any("exceeds the bound" in p for p in strict.verify(traj, ws))


def test_verify_catches_a_false_verdict(cert, traj, ws):
    forged = dataclasses.replace(cert, verdict="violated")
    assert any("certificate says violated" in p for p in forged.verify(traj, ws))


def test_a_violating_trajectory_is_certified_as_violated(ws):
    pts = np.linspace((0.1, 0.1), (0.5, 0.5), 10)  # ends in the box
    cert = Certificate.issue(pts, FORMULA, ws, vmax=10, amax=10, dt=0.1)
    assert cert.verdict == "violated" and not cert.ok
    assert cert.verify(pts, ws) == []


BAD_DOCS = [
    ("invalid JSON at line 1", "{"),
    ("key 'verdict' given twice", '{"verdict": "violated", "verdict": "satisfied"}'),
    ("nested too deeply", "[" * 100_000),
    ("must be a JSON object", "[1, 2]"),
    ("unknown certificate schema", '{"schema": "other/9"}'),
    ("lacks field", '{"formula": "a"}'),
]


@pytest.mark.parametrize(("message", "text"), BAD_DOCS)
def test_bad_json_raises(message, text):
    with pytest.raises(DataError, match=message):
        Certificate.from_json(text)


@pytest.mark.parametrize(("field", "value", "message"), [
    ("verdict", "maybe", "'verdict'"),
    ("semantics", "weird", "'semantics'"),
    ("norm", "l1", "'norm'"),
    ("vmax", -1.0, "'vmax'"),
    ("step", -2, "'step'"),
    ("bounds_ok", "yes", "'bounds_ok'"),
    ("max_speed", "fast", "'max_speed'"),
    ("workspace_hash", 7, "'workspace_hash'"),
    ("extra", 1, "unknown certificate field"),
])
def test_bad_fields_raise(cert, field, value, message):
    doc = cert.to_dict() | {field: value}
    with pytest.raises(DataError, match=message):
        Certificate.from_dict(doc)


def test_load_missing_file_raises(tmp_path):
    with pytest.raises(DataError, match="cannot read certificate"):
        Certificate.load(tmp_path / "absent.json")


@pytest.mark.parametrize("name", ["missing/c.json", "folder", "missing/deeper/c.json"])
def test_save_where_it_cannot_write_raises_naming_the_file(cert, tmp_path, name):
    (tmp_path / "folder").mkdir()
    path = tmp_path / name
    with pytest.raises(DataError, match=re.escape(f"{path}: cannot write (")):
        cert.save(path)
