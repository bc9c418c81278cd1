"""Shortest paths on DM-ARM's topological map (``DMARM.to_networkx()``).

Nodes are episodic neurons with attributes ``pos`` ((x, y) or None) and ``label`` (place name
or None); edge attribute ``weight`` is the distance in metres between stored locations (1.0 when
unknown). Paths are lists of node ids from the start node to a goal node.
"""

from __future__ import annotations

import bisect
import math
from collections.abc import Collection, Hashable, Iterable, Mapping, Sequence
from heapq import heappop, heappush
from itertools import count
from typing import Any

import networkx as nx
import numpy as np

from dmarm_gym.navigation import _kernels

__all__ = ["Polyline", "TopoPlanner", "plan_path", "shortest_path_tree", "waypoint_along"]


def _check_graph(graph: Any) -> None:
    if not isinstance(graph, nx.Graph):
        raise TypeError(f"graph must be a networkx.Graph, got {type(graph).__name__}")


def _goal_set(graph: nx.Graph, goal: Hashable | Collection[Hashable]) -> list[Hashable]:
    if isinstance(goal, (set, frozenset, list, tuple)):
        goals = list(goal)
    else:
        goals = [goal]
    if not goals:
        raise ValueError("goal must name at least one node")
    missing = [g for g in goals if g not in graph]
    if missing:
        raise ValueError(f"goal node(s) {missing[:5]} not in the graph")
    return goals


def _edge_weight(data: dict[str, Any], weight: str) -> float:
    w = data.get(weight, 1.0)
    try:
        w = float(w)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"edge attribute {weight!r} must be a number, got {w!r}") from exc
    if not (math.isfinite(w) and w >= 0.0):
        raise ValueError(f"edge attribute {weight!r} must be finite and >= 0, got {w}")
    return w


def shortest_path_tree(
    graph: nx.Graph, goals: Iterable[Hashable], weight: str = "weight"
) -> tuple[dict[Hashable, float], dict[Hashable, Hashable | None]]:
    """Multi-source Dijkstra from ``goals``: distance to the nearest goal and next hop towards it.

    :param graph: undirected map graph.
    :param goals: goal nodes (all must be in ``graph``).
    :param weight: edge attribute holding the length (missing: 1.0).
    :return: ``(dist, next_hop)``; ``next_hop[n]`` is the neighbour of ``n`` one step closer
        to a goal (None for goals). Unreachable nodes are absent.
    """
    _check_graph(graph)
    goals = _goal_set(graph, list(goals))
    # Multi-source Dijkstra from the goals (heap ordered by distance, then push order; the
    # same distances and ties as nx.multi_source_dijkstra, tested against it), keeping only
    # each node's predecessor instead of a full path list per node.
    adj = graph.adj
    inf = math.inf
    dist: dict[Hashable, float] = {}
    seen: dict[Hashable, float] = {}
    hop: dict[Hashable, Hashable] = {}
    order = count()
    fringe: list[tuple[float, int, Hashable]] = []
    for g in goals:
        seen[g] = 0
        heappush(fringe, (0, next(order), g))
    while fringe:
        d, _, v = heappop(fringe)
        if v in dist:
            continue
        dist[v] = d
        for u, data in adj[v].items():
            w = data.get(weight, 1.0)
            if type(w) is not float or not 0.0 <= w < inf:
                w = _edge_weight(data, weight)       # converts, or raises on a bad weight
            vu = d + w
            if u not in dist and (u not in seen or vu < seen[u]):  # weights are >= 0
                seen[u] = vu
                heappush(fringe, (vu, next(order), u))
                hop[u] = v
    # keys: the goals, then the other nodes in order of distance (as networkx builds its paths)
    next_hop: dict[Hashable, Hashable | None] = dict.fromkeys(goals)
    for v in dist:
        if v not in next_hop:
            next_hop[v] = hop[v]
    return dist, next_hop


def _csr_of(graph: nx.Graph, weight: str) -> tuple[list[Hashable], dict[Hashable, int], np.ndarray, np.ndarray,
                                                np.ndarray] | None:
    """``graph``'s adjacency as CSR arrays for :func:`_kernels.dijkstra`: ``(nodes, index,
    indptr, indices, weights)`` in the graph's node order, each node's neighbours in its
    adjacency order (the order :func:`shortest_path_tree` relaxes them), weights converted as
    there. None for a multigraph or when an edge has a bad weight: then the Python search
    runs (and raises only if it reaches that edge, as before)."""
    if graph.is_multigraph():
        return None
    nodes = list(graph)
    index = {n: i for i, n in enumerate(nodes)}
    adj = graph._adj                   # the dicts behind graph.adj (same order, no view objects)
    counts = [0]
    cols: list[int] = []
    ws: list[Any] = []
    for v in nodes:
        nbrs = adj[v]
        cols.extend(map(index.__getitem__, nbrs))
        ws.extend([d.get(weight, 1.0) for d in nbrs.values()])
        counts.append(len(nbrs))
    indptr = np.cumsum(np.array(counts, dtype=np.int64))
    if set(map(type, ws)) - {float}:
        try:
            ws = [w if type(w) is float else _edge_weight({weight: w}, weight) for w in ws]
        except ValueError:
            return None
    w_arr = np.array(ws, dtype=np.float64)
    if not np.all((w_arr >= 0.0) & (w_arr < math.inf)):
        return None
    return nodes, index, indptr, np.array(cols, dtype=np.int64), w_arr


def _tree_from_csr(csr: tuple[list[Hashable], dict[Hashable, int], np.ndarray, np.ndarray, np.ndarray],
                   goals: list[Hashable]) -> tuple[dict[Hashable, float], dict[Hashable, Hashable | None]]:
    """:func:`shortest_path_tree` on the CSR arrays of :func:`_csr_of` (the same dicts, in the
    same key order, with the same float distances)."""
    nodes, index, indptr, indices, weights = csr
    src = np.array([index[g] for g in goals], dtype=np.int64)
    order, dist, hop, k = _kernels.dijkstra(indptr, indices, weights, src)
    settled = order[:k]
    keys = [nodes[i] for i in settled.tolist()]
    out: dict[Hashable, float] = dict(zip(keys, dist[settled].tolist(), strict=True))
    for g in goals:
        out[g] = 0                       # the Python search stores the goals' int 0
    next_hop: dict[Hashable, Hashable | None] = dict.fromkeys(goals)
    for v, h in zip(keys, hop[settled].tolist(), strict=True):
        if v not in next_hop:
            next_hop[v] = nodes[h]
    return out, next_hop


def _follow(next_hop: dict[Hashable, Hashable | None], start: Hashable) -> list[Hashable]:
    path = [start]
    hop = next_hop[start]
    while hop is not None:
        path.append(hop)
        hop = next_hop[hop]
    return path


def plan_path(
    graph: nx.Graph,
    start_node: Hashable,
    goal: Hashable | Collection[Hashable],
    weight: str = "weight",
) -> list[Hashable] | None:
    """Shortest path from ``start_node`` to ``goal`` (a node, or the nearest of a set/list of nodes).

    :param graph: undirected map graph (``DMARM.to_networkx()``).
    :param start_node: node id to start from.
    :param goal: goal node id, or a list/tuple/set of goal node ids (the nearest is used).
    :param weight: edge attribute with the edge length.
    :return: the node ids from ``start_node`` to a goal (inclusive), or None if unreachable.
    :raises ValueError: if the start or a goal node is not in the graph, or a weight is bad.
    """
    _check_graph(graph)
    if start_node not in graph:
        raise ValueError(f"start_node {start_node!r} not in the graph")
    dist, next_hop = shortest_path_tree(graph, _goal_set(graph, goal), weight)
    if start_node not in dist:
        return None
    return _follow(next_hop, start_node)


def _is_good_pos(pos: Any) -> bool:
    try:
        _as_xy(pos)
    except (TypeError, ValueError):
        return False
    return True


def _xy_floats(position: Any) -> tuple[float, float]:
    """``(x, y)`` of a position as Python floats (validated like :func:`_as_xy`)."""
    if type(position) is np.ndarray and position.dtype == np.float64 and position.shape == (2,):
        x, y = position.tolist()
    elif type(position) is tuple and len(position) == 2 and type(position[0]) is float \
            and type(position[1]) is float:
        x, y = position
    else:
        xy = _as_xy(position)
        return float(xy[0]), float(xy[1])
    if not (math.isfinite(x) and math.isfinite(y)):
        _as_xy(position)                     # raises with the usual message
    return x, y


def _as_xy(position: Any, name: str = "position") -> np.ndarray:
    xy = np.asarray(position, dtype=np.float64).reshape(-1)
    if xy.shape[0] < 2:
        raise ValueError(f"{name} must have at least (x, y), got shape {np.shape(position)}")
    xy = xy[:2]
    if not np.all(np.isfinite(xy)):
        raise ValueError(f"{name} must be finite, got {xy}")
    return xy


class TopoPlanner:
    """Plan on a topological map to a named place or to the node nearest a position.

    The planner caches one shortest-path tree per goal, so repeated queries from changing start
    nodes (a moving robot) cost a dictionary walk. Call :meth:`update` when the map changes.

    :param graph: the map, e.g. ``memory.to_networkx()``.
    :param weight: edge attribute with the edge length.
    :param max_edge: ignore edges longer than this (m; None keeps all). Topology edges can link
        similar-looking places far apart; a bound keeps paths to edges the robot can drive.
    :param power: plan with edge costs ``length ** power``; ``power > 1`` prefers chains of short
        edges (which follow where the robot actually drove) over long shortcuts.
    :param link_radius: also join located nodes whose stored locations lie closer than this
        (m; edge ``kind`` ``"proximity"``; None: no extra edges). On a map with
        location-coherent nodes (``location_mismatch``) nodes this close were driven through
        in free space, and the links join driven chains that the map's own edges leave apart.
    :param node_cost: optional factor per node (finite, > 0; missing nodes 1.0): an edge costs its
        length term times the mean factor of its two ends, e.g. the time per metre in a place
        with a speed limit, so that plans are fastest rather than shortest. Lengths
        (:meth:`path_length`, ``max_edge``) stay metres.
    """

    def __init__(
        self, graph: nx.Graph, weight: str = "weight", max_edge: float | None = None, power: float = 1.0,
        link_radius: float | None = None, node_cost: Mapping[Hashable, float] | None = None,
    ) -> None:
        if max_edge is not None and (isinstance(max_edge, bool) or not isinstance(max_edge, (int, float))
                                     or not max_edge > 0):
            raise ValueError(f"max_edge must be None or a number > 0, got {max_edge!r}")
        if link_radius is not None and (isinstance(link_radius, bool) or not isinstance(link_radius, (int, float))
                                        or not math.isfinite(link_radius) or not link_radius > 0):
            raise ValueError(f"link_radius must be None or a finite number > 0, got {link_radius!r}")
        self.link_radius = None if link_radius is None else float(link_radius)
        if isinstance(power, bool) or not isinstance(power, (int, float)) or not 0.0 < power <= 4.0:
            raise ValueError(f"power must be a number in (0, 4], got {power!r}")
        self.weight = weight
        self.max_edge = None if max_edge is None else float(max_edge)
        self.power = float(power)
        self.node_cost = None if node_cost is None else _node_costs(node_cost)
        self._cost = weight if self.power == 1.0 and self.node_cost is None else "_planner_cost"
        self.update(graph)

    def update(self, graph: nx.Graph) -> None:
        """Replace the map (drops cached trees).

        :raises ValueError: if a node has a malformed ``pos`` or an edge a bad weight.
        """
        _check_graph(graph)
        if self.link_radius is not None:
            graph = _with_proximity_links(graph, self.link_radius, self.weight)
        if self.max_edge is not None:
            limit = self.max_edge
            long_edges = [(a, b) for a, b, d in graph.edges(data=True) if _edge_weight(d, self.weight) > limit]
            if long_edges:
                graph = graph.copy()
                graph.remove_edges_from(long_edges)
        if self._cost != self.weight:
            graph = graph.copy()
            f = self.node_cost or {}
            for a, b, d in graph.edges(data=True):
                d[self._cost] = _edge_weight(d, self.weight) ** self.power * 0.5 * (f.get(a, 1.0) + f.get(b, 1.0))
        self.graph = graph
        self._trees: dict[Hashable, tuple[dict, dict]] = {}
        ids, xy = [], []
        places: dict[str, list[Hashable]] = {}
        for node, data in graph.nodes(data=True):
            pos = data.get("pos")
            if pos is not None:
                ids.append(node)
                xy.append(pos)
            label = data.get("label")
            if label is not None:
                places.setdefault(str(label), []).append(node)
        arr: np.ndarray | None = np.zeros((0, 2))
        if ids:
            try:
                arr = np.array(xy, dtype=np.float64).reshape(len(ids), -1)
            except (TypeError, ValueError):
                arr = None
        if arr is None or arr.shape[1] < 2 or not np.all(np.isfinite(arr)):
            bad = next((n for n, p in zip(ids, xy, strict=True) if not _is_good_pos(p)), None)
            if bad is not None:
                raise ValueError(f"pos of node {bad!r} must be a finite (x, y), got {graph.nodes[bad]['pos']!r}")
            # every pos is a finite (x, y) plus extra coordinates (mixed lengths, or a non-finite
            # third entry): only (x, y) is used
            arr = np.array([_as_xy(p) for p in xy]).reshape(len(ids), 2)
        self._csr: Any = False           # built at the first tree (None: the Python search)
        self._pos_ids = ids
        self._pos_xy = arr[:, :2].copy()
        self._pos_x = self._pos_xy[:, 0].copy()
        self._pos_y = self._pos_xy[:, 1].copy()
        self._places = places

    @property
    def places(self) -> tuple[str, ...]:
        """Place labels present on at least one node, sorted."""
        return tuple(sorted(self._places))

    def nodes_of(self, place: str) -> list[Hashable]:
        """Nodes labelled ``place``.

        :raises ValueError: if no node carries that label (the message lists the known places).
        """
        if not isinstance(place, str):
            raise TypeError(f"place must be a str, got {type(place).__name__}")
        if place not in self._places:
            raise ValueError(f"unknown place {place!r}; places on the map: {list(self.places)}")
        return list(self._places[place])

    def place_centre(self, place: str) -> Hashable:
        """The node of ``place`` whose stored location is most central (medoid) among the place's
        located nodes; any node of the place if none has a location.

        :raises ValueError: unknown place (lists the known ones).
        """
        nodes = self.nodes_of(place)
        located = [(n, self.graph.nodes[n]["pos"]) for n in nodes if self.graph.nodes[n].get("pos") is not None]
        if not located:
            return nodes[0]
        xy = np.array([_as_xy(p) for _, p in located])
        d = np.hypot(xy[:, None, 0] - xy[None, :, 0], xy[:, None, 1] - xy[None, :, 1]).sum(axis=1)
        return located[int(np.argmin(d))][0]

    def place_goal(
        self,
        place: str,
        start: Hashable | None = None,
        evidence: dict[Hashable, str] | None = None,
        depth_share: float = 0.5,
    ) -> Hashable:
        """A goal node well inside ``place``: its *depth* (distance from its stored location to
        the nearest node of another place) is at least ``depth_share`` of the place's largest
        depth, and among those it is the one cheapest to reach from ``start`` (the deepest if
        ``start`` is None or reaches none).

        ``evidence`` maps nodes to the place they were *told* (their own label votes, e.g.
        :func:`dmarm_gym.navigation.navigate.label_evidence`): when some node of ``place`` has
        evidence, only those are candidates and only evidence nodes count as "another place",
        so nodes whose label was read from a look-alike elsewhere neither become the goal nor
        make a place look shallow. Without evidence the map's labels are used. A node labelled
        ``place`` at a door, where the mapping route enters and leaves, has a small depth; the
        place's medoid (:meth:`place_centre`) can lie outside it.

        :raises ValueError: unknown place (lists the known ones), ``depth_share`` not in [0, 1].
        """
        if isinstance(depth_share, bool) or not isinstance(depth_share, (int, float)) or not 0.0 <= depth_share <= 1.0:
            raise ValueError(f"depth_share must be a number in [0, 1], got {depth_share!r}")
        nodes = self.nodes_of(place)
        g = self.graph
        located = [n for n in nodes if g.nodes[n].get("pos") is not None]
        if not located:
            return nodes[0]
        told = {n: str(p) for n, p in (evidence or {}).items() if n in g and g.nodes[n].get("pos") is not None}
        cands = [n for n in located if told.get(n) == place]
        if cands:
            others = [n for n, p in told.items() if p != place]
        else:
            cands = located
            others = [n for n, d in g.nodes(data=True) if d.get("pos") is not None and d.get("label") != place]
        cxy = np.array([_as_xy(g.nodes[n]["pos"]) for n in cands])
        if others:
            oxy = np.array([_as_xy(g.nodes[n]["pos"]) for n in others])
            depth = np.full(len(cands), np.inf)
            for i in range(0, len(oxy), 512):                      # bounded memory on large maps
                blk = oxy[i:i + 512]
                d = np.hypot(cxy[:, None, 0] - blk[None, :, 0], cxy[:, None, 1] - blk[None, :, 1]).min(axis=1)
                np.minimum(depth, d, out=depth)
        else:
            depth = np.zeros(len(cands))
        deep = [c for c, dp in zip(cands, depth.tolist(), strict=True) if dp >= depth_share * float(depth.max())]
        if start is not None and start in g:
            dist, _ = self._tree(("from", start), [start])
            reach = [c for c in deep if c in dist]
            if reach:
                return min(reach, key=lambda c: dist[c])
        return cands[int(np.argmax(depth))]

    def plan_to_node(self, start: Hashable, goal: Hashable) -> list[Hashable] | None:
        """Shortest path from ``start`` to ``goal`` (None if unreachable).

        :raises ValueError: if either node is not in the map.
        """
        if goal not in self.graph:
            raise ValueError(f"goal node {goal!r} not in the map")
        return self._path(start, ("node", goal), [goal])

    def plan_to_nearest(self, start: Hashable, goals: Sequence[Hashable]) -> list[Hashable] | None:
        """Shortest path from ``start`` to the nearest of ``goals`` by the planner's edge cost:
        ``plan_path(self.graph, start, list(goals), weight=<the planner's cost>)`` from the
        planner's compiled tree, cached per goal list (None if unreachable).

        :raises ValueError: ``start`` or a goal not in the map, no goal.
        """
        goals = _goal_set(self.graph, list(goals))
        return self._path(start, ("nearest", tuple(goals)), goals)

    def position(self, node: Hashable) -> np.ndarray | None:
        """Stored (x, y) of ``node`` or None if it has none.

        :raises ValueError: if ``node`` is not in the map.
        """
        if node not in self.graph:
            raise ValueError(f"node {node!r} not in the map")
        pos = self.graph.nodes[node].get("pos")
        return None if pos is None else _as_xy(pos)

    def nearest_node(self, position: Sequence[float]) -> Hashable | None:
        """The node whose stored location is nearest ``position`` (None if no node has one)."""
        x, y = _xy_floats(position)
        if not self._pos_ids:
            return None
        # same sums and first-on-ties argmin as ((xy - p) ** 2).sum(axis=1).argmin(), compiled,
        # from a grid of the nodes on large maps (the same node)
        cs, ci, x0, y0, h, nx, ny = self._grid()
        return self._pos_ids[_kernels.nearest_of(self._pos_x, self._pos_y, cs, ci, x0, y0, h, nx, ny, x, y)]

    def _grid(self) -> tuple[np.ndarray, np.ndarray, float, float, float, int, int]:
        """The uniform grid of the located nodes that :func:`_kernels.grid_nearest` searches
        (made at the first look-up after :meth:`update`; ``nx = 0``: none, below
        ``_GRID_MIN_NODES`` nodes)."""
        got = self.__dict__.get("_grid_of")
        if got is None or got[0] is not self._pos_x:
            got = (self._pos_x, _node_grid(self._pos_x, self._pos_y))
            self._grid_of = got
        return got[1]

    def _tree(self, key: Hashable, goals: list[Hashable]) -> tuple[dict, dict]:
        tree = self._trees.get(key)
        if tree is None:
            if self._csr is False:
                self._csr = _csr_of(self.graph, self._cost)
            if self._csr is None:
                tree = shortest_path_tree(self.graph, goals, self._cost)
            else:
                _check_graph(self.graph)
                tree = _tree_from_csr(self._csr, _goal_set(self.graph, list(goals)))
            self._trees[key] = tree
        return tree

    def _path(self, start: Hashable, key: Hashable, goals: list[Hashable]) -> list[Hashable] | None:
        if start not in self.graph:
            raise ValueError(f"start node {start!r} not in the map")
        dist, next_hop = self._tree(key, goals)
        if start not in dist:
            return None
        return _follow(next_hop, start)

    def plan_to_place(self, start: Hashable, place: str) -> list[Hashable] | None:
        """Shortest path from ``start`` to the nearest node labelled ``place`` (None if unreachable).

        :raises ValueError: unknown place (lists the known ones) or start not in the map.
        """
        goals = self.nodes_of(place)
        return self._path(start, ("place", place), goals)

    def plan_to_position(self, start: Hashable, position: Sequence[float]) -> list[Hashable] | None:
        """Shortest path from ``start`` to the node nearest ``position`` (None if none/unreachable)."""
        goal = self.nearest_node(position)
        if goal is None:
            return None
        return self._path(start, ("node", goal), [goal])

    def path_length(self, path: Sequence[Hashable]) -> float:
        """Summed edge weights along ``path``."""
        total = 0.0
        for a, b in zip(path[:-1], path[1:], strict=True):
            total += _edge_weight(self.graph.edges[a, b], self.weight)
        return total

    def path_positions(self, path: Sequence[Hashable]) -> np.ndarray:
        """``(k, 2)`` stored locations of the nodes of ``path`` that have one, in path order."""
        pts = [p for p in (self.graph.nodes[n].get("pos") for n in path) if p is not None]
        return np.array(pts, dtype=np.float64).reshape(-1, 2)

    def next_waypoint(
        self, path: Sequence[Hashable], position: Sequence[float], lookahead: float = 0.75
    ) -> np.ndarray | None:
        """Stored location to steer to along ``path`` from ``position`` (see :func:`waypoint_along`)."""
        return waypoint_along(self.path_positions(path), position, lookahead)


#: located nodes from which :meth:`TopoPlanner.nearest_node` searches a grid (below: all nodes)
_GRID_MIN_NODES = 64


def _node_grid(px: np.ndarray, py: np.ndarray) -> tuple[np.ndarray, np.ndarray, float, float, float, int, int]:
    """``(cell_start, cell_items, x0, y0, h, nx, ny)`` of :func:`_kernels.grid_nearest`: cells
    of size ``h`` (about 4 nodes in 9 cells' worth of area per node... half the mean node
    spacing), at most about ``4 n`` of them; ``nx = 0`` below ``_GRID_MIN_NODES`` nodes."""
    n = px.shape[0]
    none = (np.zeros(1, np.int64), np.zeros(0, np.int64), 0.0, 0.0, 1.0, 0, 0)
    if n < _GRID_MIN_NODES:
        return none
    x0, y0 = float(px.min()), float(py.min())
    w, hgt = float(px.max()) - x0, float(py.max()) - y0
    h = max(0.5 * math.sqrt(w * hgt / n), max(w, hgt) / (4.0 * n), 1e-6)
    if not (math.isfinite(h) and math.isfinite(w / h) and math.isfinite(hgt / h)):
        return none
    nx, ny = int(math.floor(w / h)) + 1, int(math.floor(hgt / h)) + 1
    ix = np.clip(np.floor((px - x0) / h), 0, nx - 1).astype(np.int64)
    iy = np.clip(np.floor((py - y0) / h), 0, ny - 1).astype(np.int64)
    cell = ix * ny + iy
    order = np.argsort(cell, kind="stable")
    starts = np.searchsorted(cell[order], np.arange(nx * ny + 1)).astype(np.int64)
    return starts, order.astype(np.int64), x0, y0, h, nx, ny


def _node_costs(node_cost: Any) -> dict[Hashable, float]:
    if not isinstance(node_cost, Mapping):
        raise TypeError(f"node_cost must be a mapping node -> factor, got {type(node_cost).__name__}")
    out = {}
    for n, v in node_cost.items():
        if isinstance(v, bool) or not isinstance(v, (int, float, np.floating, np.integer)) \
                or not math.isfinite(v) or not v > 0:
            raise ValueError(f"node_cost[{n!r}] must be a finite number > 0, got {v!r}")
        out[n] = float(v)
    return out


def _with_proximity_links(graph: nx.Graph, radius: float, weight: str) -> nx.Graph:
    """A copy of ``graph`` with an edge (``kind="proximity"``) between every two located nodes
    closer than ``radius`` that the map does not join already."""
    ids = [n for n, d in graph.nodes(data=True) if d.get("pos") is not None and _is_good_pos(d["pos"])]
    out = graph.copy()
    if len(ids) < 2:
        return out
    xy = np.array([_as_xy(graph.nodes[n]["pos"]) for n in ids])
    order = np.argsort(xy[:, 0], kind="stable")          # sweep along x: pairs within radius only
    xs = xy[order, 0]
    for a in range(len(ids)):
        i = int(order[a])
        hi = int(np.searchsorted(xs, xs[a] + radius, side="right"))
        if hi <= a + 1:
            continue
        js = order[a + 1:hi]
        d = np.hypot(xy[js, 0] - xy[i, 0], xy[js, 1] - xy[i, 1])
        for j, dj in zip(js[d < radius].tolist(), d[d < radius].tolist(), strict=True):
            u, v = ids[i], ids[j]
            if u != v and not out.has_edge(u, v):
                out.add_edge(u, v, kind="proximity", **{weight: float(dj)}, count=0)
    return out


class Polyline:
    """A path's stored locations as a polyline, precomputed for repeated carrot queries.

    :param points: ``(k, 2)`` finite locations in path order (k >= 1).
    """

    def __init__(self, points: np.ndarray) -> None:
        pts = np.asarray(points, dtype=np.float64).reshape(-1, 2)
        if pts.shape[0] == 0:
            raise ValueError("a polyline needs at least one point")
        if not np.all(np.isfinite(pts)):
            raise ValueError("polyline points must be finite")
        self.points = pts
        self._a = pts[:-1]
        self._v = np.diff(pts, axis=0)
        self._len = np.hypot(self._v[:, 0], self._v[:, 1])
        self._len2 = np.where(self._len > 0, self._len, 1.0) ** 2
        self._cum = np.concatenate([[0.0], np.cumsum(self._len)])
        self._ax, self._ay = self._a[:, 0].copy(), self._a[:, 1].copy()
        self._vx, self._vy = self._v[:, 0].copy(), self._v[:, 1].copy()
        self._cum_list = self._cum.tolist()
        self._len_list = self._len.tolist()

    @property
    def length(self) -> float:
        """Total length (m)."""
        return float(self._cum[-1])

    def carrot(self, x: float, y: float, lookahead: float) -> np.ndarray:
        """The point ``lookahead`` metres past the projection of (x, y), see :func:`waypoint_along`."""
        pts = self.points
        if pts.shape[0] == 1:
            return pts[0].copy()
        i, t_i = _kernels.nearest_segment(self._ax, self._ay, self._vx, self._vy, self._len2,
                                          float(x), float(y))
        cum, length = self._cum_list, self._len_list
        s_target = cum[i] + t_i * length[i] + max(float(lookahead), 0.0)
        if s_target >= cum[-1]:
            return pts[-1].copy()
        j = bisect.bisect_right(cum, s_target) - 1
        frac = (s_target - cum[j]) / length[j] if length[j] > 0 else 0.0
        return pts[j] + frac * self._v[j]


def _nearest_segment_reference(line: Polyline, x: float, y: float) -> tuple[int, float]:
    """The numpy formulas of the carrot's nearest-segment search (reference for the kernel)."""
    ax, ay, vx, vy = line._ax, line._ay, line._vx, line._vy
    t = ((x - ax) * vx + (y - ay) * vy) / line._len2
    np.clip(t, 0.0, 1.0, out=t)
    dx = ax + t * vx - x
    dy = ay + t * vy - y
    d2 = dx * dx + dy * dy
    i = int(np.flatnonzero(d2 <= d2.min() + 1e-12)[-1])
    return i, float(t[i])


def waypoint_along(points: np.ndarray, position: Sequence[float], lookahead: float = 0.75) -> np.ndarray | None:
    """Pure-pursuit carrot on the polyline through a path's stored locations.

    Projects ``position`` on the nearest polyline segment (the later one on ties) and returns the
    point ``lookahead`` metres further along the polyline (its end if that is shorter). Map
    locations are running averages, so a path may start at a node that lies behind the robot;
    projecting on segments keeps the robot from turning back to it.

    :param points: ``(k, 2)`` locations in path order.
    :param position: the robot's (x, y).
    :param lookahead: metres (>= 0).
    :return: the carrot (a new array), or None if ``points`` is empty.
    """
    xy = _as_xy(position)
    pts = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    if pts.shape[0] == 0:
        return None
    return Polyline(pts).carrot(float(xy[0]), float(xy[1]), lookahead)
