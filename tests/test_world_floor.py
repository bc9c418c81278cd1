"""Floor plans: bundled floors load and make sense; broken files fail with precise messages."""

from __future__ import annotations

import copy
import json
from pathlib import Path

import numpy as np
import pytest

from dmarm_gym.world import Floor
from dmarm_gym.world.floor import FLOOR_DIR


def _raw(name: str) -> dict:
    return json.loads((FLOOR_DIR / f"{name}.json").read_text())


def _write(tmp_path: Path, data: dict, name: str = "broken.json") -> Path:
    p = tmp_path / name
    p.write_text(json.dumps(data))
    return p


def test_bundled_floors_are_listed_and_load() -> None:
    assert {"office", "office_b"} <= set(Floor.bundled())
    office = Floor.load("office")
    assert office.place_names == ("study area", "corridor", "rest area")
    other = Floor.load("office_b")
    assert set(other.place_names).isdisjoint(office.place_names)


def test_office_layout_matches_the_paper_floor() -> None:
    f = Floor.load("office")
    study, corridor, rest = f.regions
    w, h = np.ptp(study.polygon, axis=0)
    assert 7.0 <= w <= 9.0 and 7.0 <= h <= 9.0
    cw, ch = np.ptp(corridor.polygon, axis=0)
    assert 20.0 <= max(cw, ch) <= 30.0 and 1.5 <= min(cw, ch) <= 2.5
    assert f.region_at(*f.dock[:2]) == "study area"
    # Route: dock -> corridor -> rest area -> corridor -> back to the dock.
    seq = [f.region_at(*p) for p in f.route]
    collapsed = [r for i, r in enumerate(seq) if i == 0 or r != seq[i - 1]]
    assert collapsed == ["study area", "corridor", "rest area", "corridor", "study area"]
    assert np.allclose(f.route[-1], f.dock[:2])
    study_people = f.people[0]
    assert study_people.count[0] >= 3 and study_people.count[1] <= 6
    assert 0.5 <= study_people.speed[0] <= study_people.speed[1] <= 1.2
    kinds = {x.kind for x in f.furniture if f.region_at(*x.polygon.mean(axis=0)) == "study area"}
    assert {"desk", "chair"} <= kinds


def test_floors_use_different_textures() -> None:
    a, b = Floor.load("office"), Floor.load("office_b")
    ta = {t for _, t in a.walls} | {x.texture for x in a.furniture if x.kind != "dock"}
    tb = {t for _, t in b.walls} | {x.texture for x in b.furniture if x.kind != "dock"}
    assert ta.isdisjoint(tb)


def test_region_at_and_load_by_path() -> None:
    f = Floor.load(FLOOR_DIR / "office.json")
    assert f.region_at(4.0, 4.0) == "study area"
    assert f.region_at(20.0, 4.0) == "corridor"
    assert f.region_at(36.0, 2.0) == "rest area"
    assert f.region_at(20.0, 7.0) is None
    assert f.region_at(-1.0, 4.0) is None


def test_people_goals_link_only_to_visible_goals() -> None:
    f = Floor.load("office")
    g = f.people[0]
    # A goal behind the south desks cannot see a goal behind the north desks.
    south = int(np.argmin(np.hypot(*(g.goals - [4.0, 0.7]).T)))
    north = int(np.argmin(np.hypot(*(g.goals - [4.0, 7.3]).T)))
    assert north not in g.links[south]
    for j, links in enumerate(g.links):
        assert links and j not in links
        for k in links:
            assert j in g.links[k]


@pytest.mark.parametrize(
    ("mutate", "needle"),
    [
        (lambda d: d["regions"][1]["polygon"].pop(), "regions[1] ('corridor').polygon is not closed"),
        (lambda d: d.__setitem__("route", d["route"][:3] + [[8.0, 1.0]] + d["route"][3:]),
         "route[3]"),
        (lambda d: d["route"].insert(2, [4.0, 2.4]), "route[2] (4.0, 2.4) is inside furniture"),
        (lambda d: d["route"].insert(1, [20.0, 3.05]), "route[1] (20.0, 3.05) is inside a wall"),
        (lambda d: d.__setitem__("wals", []), "unknown key 'wals' in top level"),
        (lambda d: d["furniture"][2].__setitem__("colour", 3), "unknown key 'colour' in furniture[2]"),
        (lambda d: d.pop("dock"), "missing key 'dock' in top level"),
        (lambda d: d["walls"][1].pop("texture"), "missing key 'texture' in walls[1]"),
        (lambda d: d["walls"][0].__setitem__("texture", 99), "walls[0].texture"),
        (lambda d: d["regions"][2].__setitem__("name", "study area"), "regions[2].name 'study area' is used twice"),
        (lambda d: d["people"][0]["goals"].append([4.0, 2.4]), "people[0] ('study').goals[21]"),
        (lambda d: d["dock"].__setitem__(0, float("nan")), "dock contains a non-finite number"),
        (lambda d: d["furniture"][0].__setitem__("rect", [1, 2, 3]), "furniture[0] ('dock base').rect"),
        (lambda d: d["walls"][2]["points"].append([33, 5]), "walls[2].points repeats a point"),
        (lambda d: d["people"][1].__setitem__("count", [0, 3]),
         "people[1] ('corridor').count high (3) exceeds the number of goals (2)"),
    ],
)
def test_broken_floor_names_file_and_key(tmp_path: Path, mutate, needle: str) -> None:
    data = copy.deepcopy(_raw("office"))
    mutate(data)
    path = _write(tmp_path, data)
    with pytest.raises(ValueError) as err:
        Floor.load(path)
    msg = str(err.value)
    assert msg.startswith("broken.json: "), msg
    assert needle in msg, msg


def test_corrupt_and_unknown_files(tmp_path: Path) -> None:
    p = tmp_path / "garbage.json"
    p.write_text('{"name": "x", "walls": [')
    with pytest.raises(ValueError, match="garbage.json: invalid JSON"):
        Floor.load(p)
    with pytest.raises(ValueError, match="unknown floor 'nowhere'"):
        Floor.load("nowhere")
    with pytest.raises(TypeError, match="floor must be"):
        Floor.load(3)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="top level must be an object"):
        Floor.from_dict([1, 2], source="list.json")


def test_floor_from_dict_is_not_affected_by_later_edits() -> None:
    data = _raw("office_b")
    f = Floor.from_dict(data)
    data["route"][0][0] = 99.0
    assert f.route[0, 0] != 99.0
