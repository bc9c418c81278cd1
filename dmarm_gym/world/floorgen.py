"""Floors built from a layout of rectangular places joined by doors, and a seeded generator.

A *layout* is a JSON-able dict that names rectangular places (rooms and corridors), the doors
between them, furniture templates, the dock and an exploration tour. :func:`build_floor`
turns it into a floor document (the schema of ``docs/world.md``), validated by
:meth:`Floor.from_dict`:

- walls run along every place boundary that is not shared with another place through a door
  (a door with ``"width": null`` opens the whole shared edge, e.g. where corridors meet);
- furniture templates are placed relative to a place's lower-left corner, so two places with
  the same size, template, texture and door offset look the same to the laser (look-alikes);
- the route starts at the dock, visits every place of the tour (a point ``visit``, a list of
  points driven in order, or the place's centre) and returns, along shortest paths on a 0.25 m grid that keep clear of walls
  and furniture, pulled tight where the straight line keeps its clearance;
- people groups get goals on a 1 m lattice inside their place, clear of obstacles.

:func:`generate_layout` draws a random floor (a corridor ring, sometimes with a cross corridor,
rooms with doors on its outer sides, optionally a look-alike pair) from a seed, so held-out
floors exist; :data:`HANDMADE` holds the layouts of the bundled ``office_loop`` and
``office_wings`` floors (``dmarm_gym/world/floors/*.json`` are :func:`build_floor` of them).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any, NoReturn

import numpy as np

from dmarm_gym.world.geometry import grid_graph, point_segment_distance, segment_clearance

__all__ = ["GRID", "HANDMADE", "build_floor", "generate_floor", "generate_layout"]

GRID = 0.25
"""Place corners, door centres and widths are multiples of this (m)."""

_ROUTE_CLEARANCE = 0.35       # route waypoints and legs keep this far from walls/furniture (m)
_DOCK_TEXTURE = 6
_LAYOUT_KEYS = {"name", "description", "places", "doors", "templates", "dock", "tour"}
_PLACE_KEYS = {"name", "rect", "kind", "texture", "tint", "furniture", "people", "visit"}
_DOOR_KEYS = {"places", "centre", "width"}


class LayoutError(ValueError):
    """A layout that cannot be built (the message names the layout and the offending entry)."""


def _fail(layout: Mapping[str, Any], msg: str) -> NoReturn:
    raise LayoutError(f"layout {layout.get('name', '?')!r}: {msg}")


def _on_grid(v: float) -> bool:
    return abs(v / GRID - round(v / GRID)) < 1e-9


def _num(layout: Mapping[str, Any], v: Any, where: str) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        _fail(layout, f"{where} must be a finite number, got {v!r}")
    return float(v)


# --------------------------------------------------------------------------- building
def _check(layout: Any) -> list[dict[str, Any]]:
    if not isinstance(layout, Mapping):
        raise LayoutError(f"a layout must be a dict, got {type(layout).__name__}")
    unknown = sorted(set(layout) - _LAYOUT_KEYS)
    if unknown:
        _fail(layout, f"unknown key {unknown[0]!r} (allowed: {sorted(_LAYOUT_KEYS)})")
    for key in ("name", "places", "dock", "tour"):
        if key not in layout:
            _fail(layout, f"missing key {key!r}")
    places = layout["places"]
    if not isinstance(places, list) or not places:
        _fail(layout, "places must be a non-empty list")
    out = []
    names: set[str] = set()
    for i, p in enumerate(places):
        if not isinstance(p, Mapping):
            _fail(layout, f"places[{i}] must be an object")
        bad = sorted(set(p) - _PLACE_KEYS)
        if bad:
            _fail(layout, f"unknown key {bad[0]!r} in places[{i}] (allowed: {sorted(_PLACE_KEYS)})")
        name = p.get("name")
        if not isinstance(name, str) or not name:
            _fail(layout, f"places[{i}].name must be a non-empty string")
        if name in names:
            _fail(layout, f"place name {name!r} is used twice")
        names.add(name)
        rect = p.get("rect")
        if not isinstance(rect, list) or len(rect) != 4:
            _fail(layout, f"place {name!r}: rect must be [x0, y0, x1, y1]")
        x0, y0, x1, y1 = (_num(layout, v, f"place {name!r} rect") for v in rect)
        if not (x1 > x0 and y1 > y0):
            _fail(layout, f"place {name!r}: rect needs x1 > x0 and y1 > y0, got {rect}")
        if not all(_on_grid(v) for v in (x0, y0, x1, y1)):
            _fail(layout, f"place {name!r}: rect corners must be multiples of {GRID} m, got {rect}")
        kind = p.get("kind", "room")
        if kind not in ("room", "corridor"):
            _fail(layout, f"place {name!r}: kind must be 'room' or 'corridor', got {kind!r}")
        out.append({**p, "rect": (x0, y0, x1, y1), "kind": kind})
    for i, a in enumerate(out):
        for b in out[:i]:
            ax0, ay0, ax1, ay1 = a["rect"]
            bx0, by0, bx1, by1 = b["rect"]
            if ax0 < bx1 and bx0 < ax1 and ay0 < by1 and by0 < ay1:
                _fail(layout, f"places {b['name']!r} and {a['name']!r} overlap")
    return out


def _shared_edge(a: tuple, b: tuple) -> tuple[str, float, float, float] | None:
    """The edge two touching rects share: (axis, line coordinate, lo, hi) or None."""
    ax0, ay0, ax1, ay1 = a
    bx0, by0, bx1, by1 = b
    for line, touch in ((ax1, bx0), (ax0, bx1)):
        if abs(line - touch) < 1e-9:
            lo, hi = max(ay0, by0), min(ay1, by1)
            if hi > lo:
                return "x", line, lo, hi
    for line, touch in ((ay1, by0), (ay0, by1)):
        if abs(line - touch) < 1e-9:
            lo, hi = max(ax0, bx0), min(ax1, bx1)
            if hi > lo:
                return "y", line, lo, hi
    return None


def _doors(layout: Mapping[str, Any], places: list[dict[str, Any]]) -> list[tuple[str, float, float, float]]:
    """Door openings as (axis, line, lo, hi): the wall on that line is open from lo to hi."""
    index = {p["name"]: p for p in places}
    doors = layout.get("doors", [])
    if not isinstance(doors, list):
        _fail(layout, "doors must be a list")
    out = []
    for i, d in enumerate(doors):
        if not isinstance(d, Mapping) or sorted(set(d) - _DOOR_KEYS):
            _fail(layout, f"doors[{i}] must be an object with keys {sorted(_DOOR_KEYS)}")
        pair = d.get("places")
        if not isinstance(pair, list) or len(pair) != 2 or any(n not in index for n in pair):
            _fail(layout, f"doors[{i}].places must name two places of the layout, got {pair!r}")
        edge = _shared_edge(index[pair[0]]["rect"], index[pair[1]]["rect"])
        if edge is None:
            _fail(layout, f"doors[{i}]: places {pair[0]!r} and {pair[1]!r} share no edge")
        axis, line, lo, hi = edge
        width = d.get("width")
        if width is None:
            out.append((axis, line, lo, hi))
            continue
        width = _num(layout, width, f"doors[{i}].width")
        centre = d.get("centre")
        if not isinstance(centre, list) or len(centre) != 2:
            _fail(layout, f"doors[{i}].centre must be [x, y]")
        cx, cy = (_num(layout, v, f"doors[{i}].centre") for v in centre)
        on_line, along = (cx, cy) if axis == "x" else (cy, cx)
        if abs(on_line - line) > 1e-9:
            _fail(layout, f"doors[{i}]: centre {centre} is not on the edge shared by {pair[0]!r} and {pair[1]!r}")
        a, b = along - width / 2, along + width / 2
        if width < 0.6 or not (_on_grid(a) and _on_grid(b)) or a < lo - 1e-9 or b > hi + 1e-9:
            _fail(layout, f"doors[{i}]: width {width} m at {centre} must be >= 0.6 m, end on the "
                          f"{GRID} m grid and fit the shared edge [{lo}, {hi}]")
        out.append((axis, line, a, b))
    return out


def _walls(places: list[dict[str, Any]], doors: list[tuple[str, float, float, float]]) -> list[dict[str, Any]]:
    """Wall segments along place boundaries, merged into maximal runs per pair of sides."""
    xs = [v for p in places for v in (p["rect"][0], p["rect"][2])]
    ys = [v for p in places for v in (p["rect"][1], p["rect"][3])]
    gx0, gy0 = min(xs), min(ys)
    nx, ny = round((max(xs) - gx0) / GRID), round((max(ys) - gy0) / GRID)
    owner = np.full((nx, ny), -1, dtype=np.int64)
    for k, p in enumerate(places):
        x0, y0, x1, y1 = p["rect"]
        owner[round((x0 - gx0) / GRID):round((x1 - gx0) / GRID), round((y0 - gy0) / GRID):round((y1 - gy0) / GRID)] = k

    def tex(a: int, b: int) -> int:
        sides = [places[k] for k in (a, b) if k >= 0]
        rooms = [p for p in sides if p["kind"] == "room"]
        return int((rooms or sides)[0].get("texture", 0))

    def is_door(axis: str, line: float, mid: float) -> bool:
        return any(ax == axis and abs(ln - line) < 1e-9 and lo < mid < hi for ax, ln, lo, hi in doors)

    # one run per wall line and pair of sides, so walls end where places do (look-alike rooms
    # get the same segments)
    runs: dict[tuple[str, float, int, int], list[tuple[float, float]]] = {}
    for axis in ("x", "y"):
        n_lines, n_cells = (nx, ny) if axis == "x" else (ny, nx)
        for li in range(n_lines + 1):
            line = (gx0 if axis == "x" else gy0) + li * GRID
            for ci in range(n_cells):
                if axis == "x":
                    a = owner[li - 1, ci] if li > 0 else -1
                    b = owner[li, ci] if li < nx else -1
                    lo = gy0 + ci * GRID
                else:
                    a = owner[ci, li - 1] if li > 0 else -1
                    b = owner[ci, li] if li < ny else -1
                    lo = gx0 + ci * GRID
                if a == b or (a >= 0 and b >= 0 and is_door(axis, line, lo + GRID / 2)):
                    continue
                runs.setdefault((axis, line, min(a, b), max(a, b)), []).append((lo, lo + GRID))
    walls = []
    for (axis, line, a, b), segs in sorted(runs.items()):
        t = tex(a, b)
        segs.sort()
        start, end = segs[0]
        for lo, hi in segs[1:] + [(math.inf, math.inf)]:
            if abs(lo - end) < 1e-9:
                end = hi
                continue
            pts = [[line, start], [line, end]] if axis == "x" else [[start, line], [end, line]]
            walls.append({"points": [[round(v, 6) for v in p] for p in pts], "texture": t})
            start, end = lo, hi
    return walls


def _segments(walls: list[dict[str, Any]], furniture: list[dict[str, Any]]) -> tuple[np.ndarray, np.ndarray]:
    a, b = [], []
    for w in walls:
        pts = np.asarray(w["points"], dtype=np.float64)
        a += list(pts[:-1])
        b += list(pts[1:])
    for f in furniture:
        cx, cy, w, h = f["rect"]
        poly = np.array([[cx - w / 2, cy - h / 2], [cx + w / 2, cy - h / 2], [cx + w / 2, cy + h / 2],
                         [cx - w / 2, cy + h / 2]])
        a += list(poly)
        b += list(np.roll(poly, -1, axis=0))
    return np.array(a), np.array(b)


def _inside_furniture(furniture: list[dict[str, Any]], pts: np.ndarray) -> np.ndarray:
    inside = np.zeros(len(pts), dtype=bool)
    for f in furniture:
        cx, cy, w, h = f["rect"]
        inside |= (np.abs(pts[:, 0] - cx) < w / 2) & (np.abs(pts[:, 1] - cy) < h / 2)
    return inside


def _route(layout: Mapping[str, Any], places: list[dict[str, Any]], stops: list[tuple[float, float]],
           seg_a: np.ndarray, seg_b: np.ndarray, furniture: list[dict[str, Any]]) -> list[list[float]]:
    """Shortest clear paths on the 0.25 m grid between consecutive stops, pulled tight."""
    xs = [v for p in places for v in (p["rect"][0], p["rect"][2])]
    ys = [v for p in places for v in (p["rect"][1], p["rect"][3])]
    gx0, gy0 = min(xs), min(ys)
    nx, ny = round((max(xs) - gx0) / GRID), round((max(ys) - gy0) / GRID)
    cx = gx0 + (np.arange(nx) + 0.5) * GRID
    cy = gy0 + (np.arange(ny) + 0.5) * GRID
    centres = np.stack(np.meshgrid(cx, cy, indexing="ij"), axis=-1).reshape(-1, 2)
    free = np.zeros(len(centres), dtype=bool)
    for p in places:
        x0, y0, x1, y1 = p["rect"]
        free |= (centres[:, 0] > x0) & (centres[:, 0] < x1) & (centres[:, 1] > y0) & (centres[:, 1] < y1)
    free &= ~_inside_furniture(furniture, centres)
    clear = np.zeros(len(centres))
    idx = np.flatnonzero(free)
    for k in range(0, len(idx), 2048):
        part = idx[k:k + 2048]
        clear[part] = point_segment_distance(centres[part], seg_a, seg_b).min(axis=1)
    ok = (free & (clear >= _ROUTE_CLEARANCE)).reshape(nx, ny)
    clear = clear.reshape(nx, ny)

    def cell_of(pt: tuple[float, float]) -> tuple[int, int]:
        """The nearest clear cell (within 1 m) that the stop sees in a straight line."""
        i, j = int((pt[0] - gx0) // GRID), int((pt[1] - gy0) // GRID)
        cand = [(math.hypot(cx[a] - pt[0], cy[b] - pt[1]), a, b)
                for a in range(max(i - 4, 0), min(i + 5, nx)) for b in range(max(j - 4, 0), min(j + 5, ny))
                if ok[a, b]]
        for _, a, b in sorted(cand):
            if segment_clearance(np.array(pt), np.array([cx[a], cy[b]]), seg_a, seg_b) > 0.17:
                return a, b
        _fail(layout, f"route stop {list(pt)} is not within 1 m of a clear grid cell")

    # cost = length * (1 + 0.6 m / clearance of the cell entered): keep off the walls
    from scipy.sparse.csgraph import dijkstra

    ids = np.arange(nx * ny).reshape(nx, ny)
    graph = grid_graph(ok, GRID, 1.0 + 0.6 / np.where(ok, clear, 1.0))

    def search(s: tuple[int, int], g: tuple[int, int]) -> list[tuple[int, int]]:
        dist, pred = dijkstra(graph, indices=int(ids[s]), return_predecessors=True)
        if not np.isfinite(dist[ids[g]]):
            _fail(layout, f"no clear path between route stops at {[cx[s[0]], cy[s[1]]]} and "
                          f"{[cx[g[0]], cy[g[1]]]} (a door too narrow or missing?)")
        path = [int(ids[g])]
        while path[-1] != ids[s]:
            path.append(int(pred[path[-1]]))
        return [(k // ny, k % ny) for k in path[::-1]]

    points: list[np.ndarray] = [np.array(stops[0], dtype=np.float64)]
    for p, q in zip(stops[:-1], stops[1:], strict=True):
        cells = search(cell_of(p), cell_of(q))
        pts = [np.array([cx[a], cy[b]]) for a, b in cells] + [np.array(q, dtype=np.float64)]
        k = 0
        cur = points[-1]
        while k < len(pts) - 1:
            j = len(pts) - 1
            while j > k + 1 and segment_clearance(cur, pts[j], seg_a, seg_b) < _ROUTE_CLEARANCE:
                j -= 1
            cur = pts[j]
            points.append(cur)
            k = j
    out = [points[0]]
    for p in points[1:]:
        if np.linalg.norm(p - out[-1]) > 1e-9:
            out.append(p)
    return [[round(float(v), 4) for v in p] for p in out]


def _people_goals(place: dict[str, Any], seg_a: np.ndarray, seg_b: np.ndarray,
                  furniture: list[dict[str, Any]], avoid: tuple[float, float], radius: float) -> list[list[float]]:
    x0, y0, x1, y1 = place["rect"]
    gx = np.arange(x0 + 0.5, x1 - 0.25, 1.0)
    gy = np.arange(y0 + 0.5, y1 - 0.25, 1.0)
    pts = np.stack(np.meshgrid(gx, gy, indexing="ij"), axis=-1).reshape(-1, 2)
    if not len(pts):
        return []
    keep = ~_inside_furniture(furniture, pts)
    keep &= point_segment_distance(pts, seg_a, seg_b).min(axis=1) >= radius + 0.15
    keep &= np.hypot(pts[:, 0] - avoid[0], pts[:, 1] - avoid[1]) >= 1.5
    pts = pts[keep]
    if len(pts) > 8:
        pts = pts[np.linspace(0, len(pts) - 1, 8).round().astype(int)]
    return [[float(v) for v in p] for p in pts]


def build_floor(layout: Mapping[str, Any]) -> dict[str, Any]:
    """Build the floor document of ``layout`` (validate it with :meth:`Floor.from_dict`).

    :raises LayoutError: (a ``ValueError``) naming the layout and the offending entry.
    """
    places = _check(layout)
    index = {p["name"]: p for p in places}
    doors = _doors(layout, places)
    walls = _walls(places, doors)
    templates = layout.get("templates", {})
    if not isinstance(templates, Mapping):
        _fail(layout, "templates must be an object of name -> list of furniture")
    furniture: list[dict[str, Any]] = []
    textures: dict[str, str] = {}
    for p in places:
        textures.setdefault(str(p.get("texture", 0)), f"{p['kind']} wall")
        items = p.get("furniture", [])
        if isinstance(items, str):
            if items not in templates:
                _fail(layout, f"place {p['name']!r}: unknown furniture template {items!r}")
            items = templates[items]
        x0, y0 = p["rect"][:2]
        for k, f in enumerate(items):
            if not isinstance(f, Mapping) or "rect" not in f or "texture" not in f:
                _fail(layout, f"place {p['name']!r}: furniture[{k}] needs 'rect' [cx, cy, w, h] and 'texture'")
            fx, fy, fw, fh = (_num(layout, v, f"place {p['name']!r} furniture[{k}].rect") for v in f["rect"])
            item = {"name": f"{p['name']} {f.get('name', f.get('kind', 'item'))} {k + 1}",
                    "kind": str(f.get("kind", "furniture")), "rect": [x0 + fx, y0 + fy, fw, fh],
                    "texture": int(f["texture"])}
            if "jitter" in f:
                item["jitter"] = f["jitter"]
            furniture.append(item)
    dock = layout["dock"]
    if not isinstance(dock, Mapping) or "pose" not in dock:
        _fail(layout, "dock must be {'pose': [x, y, theta]}")
    pose = dock["pose"]
    if not isinstance(pose, list) or len(pose) != 3:
        _fail(layout, "dock.pose must be [x, y, theta]")
    dx, dy, dth = (_num(layout, v, "dock.pose") for v in pose)
    furniture.insert(0, {"name": "dock base", "kind": "dock",
                         "rect": [round(dx - 0.35 * math.cos(dth), 6), round(dy - 0.35 * math.sin(dth), 6),
                                  0.2 if abs(math.cos(dth)) > 0.5 else 0.5, 0.5 if abs(math.cos(dth)) > 0.5 else 0.2],
                         "texture": _DOCK_TEXTURE})
    seg_a, seg_b = _segments(walls, furniture)
    tour = layout["tour"]
    if not isinstance(tour, list) or not tour:
        _fail(layout, "tour must be a non-empty list of place names")
    stops: list[tuple[float, float]] = [(dx, dy)]
    for name in tour:
        if name not in index:
            _fail(layout, f"tour names an unknown place {name!r}")
        p = index[name]
        stops += _visit_points(layout, p)
    stops.append((dx, dy))
    route = _route(layout, places, stops, seg_a, seg_b, furniture)
    regions = []
    for p in places:
        x0, y0, x1, y1 = p["rect"]
        tint = p.get("tint", [205, 220, 240] if p["kind"] == "corridor" else [230, 225, 210])
        regions.append({"name": p["name"], "polygon": [[x0, y0], [x1, y0], [x1, y1], [x0, y1], [x0, y0]],
                        "tint": list(tint)})
    people = []
    for p in places:
        spec = p.get("people")
        if not spec:
            continue
        radius = float(spec.get("radius", 0.22))
        goals = _people_goals(p, seg_a, seg_b, furniture, (dx, dy), radius)
        hi = int(spec["count"][1])
        if len(goals) < max(2, hi):
            _fail(layout, f"place {p['name']!r}: room for {len(goals)} people goals, needs {max(2, hi)}")
        people.append({"name": p["name"], "count": list(spec["count"]), "speed": list(spec.get("speed", [0.5, 1.1])),
                       "radius": radius, "dwell": list(spec.get("dwell", [1.0, 5.0])), "goals": goals})
    textures[str(_DOCK_TEXTURE)] = "dock"
    return {"name": str(layout["name"]), "version": 1, "description": str(layout.get("description", "")),
            "textures": textures, "walls": walls, "furniture": furniture, "regions": regions,
            "dock": [dx, dy, dth], "route": route, "people": people}


def _visit_points(layout: Mapping[str, Any], p: Mapping[str, Any]) -> list[tuple[float, float]]:
    """The tour stops in place ``p``: its ``visit`` point, its list of points (driven in order,
    e.g. a loop round a room's table, so that the map has nodes deep inside it), or its centre."""
    x0, y0, x1, y1 = p["rect"]
    v = p.get("visit", [(x0 + x1) / 2, (y0 + y1) / 2])
    where = f"places[{p['name']!r}].visit"
    if not isinstance(v, (list, tuple)) or not v:
        _fail(layout, f"{where} must be [x, y] or a non-empty list of [x, y]")
    points = v if isinstance(v[0], (list, tuple)) else [v]
    out = []
    for q in points:
        if not isinstance(q, (list, tuple)) or len(q) != 2:
            _fail(layout, f"{where} must be [x, y] or a non-empty list of [x, y], got {q!r}")
        x, y = (_num(layout, c, where) for c in q)
        if not (x0 < x < x1 and y0 < y < y1):
            _fail(layout, f"{where} point {[x, y]} lies outside the place's rect {list(p['rect'])}")
        out.append((x, y))
    return out


# --------------------------------------------------------------------------- generator
_ROOM_NAMES = ("kitchen", "lab", "library", "lounge", "print room", "mail room", "studio", "archive",
               "workshop", "gym", "canteen", "seminar room")


def _room_furniture(rng: np.random.Generator, w: float, h: float, door_side: str) -> list[dict[str, Any]]:
    """A table in the half of the room away from the door, and a shelf on the back wall."""
    tw, th = min(2.0, w - 2.0), min(1.0, h - 2.5)
    items = []
    if tw >= 0.75 and th >= 0.5:
        cy = h - 1.25 - th / 2 if door_side == "south" else 1.25 + th / 2
        items.append({"name": "table", "kind": "table", "rect": [w / 2 + float(rng.choice([-0.5, 0.0, 0.5])) * (w > 4.5),
                                                                 cy, tw, th], "texture": int(rng.integers(9, 12))})
    sy = h - 0.2 if door_side == "south" else 0.2
    items.append({"name": "shelf", "kind": "shelf", "rect": [min(1.0, w / 4), sy, 1.0, 0.3], "texture": 12})
    return items


def _room_loop(x: float, w: float, ry0: float, ry1: float, side: int, offset: float) -> list[list[float]]:
    """The tour's loop in a generated room: in by the door, along the band between the door wall
    and the table, into the far corner beside the table (away from the shelf), back and across
    the band. A map built from a single stop by the door has few nodes inside the room, and
    those sit next to the corridor (docs/nav.md, "Generated floors")."""
    band = ry1 - 1.0 if side == 0 else ry0 + 1.0         # 1 m inside the door wall
    deep = ry0 + 1.0 if side == 0 else ry1 - 1.0         # 1 m from the back wall
    far = x + w - 0.6
    return [[x + offset, band], [far, band], [far, deep], [far, band], [x + 0.6, band]]


def generate_layout(seed: int, rooms: int = 6, lookalike: bool = True) -> dict[str, Any]:
    """A random floor layout: a corridor ring (sometimes with a cross corridor) with ``rooms``
    rooms on its outer sides, each with a door; the dock in the first room.

    :param seed: generator seed (same seed, same layout).
    :param rooms: number of rooms (3-12).
    :param lookalike: make two rooms on the same side identical (size, door, furniture, texture).
    """
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)):
        raise TypeError(f"seed must be an int, got {type(seed).__name__}")
    if isinstance(rooms, bool) or not isinstance(rooms, (int, np.integer)) or not 3 <= rooms <= 12:
        raise ValueError(f"rooms must be an integer in [3, 12], got {rooms!r}")
    rng = np.random.default_rng(seed)
    depth = float(rng.choice([4.0, 4.5, 5.0]))
    per_side = [0, 0]                                 # rooms on the south and north sides
    for k in range(rooms):
        per_side[k % 2] += 1
    widths = [[float(rng.choice([4.0, 4.5, 5.0, 5.5, 6.0])) for _ in range(n)] for n in per_side]
    if lookalike and per_side[0] >= 2:
        widths[0][1] = widths[0][0]
    inner = max(sum(widths[0]), sum(widths[1])) + 2.0
    x0, y0 = 0.0, depth
    x1, y1 = x0 + inner + 4.0, y0 + float(rng.choice([8.0, 9.0, 10.0]))
    places: list[dict[str, Any]] = [
        {"name": "south corridor", "rect": [x0, y0, x1, y0 + 2], "kind": "corridor", "texture": 3},
        {"name": "north corridor", "rect": [x0, y1 - 2, x1, y1], "kind": "corridor", "texture": 3},
        {"name": "west corridor", "rect": [x0, y0 + 2, x0 + 2, y1 - 2], "kind": "corridor", "texture": 4},
        {"name": "east corridor", "rect": [x1 - 2, y0 + 2, x1, y1 - 2], "kind": "corridor", "texture": 4},
    ]
    doors: list[dict[str, Any]] = [
        {"places": ["south corridor", "west corridor"], "width": None},
        {"places": ["south corridor", "east corridor"], "width": None},
        {"places": ["north corridor", "west corridor"], "width": None},
        {"places": ["north corridor", "east corridor"], "width": None},
    ]
    cross = bool(rng.random() < 0.5)
    if cross:
        cx = round(float(rng.uniform(x0 + 6, x1 - 8)) / 0.5) * 0.5
        places.append({"name": "cross corridor", "rect": [cx, y0 + 2, cx + 2, y1 - 2], "kind": "corridor", "texture": 5})
        doors += [{"places": ["south corridor", "cross corridor"], "width": None},
                  {"places": ["north corridor", "cross corridor"], "width": None}]
    names = [str(n) for n in rng.permutation(_ROOM_NAMES)]
    sides: tuple[list[str], list[str]] = ([], [])          # room names, south then north
    for side, ws in enumerate(widths):
        x = x0 + 2.0 + float(rng.choice([0.0, 0.5, 1.0]))
        for k, w in enumerate(ws):
            twin = lookalike and side == 0 and k < 2
            name = f"meeting room {k + 1}" if twin else names.pop()
            offset = 1.0 if twin else float(rng.choice([1.0, 1.5, 2.0, w - 1.5]))
            ry0, ry1 = (0.0, depth) if side == 0 else (y1, y1 + depth)
            # twins draw their furniture from the same seed: the same table and shelf
            frng = np.random.default_rng([seed, 1]) if twin else rng
            p = {"name": name, "rect": [x, ry0, x + w, ry1], "kind": "room",
                 "tint": [225, 215, 240] if twin else [int(v) for v in rng.integers(200, 246, size=3)],
                 "texture": 8 if twin else int(rng.integers(9, 15)),
                 "furniture": _room_furniture(frng, w, depth, "north" if side == 0 else "south"),
                 "visit": _room_loop(x, w, ry0, ry1, side, offset)}
            if k % 2 == 1 and not twin:
                p["people"] = {"count": [0, 2], "speed": [0.5, 1.0]}
            places.append(p)
            corridor = "south corridor" if side == 0 else "north corridor"
            doors.append({"places": [name, corridor], "centre": [x + offset, ry1 if side == 0 else ry0], "width": 1.0})
            sides[side].append(name)
            x += w
    south, north = sides
    home = next(p for p in places if p["name"] == north[0])   # the dock: first north room, by its west wall
    hx0, hy0, hx1, hy1 = home["rect"]
    home["furniture"] = [f for f in home["furniture"] if f["kind"] != "shelf"]
    home.pop("people", None)
    dock = {"pose": [hx0 + 0.6, hy0 + depth / 2 + 0.5, 0.0]}
    # rooms in ring order; the legs between them run along the corridors. The east corridor is
    # driven end to end (south to north) and the cross corridor north to south, so that every
    # corridor leg of the ring is on the tour: a map that never drove the north corridor's east
    # end has no path along it, and the plan to the east corridor from the north went round
    # by the slow south corridor (docs/nav.md, "Generated floors")
    east = next(p for p in places if p["name"] == "east corridor")
    ex = (east["rect"][0] + east["rect"][2]) / 2
    east["visit"] = [[ex, y0 + 2.5], [ex, y1 - 2.5]]
    if cross:   # down the cross corridor and out into the south corridor (its junction mapped too)
        cross_p = next(p for p in places if p["name"] == "cross corridor")
        cross_p["visit"] = [[cx + 1.0, y1 - 2.5], [cx + 1.0, y0 + 2.5]]
        places[0]["visit"] = [cx + 1.0, y0 + 1.0]
    tour = ["west corridor", *south, "east corridor", *(["cross corridor", "south corridor"] if cross else []),
            *north[::-1]]
    return {"name": f"generated_{seed}", "description": f"generate_layout(seed={seed}, rooms={rooms})",
            "places": places, "doors": doors, "dock": dock, "tour": tour}


def generate_floor(seed: int, rooms: int = 6, lookalike: bool = True) -> dict[str, Any]:
    """The floor document of :func:`generate_layout` (load it with ``Floor.from_dict``)."""
    return build_floor(generate_layout(seed, rooms, lookalike))


# --------------------------------------------------------------------------- hand-made floors
_MEETING = [
    {"name": "table", "kind": "table", "rect": [2.5, 1.6, 2.0, 0.9], "texture": 9},
    {"name": "chair", "kind": "chair", "rect": [1.7, 0.8, 0.45, 0.45], "texture": 2},
    {"name": "chair", "kind": "chair", "rect": [3.3, 0.8, 0.45, 0.45], "texture": 2},
    {"name": "screen", "kind": "shelf", "rect": [0.2, 1.6, 0.3, 1.2], "texture": 10},
]

HANDMADE: dict[str, dict[str, Any]] = {
    "office_loop": {
        "name": "office_loop",
        "description": "Corridor ring round a central block; lobby with the dock, two identical "
                       "meeting rooms side by side, kitchen, lab, library, narrow-door server room.",
        "templates": {"meeting": _MEETING},
        "places": [
            {"name": "lobby", "rect": [0, 6, 4, 12], "texture": 0, "tint": [235, 222, 200],
             "furniture": [{"name": "sofa", "kind": "sofa", "rect": [1.6, 5.5, 1.8, 0.6], "texture": 5}],
             "people": {"count": [0, 2], "speed": [0.5, 1.0]}},
            {"name": "south corridor", "rect": [4, 4, 26, 6], "kind": "corridor", "texture": 3},
            {"name": "north corridor", "rect": [4, 12, 26, 14], "kind": "corridor", "texture": 3},
            {"name": "west corridor", "rect": [4, 6, 6, 12], "kind": "corridor", "texture": 4},
            {"name": "east corridor", "rect": [24, 6, 26, 12], "kind": "corridor", "texture": 4},
            {"name": "meeting room 1", "rect": [8, 0, 13, 4], "texture": 8, "tint": [225, 215, 240],
             "furniture": "meeting", "visit": [[10.5, 2.7], [12.3, 2.7], [12.3, 1.0], [12.3, 2.7]]},
            {"name": "meeting room 2", "rect": [13, 0, 18, 4], "texture": 8, "tint": [240, 215, 225],
             "furniture": "meeting", "visit": [[15.5, 2.7], [17.3, 2.7], [17.3, 1.0], [17.3, 2.7]]},
            {"name": "kitchen", "rect": [18, 0, 24, 4], "texture": 7, "tint": [210, 235, 205],
             "furniture": [{"name": "counter", "kind": "counter", "rect": [3.0, 0.35, 4.0, 0.6], "texture": 7},
                           {"name": "island", "kind": "table", "rect": [3.0, 2.0, 1.6, 0.8], "texture": 11}],
             "people": {"count": [1, 2], "speed": [0.5, 0.9]},
             "visit": [[19.2, 2.8], [19.2, 1.2], [22.8, 1.2], [22.8, 2.8]]},
            {"name": "lab", "rect": [6, 14, 14, 18], "texture": 12, "tint": [220, 235, 240],
             "furniture": [{"name": "bench", "kind": "desk", "rect": [2.5, 2.6, 2.4, 0.7], "texture": 1},
                           {"name": "bench", "kind": "desk", "rect": [5.8, 2.6, 2.4, 0.7], "texture": 1}],
             "people": {"count": [1, 3], "speed": [0.5, 1.1]},
             "visit": [[7.5, 15.3], [12.5, 15.3], [10.0, 15.6]]},
            {"name": "library", "rect": [14, 14, 22, 18], "texture": 13, "tint": [240, 235, 205],
             "furniture": [{"name": "shelf", "kind": "shelf", "rect": [2.0, 3.7, 3.0, 0.4], "texture": 14},
                           {"name": "shelf", "kind": "shelf", "rect": [6.0, 3.7, 3.0, 0.4], "texture": 14}],
             "visit": [[15.5, 16.0], [20.5, 16.0], [18.0, 15.5]]},
            {"name": "server room", "rect": [26, 7, 29, 11], "texture": 15, "tint": [215, 215, 215],
             "furniture": [{"name": "rack", "kind": "shelf", "rect": [2.55, 2.0, 0.6, 2.4], "texture": 14}],
             "visit": [[27.2, 8.0], [27.2, 10.2], [27.2, 9.125]]},
        ],
        "doors": [
            {"places": ["south corridor", "west corridor"], "width": None},
            {"places": ["north corridor", "west corridor"], "width": None},
            {"places": ["south corridor", "east corridor"], "width": None},
            {"places": ["north corridor", "east corridor"], "width": None},
            {"places": ["lobby", "west corridor"], "centre": [4, 9], "width": 2.0},
            {"places": ["meeting room 1", "south corridor"], "centre": [10.5, 4], "width": 1.0},
            {"places": ["meeting room 2", "south corridor"], "centre": [15.5, 4], "width": 1.0},
            {"places": ["kitchen", "south corridor"], "centre": [21, 4], "width": 1.5},
            {"places": ["lab", "north corridor"], "centre": [9, 14], "width": 1.5},
            {"places": ["library", "north corridor"], "centre": [18, 14], "width": 1.0},
            {"places": ["server room", "east corridor"], "centre": [26, 9.125], "width": 0.75},
        ],
        "dock": {"pose": [0.6, 9.0, 0.0]},
        "tour": ["meeting room 1", "meeting room 2", "kitchen", "server room", "library", "lab",
                 "west corridor", "lobby"],
    },
    "office_wings": {
        "name": "office_wings",
        "description": "Hall with the dock; a wide main corridor and a parallel narrow service "
                       "passage both lead to the workshop; two offices and a copy room off the corridor.",
        "places": [
            {"name": "hall", "rect": [0, 3, 10, 11], "texture": 0, "tint": [235, 222, 200],
             "furniture": [{"name": "desk", "kind": "desk", "rect": [3.0, 6.0, 1.6, 0.8], "texture": 1},
                           {"name": "desk", "kind": "desk", "rect": [6.5, 6.0, 1.6, 0.8], "texture": 1},
                           {"name": "plant", "kind": "plant", "rect": [9.5, 0.5, 0.5, 0.5], "texture": 11}],
             "people": {"count": [2, 4], "speed": [0.5, 1.1]}},
            {"name": "main corridor", "rect": [10, 5, 28, 7], "kind": "corridor", "texture": 3},
            {"name": "service passage", "rect": [10, 9, 28, 10], "kind": "corridor", "texture": 4},
            {"name": "workshop", "rect": [28, 3, 34, 11], "texture": 12, "tint": [220, 235, 240],
             "furniture": [{"name": "bench", "kind": "desk", "rect": [3.5, 1.0, 2.4, 0.7], "texture": 1},
                           {"name": "lathe", "kind": "machine", "rect": [5.2, 4.0, 0.8, 1.4], "texture": 14}],
             "people": {"count": [1, 2], "speed": [0.5, 0.9]},
             "visit": [[30.0, 6.0], [31.8, 7.2], [30.5, 9.0]]},
            {"name": "office a", "rect": [12, 1, 17, 5], "texture": 9, "tint": [225, 215, 240],
             "furniture": [{"name": "desk", "kind": "desk", "rect": [2.5, 1.0, 1.8, 0.7], "texture": 1}],
             "visit": [[13.0, 3.4], [16.0, 3.4], [16.0, 1.7], [14.5, 3.6]]},
            {"name": "office b", "rect": [17, 1, 22, 5], "texture": 10, "tint": [240, 215, 225],
             "furniture": [{"name": "desk", "kind": "desk", "rect": [3.2, 1.2, 1.4, 0.7], "texture": 1},
                           {"name": "cabinet", "kind": "shelf", "rect": [0.4, 2.0, 0.5, 1.2], "texture": 14}],
             "visit": [[18.6, 3.6], [18.6, 1.6], [21.3, 3.4], [19.5, 3.6]]},
            {"name": "copy room", "rect": [22, 2, 26, 5], "texture": 13, "tint": [215, 215, 215],
             "furniture": [{"name": "copier", "kind": "machine", "rect": [2.0, 0.5, 1.2, 0.6], "texture": 14}],
             "visit": [[22.7, 3.9], [22.7, 2.6], [25.3, 2.6], [25.3, 3.9]]},
        ],
        "doors": [
            {"places": ["hall", "main corridor"], "width": None},
            {"places": ["hall", "service passage"], "width": None},
            {"places": ["workshop", "main corridor"], "width": None},
            {"places": ["workshop", "service passage"], "width": None},
            {"places": ["office a", "main corridor"], "centre": [14.5, 5], "width": 1.0},
            {"places": ["office b", "main corridor"], "centre": [19.5, 5], "width": 1.0},
            {"places": ["copy room", "main corridor"], "centre": [24, 5], "width": 1.0},
        ],
        "dock": {"pose": [0.6, 7.0, 0.0]},
        "tour": ["office a", "office b", "copy room", "workshop", "service passage", "hall"],
    },
}
