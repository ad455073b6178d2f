"""Kitchen v2 episodes: layouts, scenes, geometric gestures, demonstrations, splits, leak tests."""
from __future__ import annotations

import inspect
import itertools

import numpy as np
import pytest

from ltlkit.errors import ConfigError, WorkspaceError
from ltlkit.monitor import check
from ltlkit.neural.data import gestures
from ltlkit.neural.data.demonstrations import START_CLUSTERS, DemoGenerator
from ltlkit.neural.data.episodes import EpisodeMaker, planning_view
from ltlkit.neural.data.kitchen import DatasetConfig, KitchenDataset
from ltlkit.neural.data.layouts import (
    LayoutConfig,
    check_layout,
    instances,
    layout_id,
    random_layout,
    region_class,
)
from ltlkit.neural.data.leaks import content_words, jaccard, leak_pairs, max_cosine
from ltlkit.neural.data.phrasing import clean_utterance
from ltlkit.neural.data.references import DEICTIC, pool
from ltlkit.neural.data.scenes import class_colors, render_scene
from ltlkit.neural.data.tasks import TASKS, task
from ltlkit.region import Region
from ltlkit.trajectory import Trajectory
from ltlkit.workspace import Workspace

SMALL = DatasetConfig(participants=6, tasks_per_session=(2, 5), p_deictic=0.25)
SPLITS = ("train", "val", "test")


@pytest.fixture(scope="module")
def data(tmp_path_factory):
    return KitchenDataset.build(72, seed=3, config=SMALL,
                                plan_cache=tmp_path_factory.mktemp("plans"))


@pytest.fixture(scope="module")
def layouts():
    rng = np.random.default_rng(5)
    return [random_layout(rng) for _ in range(40)]


# -- layouts -------------------------------------------------------------------------------

def test_layouts_are_valid_distinct_and_deterministic(layouts):
    kitchen = Workspace.kitchen()
    assert len({layout_id(w) for w in layouts}) == len(layouts)
    assert all(layout_id(w) != layout_id(kitchen) for w in layouts)
    again = random_layout(np.random.default_rng(5))
    assert again == layouts[0] and layout_id(again) == layout_id(layouts[0])
    counter, shelf = kitchen.region("counter"), kitchen.region("shelf")
    for ws in layouts:
        check_layout(ws)  # starts free, no overlaps, corridors beside avoided regions
        for r in ws.regions:
            if r.name in ("counter", "shelf"):
                continue
            holder = shelf if r.bbox[0][1] >= shelf.bbox[0][1] else counter
            lo, hi = r.bbox
            assert np.all(lo >= holder.bbox[0] - 1e-9) and np.all(hi <= holder.bbox[1] + 1e-9), \
                (r.name, holder.name)
        stove = ws.region("stove")
        for side in ("left", "right"):  # burners stay inside the stove
            c = ws.region(f"burner_{side}").centroid
            assert stove.contains(c)
        if {"pan", "pot"} <= set(ws.names):  # the pan left of the stove, the pot right
            assert ws.region("pan").centroid[0] < stove.centroid[0] < \
                ws.region("pot").centroid[0]


def test_layouts_move_resize_drop_and_duplicate(layouts):
    kitchen = Workspace.kitchen()
    moved = [np.linalg.norm(w.region("stove").centroid - kitchen.region("stove").centroid)
             for w in layouts]
    assert max(moved) > 0.02
    radii = {w.region("pot").radius for w in layouts if "pot" in w.names}
    assert len(radii) > 10
    absent = [set(kitchen.names) - set(w.names) for w in layouts]
    assert any(absent) and all(len(a) <= LayoutConfig().max_absent for a in absent)
    copies = [r for w in layouts for r in w.regions if r.name not in kitchen.names]
    assert any(r.name == "bowl_2" for r in copies)
    for r in copies:  # a distractor carries its class, looks like it and counts as it
        cls = region_class(r)
        assert cls in kitchen.names and cls in r.props and r.name.startswith(cls + "_")
    ws = next(w for w in layouts if "bowl_2" in w.names)
    assert [r.name for r in instances(ws, "bowl")] == ["bowl", "bowl_2"]
    inside = ws.region("bowl_2").centroid
    assert ws.label(inside[None])[0, ws.aps.index("bowl")]


def test_layouts_keep_what_the_task_needs():
    rng = np.random.default_rng(1)
    cfg = LayoutConfig(p_absent=1.0, max_absent=20)
    for t in TASKS[:6]:
        ws = random_layout(rng, keep=t.formula.aps, config=cfg)
        assert set(t.formula.aps) <= set(ws.aps)


@pytest.mark.parametrize("kwargs, message", [
    ({"p_absent": 1.5}, "p_absent"), ({"copies": ()}, "copies"), ({"scale": (1.2, 0.9)}, "scale"),
])
def test_layout_config_validation(kwargs, message):
    with pytest.raises(ConfigError, match=message):
        LayoutConfig(**kwargs)


def test_check_layout_refuses_overlaps_and_a_blocked_start():
    kitchen = Workspace.kitchen()
    bad = Workspace((*kitchen.regions, Region.disc("bowl_2", (0.26, 0.60), 0.05,
                                                   props=("bowl",))))
    with pytest.raises(WorkspaceError, match="closer than"):
        check_layout(bad)
    blocked = Workspace((*kitchen.regions, Region.disc("bowl_2", START_CLUSTERS[1], 0.03,
                                                       props=("bowl",))))
    with pytest.raises(WorkspaceError, match="not free"):
        check_layout(blocked)


def test_planning_view_sends_the_plan_to_the_referent(layouts):
    ws = next(w for w in layouts if "bowl_2" in w.names)
    view = planning_view(ws, "bowl", "bowl_2")
    assert [r.name for r in instances(view, "bowl")] == ["bowl_2"]
    gen = DemoGenerator(view)
    pts = gen.plan_points("F bowl", START_CLUSTERS[0])
    assert ws.region("bowl_2").contains(pts[-1])


# -- scenes --------------------------------------------------------------------------------

def test_scene_is_a_top_down_image_of_the_layout(layouts):
    ws = next(w for w in layouts if "bowl_2" in w.names)
    img = render_scene(ws)
    assert img.shape == (64, 64, 3) and img.dtype == np.uint8
    np.testing.assert_array_equal(img, render_scene(ws))  # a pure function of the layout
    assert not np.array_equal(img, render_scene(layouts[1]))

    def pixel(point):  # row 0 is the top (high y)
        x, y = point
        return img[int((1 - y) * 64), int(x * 64)].astype(float)

    colors = class_colors()
    for name in ("bowl", "bowl_2", "stove", "sink"):  # a distractor has its class's colour
        want = np.array(colors[region_class(ws.region(name))], dtype=float)
        assert np.abs(pixel(ws.region(name).centroid) - want).max() < 40, name
    with pytest.raises(ConfigError, match="size"):
        render_scene(ws, size=4)


# -- gestures ------------------------------------------------------------------------------

def _angle(gesture, target):
    elbow, ray = gestures.pointing_ray(gesture)
    to = np.asarray(target) - elbow
    return np.degrees(np.arccos(np.clip(ray @ to / np.linalg.norm(to), -1, 1)))


def test_pointing_aims_at_the_referent():
    rng = np.random.default_rng(0)
    errors = []
    for _ in range(50):
        target = rng.uniform([0.05, 0.2], [0.95, 0.95])
        person = gestures.Person.sample(rng)
        g = gestures.point_at(target, rng, person=person)
        assert g.shape[1:] == (18, 3) and 18 <= len(g) <= 60
        errors.append(_angle(g, target))
    assert np.median(errors) < 3 and max(errors) < 10, max(errors)


def test_mime_moves_the_hand_along_the_motion():
    rng = np.random.default_rng(2)
    path = np.array([[0.2, 0.85], [0.7, 0.35]])
    g = gestures.mime(path, rng, frames=40, noise=0.0)
    wrist = g[:, 4 if g[:, 4, 0].std() > g[:, 7, 0].std() else 7, :2]
    hold = wrist[int(0.75 * 40)] - wrist[int(0.35 * 40)]
    motion = path[1] - path[0]
    assert hold @ motion / (np.linalg.norm(hold) * np.linalg.norm(motion)) > 0.9


def test_no_label_reaches_the_gesture_functions():
    for fn in (gestures.point_at, gestures.mime, gestures.synth_gesture):
        params = inspect.signature(fn).parameters
        assert not {"task", "action", "object", "label", "instruction", "text"} & set(params)
        assert all("str" not in str(p.annotation) for p in params.values()), fn.__name__


def test_dataset_gestures_point_at_their_referent(data):
    deictic = [s for s in data if s.referential == "deictic"]
    assert deictic and all(s.gesture is not None for s in deictic)
    errors = [_angle(s.gesture, s.workspace.region(s.referent).centroid) for s in deictic]
    assert np.median(errors) < 5, errors


# -- demonstrations ------------------------------------------------------------------------

def test_demonstrations_are_verified_distinct_and_end_in_varied_goals(data):
    for s in data:
        assert check(s.formula, s.trajectory, s.workspace).ok, s.uid
        goal = task(s.task).goal
        assert s.workspace.label(s.trajectory.points[-1:])[0, s.workspace.aps.index(goal)]
    pts = np.stack([s.trajectory.points for s in data])  # (N, 50, 2)
    for i, j in itertools.combinations(range(len(pts)), 2):
        assert np.abs(pts[i] - pts[j]).max() > 1e-3, (i, j)  # no demonstration shared
    ends = {}
    for s in data:
        ends.setdefault(s.task, set()).add(tuple(np.round(s.trajectory.points[-1], 3)))
    assert all(len(v) == sum(s.task == k for s in data) for k, v in ends.items())


def test_episode_maker_is_a_function_of_its_generator():
    maker = EpisodeMaker(DemoGenerator())
    t = task("PourFromPotToBowl")
    a = maker.make(t, np.random.default_rng([4, 2]), cluster=1)
    b = maker.make(t, np.random.default_rng([4, 2]), cluster=1)
    assert a.layout == b.layout and a.referent == b.referent
    np.testing.assert_array_equal(a.points, b.points)
    assert check(t.formula, Trajectory(a.points), a.layout).ok
    assert a.layout.region(a.referent).contains(a.points).any()  # it visits the referent


# -- splits and leaks ----------------------------------------------------------------------

def test_splits_by_layout_speaker_and_phrasing(data):
    by = {name: data.split(name) for name in SPLITS}
    assert all(by.values())
    for a, b in itertools.combinations(SPLITS, 2):
        assert not {s.layout_id for s in by[a]} & {s.layout_id for s in by[b]}
        assert not {s.participant for s in by[a]} & {s.participant for s in by[b]}
    assert len({s.layout_id for s in data}) == len(data)  # every episode its own layout
    for s in by["val"] + by["test"]:  # held-out and deictic phrasings of their own split
        t = task(s.task)
        cores = pool(t, s.split) + DEICTIC[t.action][s.split]
        assert s.referential == "scene" or any(
            content_words(c.replace("{goal}", t.goal.replace("_", " ")))
            <= content_words(s.instruction) for c in cores), (s.split, s.instruction)


def _texts(data, *names):
    return [s.instruction for name in names for s in data.split(name)]


def test_no_cleaned_utterance_or_near_duplicate_shared_across_splits(data):
    for test, train in ((("test",), ("train", "val")), (("val",), ("train",))):
        a, b = _texts(data, *test), _texts(data, *train)
        assert not {clean_utterance(t) for t in a} & {clean_utterance(t) for t in b}
        assert leak_pairs(a, b) == []
    assert jaccard(content_words("chop up that tomato"), content_words("chop the tomato")) == 1


def test_no_near_duplicate_phrasing_by_embedding(data):
    pytest.importorskip("sentence_transformers")
    from ltlkit.neural.data.embeddings import Embedder

    embedder = Embedder(cache=False, progress=False)
    test = embedder.encode(_texts(data, "test"))
    train = embedder.encode(_texts(data, "train", "val"))
    assert max_cosine(test, train).max() < 0.95
    val = embedder.encode(_texts(data, "val"))
    assert max_cosine(val, embedder.encode(_texts(data, "train"))).max() < 0.95


def test_referential_utterances_of_every_kind(data):
    kinds = {s.referential for s in data}
    assert {"deictic", "session"} <= kinds
    for s in data:
        if s.referential == "deictic":
            assert task(s.task).object not in clean_utterance(s.instruction).replace(" ", "_")
        if s.referential == "scene":  # "the other bowl": the referent is not the nearest
            regions = instances(s.workspace, s.object)
            start = s.trajectory.points[0]
            nearest = min(regions, key=lambda r: float(np.linalg.norm(r.centroid - start)))
            assert len(regions) > 1 and nearest.name != s.referent


def test_version_one_is_kept_behind_the_flag():
    data = KitchenDataset.build(8, seed=0, config=DatasetConfig(version=1, participants=3))
    ws = Workspace.kitchen()
    assert all(s.workspace == ws and s.scene is None for s in data)
    assert all(check(s.formula, s.trajectory, ws).ok for s in data)


def test_workers_draw_the_same_episodes(tmp_path):
    one = KitchenDataset.build(8, seed=4, config=DatasetConfig(participants=3),
                               plan_cache=tmp_path)
    two = KitchenDataset.build(8, seed=4, config=DatasetConfig(participants=3, workers=2))
    assert [s.layout_id for s in one] == [s.layout_id for s in two]
    assert [s.instruction for s in one] == [s.instruction for s in two]
    for a, b in zip(one, two, strict=True):
        np.testing.assert_array_equal(a.trajectory.points, b.trajectory.points)
    assert two.stats["plans"] == 8  # the workers' statistics come back
