"""Rendering: frames show the walls, the robot, people and the memory map where they are."""

from __future__ import annotations

import os

os.environ.setdefault("SDL_VIDEODRIVER", "dummy")

import networkx as nx  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402

from dmarm_gym.world import World  # noqa: E402
from dmarm_gym.world.render import COLOURS, Renderer  # noqa: E402


def _near(img: np.ndarray, col: int, row: int, colour: tuple[int, int, int], r: int = 2) -> bool:
    patch = img[max(row - r, 0): row + r + 1, max(col - r, 0): col + r + 1]
    return bool(np.any(np.all(patch == colour, axis=-1)))


def _count(img: np.ndarray, colour: tuple[int, int, int]) -> int:
    return int(np.count_nonzero(np.all(img == colour, axis=-1)))


def test_frame_shows_robot_walls_and_people_where_they_are() -> None:
    world = World("office", seed=0)
    for _ in range(40):
        world.step(0.5, 0.0)
    img = world.render("rgb_array")
    r = Renderer(world)
    assert img.shape == (r.height, r.width, 3) and img.dtype == np.uint8
    np.testing.assert_array_equal(img, r.render("rgb_array"))
    x, y, _ = world.pose
    col, row = r.to_pixel(x, y)
    assert _near(img, col, row, COLOURS["robot"], r=1)
    # The robot colour appears only around the robot.
    rows, cols = np.nonzero(np.all(img == COLOURS["robot"], axis=-1))
    assert np.abs(cols - col).max() <= 0.2 * r.scale + 1 and np.abs(rows - row).max() <= 0.2 * r.scale + 1
    # Walls: the middle of the corridor's south wall and the study area's west wall.
    assert _near(img, *r.to_pixel(20.0, 3.0), COLOURS["wall"], r=1)
    assert _near(img, *r.to_pixel(0.0, 1.5), COLOURS["wall"], r=1)
    assert not _near(img, *r.to_pixel(20.0, 4.0), COLOURS["wall"], r=3)  # corridor is open
    for p in world.people_positions:
        assert _near(img, *r.to_pixel(*p), COLOURS["person"], r=1)
    assert _count(img, COLOURS["beam"]) > 100  # the laser fan is drawn


def test_frame_follows_the_robot() -> None:
    world = World("office", seed=0, config={"people": {"enabled": False}})
    r = Renderer(world)
    before = r.render()
    for _ in range(60):
        world.step(0.5, 0.0)
    after = r.render()
    x, y, _ = world.pose
    assert _near(after, *r.to_pixel(x, y), COLOURS["robot"], r=1)
    assert not _near(before, *r.to_pixel(x, y), COLOURS["robot"], r=1)


def test_memory_graph_overlay_colours_nodes_by_label() -> None:
    world = World("office", seed=0, config={"render": {"beams": False}})
    g = nx.Graph()
    g.add_node(0, pos=(3.0, 3.6), label="study area")
    g.add_node(1, pos=(15.0, 4.4), label="corridor")
    g.add_node(2, pos=(25.0, 4.4), label=None)
    g.add_node(3, pos=None, label="rest area")  # unknown position: not drawn
    g.add_edge(0, 1)
    r = Renderer(world)
    img = r.render(memory_graph=g)
    colours = r.label_colours({"study area", "corridor"})
    assert colours["study area"] != colours["corridor"]
    assert _near(img, *r.to_pixel(3.0, 3.6), colours["study area"], r=0)
    assert _near(img, *r.to_pixel(15.0, 4.4), colours["corridor"], r=0)
    assert _near(img, *r.to_pixel(25.0, 4.4), COLOURS["unlabelled"], r=0)
    assert _near(img, *r.to_pixel(9.0, 4.0), COLOURS["edge"], r=1)  # on the 0-1 edge
    plain = r.render()
    assert not _near(plain, *r.to_pixel(15.0, 4.4), colours["corridor"], r=1)


def test_bad_render_arguments() -> None:
    world = World("office", seed=0)
    with pytest.raises(ValueError, match="render mode"):
        world.render("ascii")
    g = nx.Graph()
    g.add_node("a", pos=(1.0, float("nan")), label=None)
    with pytest.raises(ValueError, match="node 'a': pos must be finite"):
        world.render(memory_graph=g)
    with pytest.raises(TypeError, match="memory_graph must be a networkx graph"):
        world.render(memory_graph=[(0, 0)])


def test_human_mode_headless() -> None:
    world = World("office_b", seed=0)
    assert world.render("human") is None
    world.close()
