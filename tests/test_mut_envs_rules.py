"""``envs/rules.py`` values found unpinned by mutation samples (``tools/mutation.py``)."""

from __future__ import annotations

import numpy as np
import pytest

from dmarm_gym.envs.rules import RULES, PlaceRules


def test_strengths_by_hand_and_clipped_to_the_unit_interval() -> None:
    k = PlaceRules(["a", "b", "c"], rate=0.5)
    k.expose("a", 10.0)                    # expected votes max(0.5 * 10, 3) = 5
    k.expose(None, 99.0)                   # no belief: counted nowhere
    k.votes[0, RULES.index("slow")] = 2.0
    k.votes[1, RULES.index("busy")] = 1.0  # no exposure: expected MIN_VOTES = 3
    k.votes[2, RULES.index("slow")] = 7.0
    k.named[2, RULES.index("no-go")] = 1.0
    s = k.strengths()
    np.testing.assert_allclose(s, [[0.4, 0.0, 0.0], [0.0, 0.0, 1.0 / 3.0], [1.0, 1.0, 0.0]])
    assert k.known() == {"c": ("slow", "no-go")}                     # threshold 0.5
    assert k.known(0.4) == {"a": ("slow",), "c": ("slow", "no-go")}  # at the threshold: known
    assert k.known(0.3) == {"a": ("slow",), "b": ("busy",), "c": ("slow", "no-go")}
    # strengths stay in [0, 1] whatever the counts were set to (the attributes are public)
    k.votes[1, RULES.index("busy")] = -2.0
    assert k.strengths()[1, RULES.index("busy")] == 0.0

@pytest.mark.parametrize("rate", [0, -1.0, float("nan"), float("inf"), "0.3"])
def test_rate_must_be_a_finite_positive_number(rate) -> None:
    with pytest.raises(ValueError, match="rate must be a finite number > 0"):
        PlaceRules(["a"], rate=rate)
