"""Floors built from layouts (office_loop, office_wings) and the seeded floor generator."""

from __future__ import annotations

import copy
import json

import networkx as nx
import numpy as np
import pytest

from dmarm_gym.world import Floor
from dmarm_gym.world.floorgen import (
    HANDMADE,
    LayoutError,
    build_floor,
    generate_floor,
    generate_layout,
)


@pytest.fixture(scope="module")
def built() -> dict[str, dict]:
    return {name: build_floor(layout) for name, layout in HANDMADE.items()}


def _place_graph(layout: dict) -> nx.Graph:
    g = nx.Graph()
    g.add_nodes_from(p["name"] for p in layout["places"])
    g.add_edges_from(tuple(d["places"]) for d in layout["doors"])
    return g


def test_bundled_files_are_the_layouts_built(built) -> None:
    from dmarm_gym.world.floor import FLOOR_DIR as folder

    for name, doc in built.items():
        on_disk = json.loads((folder / f"{name}.json").read_text(encoding="utf-8"))
        assert on_disk == json.loads(json.dumps(doc)), f"{name}.json is stale: rebuild it from HANDMADE"


def test_new_floors_load_and_need_a_map() -> None:
    loop, wings = Floor.load("office_loop"), Floor.load("office_wings")
    assert {"office", "office_b", "office_loop", "office_wings"} <= set(Floor.bundled())
    places = set(loop.place_names) | set(wings.place_names)
    assert len(places) >= 6
    # junctions: some pairs of places are joined by two routes that share no place
    for name in ("office_loop", "office_wings"):
        g = _place_graph(HANDMADE[name])
        assert nx.is_connected(g)
        assert nx.cycle_basis(g), f"{name} has a single route between every pair of places"
    g = _place_graph(HANDMADE["office_loop"])
    assert nx.node_connectivity(g, "south corridor", "north corridor") == 2
    g = _place_graph(HANDMADE["office_wings"])
    assert nx.node_connectivity(g, "hall", "workshop") == 2
    # narrow passages: the server room door and the 1 m service passage
    door = next(d for d in HANDMADE["office_loop"]["doors"] if "server room" in d["places"])
    assert door["width"] < 1.0
    x0, y0, x1, y1 = next(p for p in HANDMADE["office_wings"]["places"] if p["name"] == "service passage")["rect"]
    assert min(x1 - x0, y1 - y0) <= 1.0


def _room_geometry(doc: dict, rect: list[float]) -> tuple:
    """Walls and furniture of a room relative to its lower-left corner, with textures."""
    x0, y0, x1, y1 = rect
    walls = set()
    for w in doc["walls"]:
        (ax, ay), (bx, by) = w["points"]
        if x0 - 1e-9 <= min(ax, bx) and max(ax, bx) <= x1 + 1e-9 and y0 - 1e-9 <= min(ay, by) \
                and max(ay, by) <= y1 + 1e-9:
            walls.add((round(ax - x0, 6), round(ay - y0, 6), round(bx - x0, 6), round(by - y0, 6), w["texture"]))
    furn = set()
    for f in doc["furniture"]:
        cx, cy, w, h = f["rect"]
        if x0 < cx < x1 and y0 < cy < y1:
            furn.add((round(cx - x0, 6), round(cy - y0, 6), w, h, f["texture"]))
    return walls, furn


def test_lookalike_rooms_have_the_same_layout_and_textures(built) -> None:
    doc = built["office_loop"]
    rooms = {p["name"]: p for p in HANDMADE["office_loop"]["places"]}
    a = _room_geometry(doc, rooms["meeting room 1"]["rect"])
    b = _room_geometry(doc, rooms["meeting room 2"]["rect"])
    # the wall they share is the east wall of one and the west wall of the other: compare the rest
    assert a[1] == b[1] and len(a[1]) == 4
    assert {w for w in a[0] if w[0] != 5.0 or w[2] != 5.0} - {w for w in b[0]} == set()
    assert {w[4] for w in a[0]} == {w[4] for w in b[0]} == {8}
    # ... and a different room does not
    assert _room_geometry(doc, rooms["kitchen"]["rect"])[1] != a[1]


def test_route_visits_every_place_and_keeps_clear() -> None:
    for name in ("office_loop", "office_wings"):
        fl = Floor.load(name)        # load validates: every waypoint clear of walls and furniture
        visited = {fl.region_at(*p) for p in fl.route}
        tour = set(HANDMADE[name]["tour"])
        # straight legs pass through the places between two waypoints; the stops themselves are visited
        assert tour <= visited | {fl.region_at(*p) for p in _dense(fl.route)}
        assert np.allclose(fl.route[-1], fl.dock[:2])


def _dense(route: np.ndarray) -> np.ndarray:
    out = [route[0]]
    for a, b in zip(route[:-1], route[1:], strict=True):
        out += list(np.linspace(a, b, 20)[1:])
    return np.array(out)


def test_generator_is_seeded_and_always_valid() -> None:
    docs = [generate_floor(s) for s in (0, 1, 2)]
    assert generate_floor(1) == docs[1]
    assert docs[0] != docs[1]
    for doc in docs:
        fl = Floor.from_dict(doc, source=doc["name"])
        assert len(fl.place_names) >= 8
        assert {"meeting room 1", "meeting room 2"} <= set(fl.place_names)
        layout = generate_layout(int(doc["name"].split("_")[1]))
        rooms = {p["name"]: p for p in layout["places"]}
        ga = _room_geometry(doc, rooms["meeting room 1"]["rect"])
        gb = _room_geometry(doc, rooms["meeting room 2"]["rect"])
        assert ga[1] == gb[1]
        assert nx.cycle_basis(_place_graph(layout))
    plain = generate_layout(0, rooms=4, lookalike=False)
    assert not any(p["name"].startswith("meeting room") for p in plain["places"])
    with pytest.raises(ValueError, match="rooms"):
        generate_layout(0, rooms=2)
    with pytest.raises(TypeError, match="seed"):
        generate_layout("0")


def _bad(mutate) -> LayoutError:
    layout = copy.deepcopy(HANDMADE["office_wings"])
    mutate(layout)
    with pytest.raises(LayoutError) as err:
        build_floor(layout)
    return err.value


def test_bad_layouts_get_clear_errors() -> None:
    assert "unknown key 'plcaes'" in str(_bad(lambda d: d.__setitem__("plcaes", [])))
    assert "overlap" in str(_bad(lambda d: d["places"][1].__setitem__("rect", [9, 5, 28, 7])))
    assert "share no edge" in str(_bad(lambda d: d["doors"].append({"places": ["office a", "workshop"], "width": 1.0})))
    assert "not on the edge" in str(_bad(lambda d: d["doors"][4].__setitem__("centre", [14.5, 4])))
    assert "multiples of 0.25" in str(_bad(lambda d: d["places"][4].__setitem__("rect", [12, 1.1, 17, 5])))
    assert "unknown place 'attic'" in str(_bad(lambda d: d["tour"].append("attic")))
    err = _bad(lambda d: d["doors"].__delitem__(6))          # the copy room loses its door
    assert "no clear path" in str(err) and "office_wings" in str(err)


def test_corridor_like_places_get_the_corridor_rule_and_long_routes_more_steps() -> None:
    from dmarm_gym.control import PAPER_RULES, Mode
    from dmarm_gym.control.route import is_corridor
    from dmarm_gym.experiments.runner import DEFAULT_MAX_STEPS, default_max_steps, region_rules

    assert is_corridor("service passage") and is_corridor("south corridor") and not is_corridor("kitchen")
    assert not is_corridor(None)
    loop = Floor.load("office_loop")
    rules = region_rules(loop)
    assert rules["south corridor"] == PAPER_RULES["corridor"] == (Mode.WALL, Mode.FAST)
    assert "meeting room 1" not in rules            # rooms fall back to obstacle avoidance
    assert region_rules() == region_rules(Floor.load("office"))
    assert default_max_steps(Floor.load("office")) == DEFAULT_MAX_STEPS

    class Long:                                  # a 150 m route: 4 s per metre
        route = np.array([[0.0, 0.0], [100.0, 0.0], [100.0, 50.0]])

    assert default_max_steps(Long()) == 6000 > DEFAULT_MAX_STEPS


def test_generated_tour_drives_every_corridor_end_to_end() -> None:
    """Each corridor's two ends (0.8 m in from them, on its axis) lie within 1.5 m of the route,
    and the route drives through every junction of two corridors, so the map has a path along
    every leg of the ring and the cross corridor (generate_floor(11), with a cross corridor,
    never drove the north corridor's east end; a first fix left the cross corridor's junction
    with the south corridor undriven)."""
    crossed = 0
    for seed in range(12):
        layout = generate_layout(seed)
        fl = Floor.from_dict(generate_floor(seed), source=f"generated_{seed}")
        route = _dense(np.asarray(fl.route, dtype=float))
        for p in layout["places"]:
            if p.get("kind") != "corridor":
                continue
            x0, y0, x1, y1 = p["rect"]
            if x1 - x0 >= y1 - y0:
                ends = [(x0 + 0.8, (y0 + y1) / 2), (x1 - 0.8, (y0 + y1) / 2)]
            else:
                ends = [((x0 + x1) / 2, y0 + 0.8), ((x0 + x1) / 2, y1 - 0.8)]
            for end in ends:
                gap = float(np.hypot(*(route - np.array(end)).T).min())
                assert gap <= 1.5, (seed, p["name"], end, gap)
        # and it drives through every junction of two corridors (a gap there splits the map)
        regions = [fl.region_at(*pt) for pt in _dense(route)]
        steps = {frozenset(ab) for ab in zip(regions[:-1], regions[1:], strict=True) if ab[0] != ab[1]}
        for door in layout["doors"]:
            a, b = door["places"]
            if "corridor" in a and "corridor" in b:
                assert frozenset((a, b)) in steps, (seed, a, b)
        crossed += any(p["name"] == "cross corridor" for p in layout["places"])
    assert crossed >= 3                                   # the case that failed is covered
