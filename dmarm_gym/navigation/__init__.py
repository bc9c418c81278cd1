"""Planning on DM-ARM's topological map and driving to named places.

- :func:`plan_path` -- shortest path on a map graph to a node or the nearest of several.
- :class:`TopoPlanner` -- plans to a named place or to the node nearest a position (cached).
- :func:`navigate_to` -- drive the simulated robot with the fuzzy behaviours to a named place.
"""

from dmarm_gym.navigation.navigate import navigate_to
from dmarm_gym.navigation.planner import TopoPlanner, plan_path, shortest_path_tree, waypoint_along

__all__ = ["TopoPlanner", "navigate_to", "plan_path", "shortest_path_tree", "waypoint_along"]
