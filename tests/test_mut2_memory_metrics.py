"""``memory/metrics.py`` gap of the seed-411 sample, by hand: an estimate's third entry (a
heading) is not checked, only its (x, y)."""

from __future__ import annotations

import math

import pytest

from dmarm_gym.memory.metrics import localization_rate


def test_an_estimate_with_a_non_finite_heading_is_judged_by_its_xy() -> None:
    truths = [(0.0, 0.0), (5.0, 5.0)]
    # (0.3, 0.4) is 0.5 m from (0, 0): within 1 m; the second is 5 m off
    assert localization_rate([(0.3, 0.4, math.nan), (5.0, 0.0, math.inf)], truths, radius=1.0) == 0.5
    with pytest.raises(ValueError, match=r"estimates\[1\] must be None or finite \(x, y\)"):
        localization_rate([(0.3, 0.4, 0.0), (math.nan, 0.0, 0.0)], truths, radius=1.0)
