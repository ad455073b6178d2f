"""Region aliases and descriptions in workspace files (issue 15): parsing, errors, round trip."""
from __future__ import annotations

import pytest

from ltlkit import Region, Workspace
from ltlkit.errors import WorkspaceError

BASE = {"name": "lab", "regions": [
    {"name": "red_room", "kind": "box", "lo": [0, 0], "hi": [0.4, 0.4],
     "aliases": ["crimson room", "the red one"], "description": "a room painted red"},
    {"name": "red_box", "kind": "disc", "center": [0.7, 0.7], "radius": 0.1}]}


def _doc(**region0: object) -> dict:
    doc = {"name": "lab", "regions": [dict(BASE["regions"][0]), dict(BASE["regions"][1])]}
    doc["regions"][0].update(region0)
    return doc


def test_aliases_and_description_are_read() -> None:
    ws = Workspace.from_dict(BASE, source="lab.yaml")
    r = ws.region("red_room")
    assert r.aliases == ("crimson room", "the red one")
    assert r.description == "a room painted red"
    assert ws.region("red_box").aliases == () and ws.region("red_box").description == ""
    assert ws.aps == ("red_box", "red_room")  # aliases are not propositions


def test_one_alias_as_a_string_and_spaces_collapsed() -> None:
    ws = Workspace.from_dict(_doc(aliases="crimson   room"), source="lab.yaml")
    assert ws.region("red_room").aliases == ("crimson room",)


@pytest.mark.parametrize(("value", "field"), [
    ({"aliases": 3}, "field 'aliases': must be a list of strings"),
    ({"aliases": ["ok", 5]}, "field 'aliases'[1]: must be a string"),
    ({"aliases": ["  "]}, "field 'aliases'[0]: must not be empty"),
    ({"aliases": ["x" * 200]}, "field 'aliases'[0]: longer than 128"),
    ({"aliases": ["room", "Room"]}, "aliases: an alias is given twice"),
    ({"description": ["not", "text"]}, "field 'description': must be a string"),
    ({"aliases": [str(i) for i in range(100)]}, "field 'aliases': at most 64"),
])
def test_bad_fields_name_the_file_region_and_field(value: dict, field: str) -> None:
    with pytest.raises(WorkspaceError) as err:
        Workspace.from_dict(_doc(**value), source="lab.yaml")
    assert str(err.value).startswith("lab.yaml: regions[0] (red_room)")
    assert field in str(err.value)


@pytest.mark.parametrize("suffix", [".yaml", ".json"])
def test_round_trip_through_the_writer(tmp_path, suffix: str) -> None:
    ws = Workspace.from_dict(BASE, source="lab.yaml")
    back = Workspace.load(ws.save(tmp_path / f"lab{suffix}"))
    assert back == ws
    assert back.region("red_room").aliases == ("crimson room", "the red one")
    assert back.region("red_room").description == "a room painted red"


def test_words_do_not_change_the_content_hash() -> None:
    plain = Workspace((Region.box("red_room", (0, 0), (0.4, 0.4)),))
    worded = Workspace((Region.box("red_room", (0, 0), (0.4, 0.4), aliases=("crimson room",),
                                   description="red"),))
    assert plain.content_hash() == worded.content_hash()
    assert plain != worded


def test_region_constructor_validates_words() -> None:
    with pytest.raises(WorkspaceError, match="aliases"):
        Region.box("a", (0, 0), (1, 1), aliases=("",))
    with pytest.raises(WorkspaceError, match="description"):
        Region.box("a", (0, 0), (1, 1), description=3)  # type: ignore[arg-type]


def test_kitchen_has_aliases_and_descriptions() -> None:
    k = Workspace.kitchen()
    assert "chopping board" in k.region("cutting_board").aliases
    assert "frying pan" in k.region("pan").aliases
    assert all(r.description for r in k.regions)
