"""SPL's checks and FloorDistances on a two-room floor whose distances follow by hand."""

from __future__ import annotations

import math

import numpy as np
import pytest

from dmarm_gym.navigation.metrics import FloorDistances, spl
from dmarm_gym.world import Floor
from dmarm_gym.world.floorgen import build_floor


def _two_rooms(furniture: list | None = None) -> Floor:
    # left [0, 6] x [0, 2] and right [6, 10] x [0, 2], joined by a door across the whole wall
    layout = {"name": "two", "places": [{"name": "left", "rect": [0, 0, 6, 2], "furniture": furniture or []},
                                        {"name": "right", "rect": [6, 0, 10, 2]}],
              "doors": [{"places": ["left", "right"], "width": None}], "dock": {"pose": [1.0, 1.0, 0.0]},
              "tour": ["right"]}
    return Floor.from_dict(build_floor(layout), source="two")


def test_spl_edge_values_and_checks() -> None:
    assert spl([True], [2.0], [0.0]) == 1.0                  # a taken length of 0 is allowed: l / max(0, l)
    assert spl([True, True], [2.0, 1.0], [4.0, 4.0]) == pytest.approx((0.5 + 0.25) / 2)
    assert spl(np.array([1, 0]), [2.0, 2.0], [2.0, 2.0]) == 0.5     # success read as bool
    for bad in ([-0.1], [math.nan], [math.inf]):
        with pytest.raises(ValueError, match="taken path lengths must be finite and >= 0"):
            spl([True], [1.0], bad)
    for bad in ([-1.0], [math.nan], [math.inf]):
        with pytest.raises(ValueError, match="shortest path lengths must be finite and > 0"):
            spl([True], bad, [1.0])
    with pytest.raises(ValueError, match="1-D of one length"):
        spl([[True]], [[1.0]], [[1.0]])
    for args in (([True], [1.0], [1.0, 2.0]), ([True, True], [1.0, 2.0], [1.0]),   # no broadcasting
                 ([True], [1.0, 2.0], [1.0, 2.0]), ([True, True], [1.0], [1.0])):
        with pytest.raises(ValueError, match="1-D of one length"):
            spl(*args)


def test_distances_on_an_empty_floor_by_hand() -> None:
    fd = FloorDistances(_two_rooms(), cell=0.1, clearance=0.0)
    # straight along the room: from the cell centre x = 2.05 to the first cell of the right room, 6.05
    assert fd.distance((2.05, 0.45), "right") == pytest.approx(4.0)
    assert fd.distance((2.05, 0.45), "left") == 0.0
    # positions off the grid count as the nearest edge cell: (0.05, 0.05) and (9.95, 0.05)
    assert fd.distance((-3.0, 0.05), "right") == pytest.approx(6.0)
    assert fd.distance((20.0, 0.05), "left") == pytest.approx(4.0)
    assert fd.distance((5.05, -7.0), "right") == pytest.approx(1.0)
    assert fd.field("right") is fd.field("right")             # computed once per place
    assert fd.field("right").shape == (100 * 20,)


def test_furniture_and_clearance_take_cells_out() -> None:
    box = [{"rect": [3.0, 0.5, 0.6, 1.0], "texture": 1}]       # x 2.7..3.3, y 0..1 in the left room
    fd = FloorDistances(_two_rooms(box), cell=0.1, clearance=0.2)
    d = fd.distance((2.05, 0.45), "right")
    # round the box: longer than the straight 4 m, shorter than going up to y = 1.25 and back at right angles
    assert 4.0 + 0.1 < d < 4.0 + 2 * 0.8
    # a point inside the box is read as the nearest drivable cell: not the straight 3.05 m either
    assert fd.distance((3.0, 0.5), "right") > 3.05 + 0.1
    # the very first grid cell (0.05, 0.05) is too close to the walls: read as the nearest drivable cell,
    # not as an island of its own
    assert 6.0 < fd.distance((0.05, 0.05), "right") < 6.5
    wide = FloorDistances(_two_rooms(), cell=0.1, clearance=0.5)
    # 0.45 m from the wall: not drivable; the nearest drivable cell is (2.05, 0.55), straight on from there
    assert wide.distance((2.05, 0.45), "right") == pytest.approx(4.0)
    with pytest.raises(ValueError, match="place 'right' has no drivable cell at 0.1 m"):
        FloorDistances(_two_rooms(), cell=0.1, clearance=0.99).field("right")


@pytest.mark.parametrize(("kw", "match"), [
    ({"cell": 0.019}, r"cell must be a number in \[0.02, 1\] m"), ({"cell": 1.01}, "cell"),
    ({"cell": math.nan}, "cell"), ({"cell": "0.1"}, "cell"),
    ({"clearance": -0.01}, r"clearance must be a number in \[0, 1\) m"), ({"clearance": 1.0}, "clearance"),
    ({"clearance": math.inf}, "clearance"), ({"clearance": None}, "clearance"),
])
def test_grid_settings_are_checked(kw: dict, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        FloorDistances(_two_rooms(), **kw)


def test_grid_settings_at_their_limits() -> None:
    coarse = FloorDistances(_two_rooms(), cell=1.0, clearance=0.0)
    assert coarse.distance((2.5, 0.5), "right") == pytest.approx(4.0)     # cell centres 2.5 -> 6.5
    assert coarse.field("right").shape == (10 * 2,)
    assert FloorDistances(_two_rooms(), cell=0.02, clearance=0.0).cell == 0.02
    fine = FloorDistances(_two_rooms(), cell=0.5, clearance=0)
    assert fine.distance((2.25, 0.25), "right") == pytest.approx(4.0)


def _three_rooms() -> Floor:
    # left [0, 4], mid [4, 6], right [6, 10] (all y in [0, 2]) in a row, doors across the walls
    layout = {"name": "three", "places": [{"name": "left", "rect": [0, 0, 4, 2]},
                                          {"name": "mid", "rect": [4, 0, 6, 2]},
                                          {"name": "right", "rect": [6, 0, 10, 2]}],
              "doors": [{"places": ["left", "mid"], "width": None}, {"places": ["mid", "right"], "width": None}],
              "dock": {"pose": [1.0, 1.0, 0.0]}, "tour": ["right"]}
    return Floor.from_dict(build_floor(layout), source="three")


def test_travel_time_is_length_times_the_mean_slowness_of_each_step() -> None:
    fd = FloorDistances(_two_rooms(), cell=0.1, clearance=0.0)
    start = (2.05, 0.45)
    # 40 steps of 0.1 m from x = 2.05 to the first right cell, 6.05, at 0.5 m/s: 8 s
    assert fd.travel_time(start, "right", {}, 0.5) == pytest.approx(8.0)
    # left at 0.25 m/s (slowness 4): 39 steps inside it (0.4 s each), the step across the door
    # at the mean slowness (4 + 2) / 2 (0.3 s); the answer of the first call is not reused
    assert fd.travel_time(start, "right", {"left": 0.25}, 0.5) == pytest.approx(39 * 0.4 + 0.3)
    assert fd.travel_time(start, "right", {"right": 0.25}, 0.5) == pytest.approx(39 * 0.2 + 0.3)
    assert fd.travel_time(start, "right", {}, 0.5) == pytest.approx(8.0)
    assert fd.travel_time(start, "left", {"left": 0.25}, 0.5) == 0.0          # already there
    # to a point, either way along the grid (cell indices rise with x)
    assert fd.travel_time(start, (8.05, 0.45), {}, 0.5) == pytest.approx(12.0)
    assert fd.travel_time((8.05, 0.45), start, {}, 0.5) == pytest.approx(12.0)
    assert fd.travel_time(start, (2.07, 0.43), {}, 0.5) == 0.0               # the same cell
    assert fd.travel_time(start, (2.05, 0.55), {}, 1.0) == pytest.approx(0.1)


def test_travel_time_blocked_places_except_the_start_and_the_goal() -> None:
    fd = FloorDistances(_three_rooms(), cell=0.1, clearance=0.0)
    start = (2.05, 0.45)
    assert fd.travel_time(start, "right", {}, 0.5) == pytest.approx(8.0)
    assert fd.travel_time(start, "right", {}, 0.5, blocked=("mid",)) == math.inf   # its only way
    assert fd.travel_time(start, (8.05, 0.45), {}, 0.5, blocked=("mid",)) == math.inf
    # the start's place and the goal's place (a place or the place of a point) are never blocked
    assert fd.travel_time(start, "right", {}, 0.5, blocked=("left", "right")) == pytest.approx(8.0)
    assert fd.travel_time(start, (8.05, 0.45), {}, 0.5, blocked=("right",)) == pytest.approx(12.0)
    assert fd.travel_time((5.05, 0.45), "right", {}, 0.5, blocked=("mid",)) == pytest.approx(2.0)


@pytest.mark.parametrize("speeds, default", [({}, 0.0), ({}, -1.0), ({}, math.inf), ({}, math.nan),
                                             ({"left": 0.0}, 0.5), ({"left": math.nan}, 0.5),
                                             ({"left": "fast"}, 0.5)])
def test_travel_time_speeds_are_checked(speeds: dict, default: float) -> None:
    fd = FloorDistances(_two_rooms(), cell=0.5, clearance=0.0)
    with pytest.raises(ValueError, match="speeds must be finite and > 0"):
        fd.travel_time((1.25, 0.25), "right", speeds, default)


def test_travel_time_names_unknown_places() -> None:
    fd = FloorDistances(_two_rooms(), cell=0.5, clearance=0.0)
    for kw in ({"region": "attic"}, {"speeds": {"attic": 1.0}}, {"blocked": ("attic",)}):
        args = {"region": "right", "speeds": {}, "blocked": (), **kw}
        with pytest.raises(ValueError, match="unknown place 'attic'"):
            fd.travel_time((1.25, 0.25), args["region"], args["speeds"], 0.5, blocked=args["blocked"])
    assert fd.travel_time((1.25, 0.25), "right", {"left": 1}, 1) == pytest.approx(5.0)   # ints are numbers


def test_positions_past_the_top_and_right_edges_and_a_one_cell_high_floor() -> None:
    fd = FloorDistances(_two_rooms(), cell=0.1, clearance=0.0)
    # clamped to the top row (y = 1.95) and to the last column (x = 9.95)
    assert fd.distance((2.05, 50.0), "right") == pytest.approx(4.0)
    assert fd.distance((50.0, 50.0), "left") == pytest.approx(4.0)
    assert fd.travel_time((2.05, 2.0), "right", {}, 1.0) == pytest.approx(4.0)
    for bad in ((math.nan, 1.0), (1.0, math.inf)):
        with pytest.raises(ValueError, match="position must be finite"):
            fd.distance(bad, "right")
    layout = {"name": "strip", "places": [{"name": "a", "rect": [0, 0, 5, 1]}, {"name": "b", "rect": [5, 0, 10, 1]}],
              "doors": [{"places": ["a", "b"], "width": None}], "dock": {"pose": [0.5, 0.5, 0.0]}, "tour": ["b"]}
    strip = FloorDistances(Floor.from_dict(build_floor(layout), source="strip"), cell=1.0, clearance=0.0)
    assert strip.field("b").shape == (10,)                     # one row of ten 1 m cells
    assert strip.distance((0.5, 0.5), "b") == pytest.approx(5.0)
    assert strip.distance((0.5, 9.0), "b") == pytest.approx(5.0)
    layout = {"name": "column", "places": [{"name": "a", "rect": [0, 0, 1, 5]}, {"name": "b", "rect": [0, 5, 1, 10]}],
              "doors": [{"places": ["a", "b"], "width": None}], "dock": {"pose": [0.5, 0.5, 0.0]}, "tour": ["b"]}
    column = FloorDistances(Floor.from_dict(build_floor(layout), source="column"), cell=1.0, clearance=0.0)
    assert column.field("b").shape == (10,)                    # one column of ten 1 m cells
    assert column.distance((7.0, 0.5), "b") == pytest.approx(5.0)
