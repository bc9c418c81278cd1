"""``navigation/metrics.py`` behaviour found unpinned by the fifth mutation pass (``tools/mutation.py``)."""

from __future__ import annotations

import pytest

from dmarm_gym.navigation.metrics import FloorDistances
from dmarm_gym.world.floor import Floor
from dmarm_gym.world.floorgen import build_floor


def _two_rooms(furniture: list) -> Floor:
    # left [0, 6] x [0, 2] and right [6, 10] x [0, 2], joined by a door across the whole wall
    layout = {"name": "two", "places": [{"name": "left", "rect": [0, 0, 6, 2], "furniture": furniture},
                                        {"name": "right", "rect": [6, 0, 10, 2]}],
              "doors": [{"places": ["left", "right"], "width": None}], "dock": {"pose": [1.0, 1.0, 0.0]},
              "tour": ["right"]}
    return Floor.from_dict(build_floor(layout), source="two")


def test_furniture_blocks_cells_without_any_clearance() -> None:
    # a box x 2.7..3.3, y 0..1 across the straight line y = 0.45 from (2.05, 0.45) to the right room
    box = [{"rect": [3.0, 0.5, 0.6, 1.0], "texture": 1}]
    assert FloorDistances(_two_rooms([]), cell=0.1, clearance=0.0).distance((2.05, 0.45), "right") \
        == pytest.approx(4.0)
    d = FloorDistances(_two_rooms(box), cell=0.1, clearance=0.0).distance((2.05, 0.45), "right")
    # round the box's top corner (y = 1): longer than the straight 4 m
    assert 4.0 + 0.2 < d < 4.0 + 2 * 0.7
