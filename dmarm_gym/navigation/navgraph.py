"""A drivable graph from a DM-ARM map: the map's short links plus links between nearby nodes.

The episodic map (``DMARM.to_networkx()``) links neurons that won together (topology) or one
after the other (temporal links). Some of those links join look-alike places metres apart,
through walls: fine for memory, fatal for a planner whose path the robot must drive. And a
chain of short links can break where a neuron was evicted or never became regular.
:func:`navigation_graph` keeps the links no longer than ``max_edge`` and adds a link between
every two nodes whose stored locations lie within ``near`` metres (a gap the robot can close
by driving straight), so a planner on it follows places the robot has actually been.

Measured on ``office_loop`` (5-traverse map, location-coherent episodic learning at 0.5 m,
``docs/results_nav.md``): with every link the planned path from the lobby to the south
corridor jumps 10 m through the central block; links <= 1 m alone leave 8 of 11 places
unreachable; links <= 1 m plus nodes within 0.4 m reach all 11 along the corridors.
"""

from __future__ import annotations

import math

import networkx as nx
import numpy as np

__all__ = ["navigation_graph"]


def navigation_graph(graph: nx.Graph, max_edge: float = 1.0, near: float = 0.4) -> nx.Graph:
    """A copy of ``graph`` with links longer than ``max_edge`` removed and links (``kind``
    ``"near"``) added between nodes whose ``pos`` lie within ``near`` metres of each other.

    :param graph: a map graph (nodes with ``pos`` or None; edges with ``weight`` in metres).
    :param max_edge: longest map link kept (m).
    :param near: nodes this close get a link (m; 0: none added).
    :raises ValueError: if a distance is not finite or is negative (``max_edge`` must be > 0).
    """
    for name, v, lo in (("max_edge", max_edge, 0.0), ("near", near, -1.0)):
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or v <= lo:
            raise ValueError(f"{name} must be a finite number {'> 0' if lo == 0 else '>= 0'}, got {v!r}")
    out = graph.copy()
    out.remove_edges_from([(a, b) for a, b, d in graph.edges(data=True)
                           if not (d.get("weight", math.inf) <= max_edge)])
    if near > 0:
        from scipy.spatial import cKDTree

        nodes = [n for n, d in graph.nodes(data=True) if d.get("pos") is not None]
        if len(nodes) > 1:
            pos = np.array([graph.nodes[n]["pos"] for n in nodes], dtype=np.float64)
            for i, j in sorted(cKDTree(pos).query_pairs(float(near))):
                a, b = nodes[i], nodes[j]
                if not out.has_edge(a, b):
                    out.add_edge(a, b, kind="near", weight=float(math.hypot(*(pos[i] - pos[j]))), count=0)
    return out
