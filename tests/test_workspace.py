"""Regions, workspaces, the kitchen, workspace files and plotting."""
from __future__ import annotations

import json
import re
from collections import deque
from pathlib import Path

import numpy as np
import pytest

from ltlkit.errors import WorkspaceError
from ltlkit.workspace import DISC_SIDES, Region, Workspace

KITCHEN_NAMES = ["counter", "stove", "burner_left", "burner_right", "knob_left", "knob_right",
                 "pot", "pan", "lid", "cutting_board", "sink", "bowl", "shelf", "onion", "tomato",
                 "carrot", "potato", "celery", "apple", "basil", "salt", "pepper", "oil", "spoon",
                 "knife"]


def _two_boxes() -> Workspace:
    return Workspace((Region.box("a", (0, 0), (0.5, 0.5)),
                      Region.box("b", (0.5, 0), (1, 0.5), props=("warm",)),
                      Region.disc("c", (0.5, 0.75), 0.25, props=("warm",))), name="t")


# --- labeling against hand-computed cases ----------------------------------------------------

@pytest.mark.parametrize("point, true_aps", [
    ((0.25, 0.25), {"a"}),
    ((0.5, 0.25), {"a", "b", "warm"}),        # shared edge: in both (borders inclusive)
    ((0.5, 0.5), {"a", "b", "c", "warm"}),    # corner of a and b, bottom of c's circle
    ((0.75, 0.25), {"b", "warm"}),
    ((0.5, 1.0), {"c", "warm"}),              # top of the circle
    ((0.76, 0.75), set()),                    # just outside the circle (r = 0.25)
    ((0.5 + 0.25 / np.sqrt(2), 0.75 + 0.25 / np.sqrt(2)), {"c", "warm"}),  # on the circle
    ((0.9, 0.9), set()),
    ((0.5, 0.5 - 1e-6), {"a", "b", "warm"}),  # beyond the 1e-9 tolerance of c
])
def test_label_hand_computed(point, true_aps):
    ws = _two_boxes()
    row = ws.label(np.array(point))
    assert ws.aps == ("a", "b", "c", "warm")
    assert {ap for ap, v in zip(ws.aps, row, strict=True) if v} == true_aps


def test_label_shapes_and_batch():
    ws = _two_boxes()
    pts = np.random.default_rng(0).uniform(0, 1, size=(4, 7, 2))  # (B, T, d)
    vals = ws.label(pts)
    assert vals.shape == (4, 7, 4) and vals.dtype == bool
    for b in range(4):
        for t in range(7):
            assert np.array_equal(vals[b, t], ws.label(pts[b, t]))
    # warm is the union of b and c
    assert np.array_equal(vals[..., 3], vals[..., 1] | vals[..., 2])


def test_label_3d_balls_and_boxes():
    ws = Workspace((Region.box("cube", (0, 0, 0), (0.5, 0.5, 0.5)),
                    Region.disc("ball", (0.75, 0.75, 0.75), 0.2)))
    assert ws.dim == 3
    pts = np.array([[0.5, 0.5, 0.5], [0.5, 0.5, 0.51], [0.75, 0.75, 0.95],
                    [0.75, 0.75, 0.951], [0.8, 0.8, 0.8], [0.25, 0.25, 0.25]])
    expect = np.array([[0, 1], [0, 0], [1, 0], [0, 0], [1, 0], [0, 1]], dtype=bool)
    assert ws.aps == ("ball", "cube")
    assert np.array_equal(ws.label(pts), expect)


def test_polygon_contains_and_orientation():
    cw = Region.polygon("tri", [(0, 0), (0, 1), (1, 0)])   # clockwise input
    ccw = Region.polygon("tri", [(0, 0), (1, 0), (0, 1)])
    assert cw.vertices == ((1.0, 0.0), (0.0, 1.0), (0.0, 0.0))  # stored counter-clockwise
    pts = np.array([[0.2, 0.2], [0.5, 0.5], [0.51, 0.5], [0, 0], [-0.01, 0.5]])
    assert cw.contains(pts).tolist() == [True, True, False, True, False]
    assert np.array_equal(cw.contains(pts), ccw.contains(pts))
    assert cw.measure == pytest.approx(0.5)
    np.testing.assert_allclose(cw.centroid, [1 / 3, 1 / 3])


# --- halfspaces ----------------------------------------------------------------------------

def _inside(A, b, pts):
    return np.all(pts @ A.T <= b + 1e-12, axis=-1)


def test_halfspaces_box_and_polygon_are_exact():
    rng = np.random.default_rng(1)
    pts = rng.uniform(-0.2, 1.2, size=(2000, 2))
    for r in (Region.box("b", (0.1, 0.2), (0.6, 0.9)),
              Region.polygon("p", [(0.1, 0.1), (0.9, 0.2), (0.7, 0.8), (0.2, 0.6)])):
        A, b = r.halfspaces()
        np.testing.assert_allclose(np.linalg.norm(A, axis=1), 1.0)
        assert np.array_equal(_inside(A, b, pts), r.contains(pts))


def test_halfspaces_disc_inscribed_polygon():
    r = Region.disc("d", (0.5, 0.4), 0.2)
    A, b = r.halfspaces()
    assert A.shape == (DISC_SIDES, 2)
    pts = np.random.default_rng(2).uniform(0, 1, size=(5000, 2))
    cell = _inside(A, b, pts)
    assert cell.any() and np.all(r.contains(pts[cell]))        # inner: cell within the disc
    assert np.all(_inside(A, b, np.array([[0.5, 0.4]])))
    assert _inside(A, b, pts).mean() > 0.9 * r.contains(pts).mean()  # and not much smaller


def test_halfspaces_ball_3d_inscribed_cube():
    r = Region.disc("ball", (0, 0, 0), 1.0)
    A, b = r.halfspaces()
    assert A.shape == (6, 3)
    np.testing.assert_allclose(b, np.full(6, 1 / np.sqrt(3)))
    corner = np.full((1, 3), 1 / np.sqrt(3))
    assert _inside(A, b, corner).all() and r.contains(corner).all()


def test_sample_inside():
    for r in (Region.disc("d", (0.5, 0.5), 0.1), Region.box("b", (0, 0, 0), (1, 2, 3))):
        s = r.sample(200, rng=0)
        assert s.shape == (200, r.dim) and r.contains(s).all()


# --- the kitchen ---------------------------------------------------------------------------

def test_kitchen_names_and_layout():
    k = Workspace.kitchen()
    assert k is Workspace.resolve("kitchen") and k.dim == 2
    assert sorted(k.names) == sorted(KITCHEN_NAMES)
    assert set(k.aps) == set(KITCHEN_NAMES) | {"hot", "vegetable", "seasoning"}
    assert [r.name for r in k.regions_with("hot")] == ["burner_left", "burner_right"]
    assert k.where((0.1, 0.1)) == ()
    assert set(k.where(k.region("burner_left").centroid)) == {"counter", "stove", "burner_left"}
    for name in ("pot", "pan", "knob_left", "knob_right", "lid"):
        assert "stove" not in k.where(k.region(name).centroid), name
    for r in k.regions:
        assert min(r.bbox[1] - r.bbox[0]) >= 0.05 - 1e-12, r.name


def _reachable_without_stove(k: Workspace, res: float = 0.02) -> np.ndarray:
    xs = np.arange(0, 1 + 1e-9, res)
    grid = np.stack(np.meshgrid(xs, xs, indexing="ij"), axis=-1)  # (n, n, 2)
    labels = k.label(grid)  # (n, n, n_ap)
    blocked = labels[..., k.aps.index("stove")]
    seen = np.zeros(blocked.shape, dtype=bool)
    start = (round(0.1 / res), round(0.1 / res))
    seen[start] = True
    queue = deque([start])
    while queue:
        i, j = queue.popleft()
        for a, b in ((i + 1, j), (i - 1, j), (i, j + 1), (i, j - 1)):
            if 0 <= a < len(xs) and 0 <= b < len(xs) and not seen[a, b] and not blocked[a, b]:
                seen[a, b] = True
                queue.append((a, b))
    return (labels & seen[..., None]).any(axis=(0, 1))  # (n_ap,)


def test_kitchen_reachable_without_stove_on_planner_grid():
    k = Workspace.kitchen()
    reach = dict(zip(k.aps, _reachable_without_stove(k), strict=True))
    assert {ap for ap, ok in reach.items() if not ok} == {"stove", "burner_left",
                                                          "burner_right", "hot"}


def test_kitchen_items_on_shelf_and_burners_in_stove():
    k = Workspace.kitchen()
    shelf, stove = k.region("shelf"), k.region("stove")
    for name in ["onion", "tomato", "carrot", "potato", "celery", "apple", "basil", "salt",
                 "pepper", "oil"]:
        lo, hi = k.region(name).bbox
        assert shelf.contains(np.array([lo, hi])).all(), name
    for name in ("burner_left", "burner_right"):
        assert stove.contains(k.region(name).sample(100, rng=0)).all()


# --- files ---------------------------------------------------------------------------------

@pytest.mark.parametrize("suffix", [".yaml", ".yml", ".json"])
def test_round_trip(tmp_path: Path, suffix: str):
    k = Workspace.kitchen()
    path = k.save(tmp_path / f"k{suffix}")
    back = Workspace.load(path)
    assert back == k and back.content_hash() == k.content_hash()
    assert Workspace.resolve(path) == k


def test_content_hash_changes_with_geometry():
    a = _two_boxes()
    b = Workspace((Region.box("a", (0, 0), (0.5, 0.5)),
                   Region.box("b", (0.5, 0), (1, 0.5), props=("warm",)),
                   Region.disc("c", (0.5, 0.75), 0.24, props=("warm",))), name="t")
    assert a.content_hash() != b.content_hash()


def _write(tmp_path: Path, doc, suffix=".json") -> Path:
    path = tmp_path / f"ws{suffix}"
    path.write_text(json.dumps(doc) if suffix == ".json" and not isinstance(doc, str) else doc)
    return path


BOX = {"name": "a", "kind": "box", "lo": [0, 0], "hi": [0.5, 0.5]}
BAD_FILES = [
    ("unknown field 'colour'", {"regions": [BOX], "colour": 1}),
    ("field 'regions': must be a non-empty list", {"regions": []}),
    (r"regions\[0\] \(a\): unknown field 'radious' for a disc",
     {"regions": [{"name": "a", "kind": "disc", "center": [0.5, 0.5], "radious": 0.1}]}),
    (r"regions\[0\] \(a\): missing field 'radius'",
     {"regions": [{"name": "a", "kind": "disc", "center": [0.5, 0.5]}]}),
    (r"regions\[0\]: missing field 'name'", {"regions": [{"kind": "box"}]}),
    (r"regions\[0\] \(a\): field 'kind': unknown kind 'cone'",
     {"regions": [{"name": "a", "kind": "cone"}]}),
    ("duplicate region name 'a'", {"regions": [BOX, BOX]}),
    ("degenerate box", {"regions": [{**BOX, "hi": [0.5, 0.0]}]}),
    ("degenerate disc", {"regions": [{"name": "d", "kind": "disc", "center": [0.5, 0.5],
                                      "radius": 0}]}),
    ("degenerate polygon", {"regions": [{"name": "p", "kind": "polygon",
                                         "vertices": [[0, 0], [0.5, 0.5], [1, 1]]}]}),
    ("not convex", {"regions": [{"name": "p", "kind": "polygon", "vertices":
                                 [[0, 0], [1, 0], [0.5, 0.2], [1, 1], [0, 1]]}]}),
    ("dimension mismatch", {"regions": [BOX, {"name": "b", "kind": "ball",
                                              "center": [0.5, 0.5, 0.5], "radius": 0.1}]}),
    ("dimension mismatch", {"regions": [{**BOX, "hi": [0.5, 0.5, 0.5]}]}),
    ("dimension mismatch", {"regions": [BOX], "dim": 3}),
    ("extends outside the bounds", {"regions": [{**BOX, "hi": [1.5, 0.5]}]}),
    ("invalid proposition name '2a'", {"regions": [{**BOX, "name": "2a"}]}),
    ("is an LTL keyword", {"regions": [{**BOX, "name": "G"}]}),
    ("props: invalid proposition name", {"regions": [{**BOX, "props": ["hot stuff"]}]}),
    ("field 'radius': must be a number", {"regions": [{"name": "d", "kind": "disc",
                                                       "center": [0.5, 0.5], "radius": "x"}]}),
    ("lo must be a list of numbers", {"regions": [{**BOX, "lo": [0, "x"]}]}),
    ("expected a mapping", [1, 2]),
    ("invalid JSON at line 1", "{regions: "),
    ("empty file", ""),
]


@pytest.mark.parametrize("fragment, doc", BAD_FILES)
def test_bad_workspace_files(tmp_path: Path, fragment: str, doc):
    path = _write(tmp_path, doc)
    with pytest.raises(WorkspaceError, match=fragment) as info:
        Workspace.load(path)
    assert str(path) in str(info.value)


def test_bad_yaml_names_line(tmp_path: Path):
    path = tmp_path / "ws.yaml"
    path.write_text("regions:\n  - {name: a, kind: box\n")
    with pytest.raises(WorkspaceError, match=r"ws.yaml: invalid YAML at line \d+"):
        Workspace.load(path)


@pytest.mark.parametrize("fragment, call", [
    ("file not found", lambda p: Workspace.load(p / "missing.yaml")),
    ("unknown workspace 'kitchn'", lambda p: Workspace.resolve("kitchn")),
    ("got int 123", lambda p: Workspace.resolve(123)),  # type: ignore[arg-type]
    ("got float 0.5", lambda p: Workspace.resolve(0.5)),  # type: ignore[arg-type]
    ("got dict", lambda p: Workspace.resolve({"regions": []})),  # type: ignore[arg-type]
    ("got bytes", lambda p: Workspace.resolve(b"kitchen")),  # type: ignore[arg-type]
    ("unsupported workspace format", lambda p: Workspace.load(p / "w.txt")),
    ("no region 'sto'.*did you mean 'stove'", lambda p: Workspace.kitchen().region("sto")),
    ("no proposition 'hott'", lambda p: Workspace.kitchen().regions_with("hott")),
    ("is 2-D but the points have shape", lambda p: Workspace.kitchen().label(np.zeros((3, 3)))),
    ("has no regions", lambda p: Workspace(())),
    ("a box takes lo and hi, not radius", lambda p: Region("a", "box", lo=(0,), hi=(1,),
                                                            radius=1.0)),
])
def test_bad_workspace_calls(tmp_path: Path, fragment, call):
    with pytest.raises(WorkspaceError, match=fragment):
        call(tmp_path)


# --- plotting ------------------------------------------------------------------------------

def test_plot_draws_regions_and_trajectories(tmp_path: Path):
    import matplotlib
    matplotlib.use("Agg")
    from ltlkit.trajectory import Trajectory

    k = Workspace.kitchen()
    traj = Trajectory(np.linspace([0.1, 0.1], [0.5, 0.21], 20))
    ax = k.plot(trajectories=[traj, traj.points + 0.01], legend=["a", "b"], title="demo")
    assert len(ax.patches) == len(k.regions)
    texts = {t.get_text().replace("\n", " ") for t in ax.texts}
    assert {"stove", "burner left", "cutting board", "onion"} <= texts
    assert len(ax.lines) == 8 and ax.get_title() == "demo"   # 4 artists per trajectory
    ax.figure.savefig(tmp_path / "k.png")
    assert (tmp_path / "k.png").stat().st_size > 10_000
    import matplotlib.pyplot as plt
    plt.close(ax.figure)


# --- helpers used by the monitor, planner and repair -----------------------------------------

def test_membership_where_describe_and_bounds():
    ws = _two_boxes()
    pts = np.array([[[0.25, 0.25], [0.5, 0.5]], [[0.9, 0.9], [1.2, 0.1]]])  # (2, 2, 2)
    m = ws.membership(pts)
    assert m.shape == (2, 2, 3)
    assert m[0, 1].tolist() == [True, True, True] and not m[1].any()
    assert ws.where((0.5, 0.25)) == ("a", "b")
    assert ws.describe((0.75, 0.25)) == "(0.75, 0.25) in b"
    assert ws.describe((0.9, 0.9)) == "(0.90, 0.90) in free space"
    assert ws.in_bounds(pts).tolist() == [[True, True], [True, False]]
    assert Workspace.resolve(ws) is ws


def _with(shape: tuple[int, ...], index: tuple[int, ...], value: float) -> np.ndarray:
    pts = np.full(shape, 0.25)
    pts[index] = value
    return pts


NON_FINITE = [  # (points, words the TrajectoryError must contain)
    (_with((4, 2), (2, 0), np.nan), "step 2: point (nan, 0.25) is not finite"),
    (_with((4, 2), (0, 1), np.inf), "step 0: point (0.25, inf)"),
    (_with((3, 5, 2), (1, 3, 1), -np.inf), "trajectory 1, step 3: point (0.25, -inf)"),
    (_with((2, 3, 5, 2), (1, 2, 4, 0), np.nan), "trajectory (1, 2), step 4"),
    (_with((2,), (1,), np.nan), "the point: point (0.25, nan)"),
    (np.array([[0.25, 0.25], [np.nan, np.nan], [np.inf, 0.1]]), "step 1:"),  # the first one
]


@pytest.mark.parametrize("points, words", NON_FINITE)
def test_non_finite_points_are_rejected_naming_the_first_step(points, words):
    from ltlkit.errors import TrajectoryError

    ws = _two_boxes()
    for call in (ws.label, ws.membership):
        with pytest.raises(TrajectoryError, match=re.escape(words)):
            call(points)


def test_non_finite_raw_points_do_not_reach_a_verdict():
    """The paths that take raw arrays (certificates, batches) used to label NaN as 'in no
    region', so `G !stove` held for a NaN trajectory."""
    from ltlkit.certificate import Certificate
    from ltlkit.errors import TrajectoryError

    kitchen = Workspace.kitchen()
    pts = np.linspace((0.1, 0.1), (0.3, 0.1), 6)
    pts[4] = np.nan
    with pytest.raises(TrajectoryError, match="step 4"):
        Certificate.issue(pts, "G !stove", kitchen, vmax=10.0, amax=100.0, dt=0.1)


def test_regions_are_values():
    a = Region.box("a", [0, 0], [1, 1], props=["x"])
    assert a == Region.box("a", (0, 0), (1.0, 1.0), props=("x",)) and hash(a) == hash(
        Region.box("a", (0, 0), (1, 1), props=("x",)))
    assert Region("b", "ball", center=[0, 0, 0], radius=1).kind == "disc"
    assert a.aps == ("a", "x") and a.measure == 1.0
    assert Region.disc("d", (0, 0, 0), 1).measure == pytest.approx(4 / 3 * np.pi)


def test_example_3d_workspace_file():
    path = Path(__file__).resolve().parents[1] / "examples" / "data" / "lab3d.yaml"
    ws = Workspace.load(path)
    assert ws.dim == 3 and ws.name == "lab3d"
    assert ws.bounds == ((0.0, 0.0, 0.0), (2.0, 1.0, 1.5))
    row = ws.label(np.array([1.4, 0.5, 0.95]))   # the top of the cup ball
    assert {a for a, v in zip(ws.aps, row, strict=True) if v} == {"cup", "graspable"}
    # the cup rests on the table: the touching point is in both (borders inclusive)
    assert ws.where((1.4, 0.5, 0.75)) == ("table", "cup")
    assert ws.where((1.4, 0.5, 0.75 - 1e-6)) == ("table",)


def test_ten_thousand_regions_load_label_and_check(tmp_path: Path):
    """Loading and checking stay linear in the number of regions (no timing asserted)."""
    from ltlkit.monitor import Monitor, check
    from ltlkit.trajectory import Trajectory

    n = 10_000
    regions = [{"name": f"r{i}", "kind": "box", "lo": [(i % 100) / 100, (i // 100) / 100],
                "hi": [(i % 100) / 100 + 0.005, (i // 100) / 100 + 0.005],
                **({"props": ["tag"]} if i % 7 == 0 else {})} for i in range(n)]
    path = tmp_path / "big.json"
    path.write_text(json.dumps({"name": "big", "regions": regions}))
    ws = Workspace.load(path)
    assert len(ws.regions) == n and len(ws.aps) == n + 1 and ws.aps[0] == "r0"
    assert ws.region("r9999").lo == (0.99, 0.99)
    points = np.array([[0.001, 0.001], [0.5, 0.5], [0.992, 0.992], [0.0075, 0.0]])  # (4, 2)
    vals = ws.label(points)  # (4, n + 1)
    assert [tuple(a for a, v in zip(ws.aps, row, strict=True) if v) for row in vals] == [
        ("r0", "tag"), ("r5050",), ("r9999",), ()]
    monitor = Monitor("F r9999 & G !r5051", aps=ws.aps)
    assert monitor.check_batch(vals[None]).satisfied.tolist() == [True]
    verdict = check("F (r5050 & tag)", Trajectory(points), ws)
    assert verdict.verdict == "violated" and "r5050" not in verdict.valuation
    assert check("F (r0 & tag) & F r9999", Trajectory(points), ws).ok


@pytest.mark.parametrize("ws", [Workspace.kitchen(), Workspace((
    Region.box("a", (0.1, 0.1, 0.1), (0.4, 0.5, 0.6)), Region.disc("b", (0.5, 0.5, 0.5), 0.2),
    Region.box("c", (0.3, 0.0, 0.0), (1.0, 0.2, 0.3), props=("hot",))))])
def test_membership_of_all_boxes_at_once_matches_each_region(ws):
    rng = np.random.default_rng(5)
    corners = np.array([v for r in ws.regions if r.kind == "box" for v in (r.lo, r.hi)])
    points = np.concatenate([rng.random((500, ws.dim)), corners,  # borders are inclusive
                             corners + 2e-9, corners - 2e-9])  # (N, d)
    want = np.stack([r.contains(points) for r in ws.regions], axis=1)  # (N, n_regions)
    assert np.array_equal(ws.membership(points), want)
    assert [ws.where(p) for p in points[-40:]] == [
        tuple(r.name for r, v in zip(ws.regions, row, strict=True) if v) for row in want[-40:]]
