"""Batched behaviour commands (the vector env's behaviour phase) equal the single ones bit for bit."""

from __future__ import annotations

import math

import numpy as np
import pytest

import dmarm_gym.control.batched as cb
from dmarm_gym.control import Behaviours, Mode


def test_batched_commands_equal_single_commands(monkeypatch: pytest.MonkeyPatch) -> None:
    calls = {"n": 0}
    kernel = cb._sector_commands

    def counted(*args):
        calls["n"] += 1
        return kernel(*args)

    monkeypatch.setattr(cb, "_sector_commands", counted)
    rng = np.random.default_rng(0)
    angles = np.linspace(-2.0, 2.0, 180)
    n = 24
    batched = [Behaviours() for _ in range(n)]
    single = [Behaviours() for _ in range(n)]
    warm = np.full(180, 5.0)
    for b in batched + single:      # a known beam layout (as after the env's first step)
        b.command(Mode.FAST, warm, angles, 0.0, 1.0)
    for _ in range(30):
        ranges = [np.where(rng.random(180) < 0.1, np.inf, rng.uniform(0.05, 6.0, 180)) for _ in range(n)]
        ranges[3][40:60] = 0.7      # a plateau: equal minima in several pieces
        modes = [int(m) for m in rng.integers(0, 3, n)]
        bearings = [float(x) for x in rng.uniform(-7.0, 7.0, n)]   # beyond +-pi too
        dists = [float(x) for x in rng.exponential(3.0, n)]
        dists[5] = 0.0
        got = cb.commands(batched, modes, ranges, [angles] * n, bearings, dists)
        want = [s.command(m, r, angles, g, d) for s, m, r, g, d in zip(single, modes, ranges, bearings, dists,
                                                                        strict=True)]
        assert got == want
        for g, w in zip(got, want, strict=True):   # -0.0 and 0.0 compare equal: the signs too
            assert [math.copysign(1.0, x) for x in g] == [math.copysign(1.0, x) for x in w]
        assert [b.last_side for b in batched] == [s.last_side for s in single]
    assert calls["n"] >= 30          # the compiled path ran (not only the fallback)


def test_batched_commands_raise_the_single_errors() -> None:
    angles = np.linspace(-2.0, 2.0, 180)
    behs = [Behaviours(), Behaviours()]
    for b in behs:
        b.command(Mode.AVOID, np.full(180, 5.0), angles, 0.0, 1.0)
    bad = np.full(180, 5.0)
    bad[7] = np.nan
    with pytest.raises(ValueError, match="NaN"):
        cb.commands(behs, [0, 0], [np.full(180, 5.0), bad], [angles, angles], [0.0, 0.0], [1.0, 1.0])
    with pytest.raises(ValueError, match="goal_distance"):
        cb.commands(behs, [0, 2], [np.full(180, 5.0)] * 2, [angles, angles], [0.0, 0.0], [1.0, -1.0])
    with pytest.raises(ValueError):
        cb.commands(behs, [0, 5], [np.full(180, 5.0)] * 2, [angles, angles], [0.0, 0.0], [1.0, 1.0])
