"""``envs/nav.py`` values found unpinned by mutation samples (``tools/mutation.py``), on the
hand-made map of ``test_nav_scripted.py`` (nodes 0-2 lobby, 3-5 west corridor, 6-8 south
corridor; learned rules: the lobby slow at strength 0.5, the south corridor slow at 1)."""

from __future__ import annotations

import pytest
from test_nav_scripted import NODES, _env


@pytest.mark.parametrize("speed_limit, budget_speed", [(0.5, 0.6), (0.25, 0.1)])
def test_plan_costs_a_slow_place_at_the_budgets_slow_speed(monkeypatch, speed_limit: float,
                                                           budget_speed: float) -> None:
    # docs/nav.md, "The drivable graph": a node costs 1 + s (budget_speed / (0.8 speed_limit) - 1),
    # s the map's slow strength there; never below 1 (a budget slower than the slow speed)
    env = _env(monkeypatch, speed_limit=speed_limit, budget_speed=budget_speed)
    try:
        env.reset(seed=0, options={"goal": "south corridor"})
        extra = max(budget_speed / (0.8 * speed_limit) - 1.0, 0.0)
        strength = {"lobby": 0.5, "west corridor": 0.0, "south corridor": 1.0}
        cost = env.full_planner.node_cost
        for n, (_, label) in NODES.items():
            assert cost.get(n, 1.0) == pytest.approx(1.0 + strength[label] * extra), (n, label)
    finally:
        env.close()

