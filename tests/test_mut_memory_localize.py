"""``memory/localize.py`` values found unpinned by mutation samples (``tools/mutation.py``),
each worked out by hand."""

from __future__ import annotations

import math

import numpy as np
import pytest

from dmarm_gym.memory.localize import motion_noise


def test_motion_noise_rotation_by_hand() -> None:
    # turns on the spot: true turns 0.5 and 0.5 rad, odometry 0.4 and 0.6 rad
    P = np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 0.5], [0.0, 0.0, 1.0]])
    Q = np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 0.4], [0.0, 0.0, 1.0]])
    fit = motion_noise(P, Q, floor=0.0)
    # rot = sqrt(sum e^2 / sum (|turn| + dist)^2) = sqrt((0.01 + 0.01) / (0.25 + 0.25)) = 0.2
    assert fit["rot_noise"] == pytest.approx(0.2)
    assert fit["turn_per_m"] == pytest.approx(0.2)
    assert fit["trans_noise"] == 0.0                       # no distance travelled
    assert motion_noise(P, Q)["trans_noise"] == 0.01        # the default floor


def test_motion_noise_translation_and_rotation_by_hand() -> None:
    # 1 m forward then a 0.5 rad turn; the odometry says 1.1 m and 0.3 rad
    P = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [1.0, 0.0, 0.5]])
    Q = np.array([[0.0, 0.0, 0.0], [1.1, 0.0, 0.0], [1.1, 0.0, 0.3]])
    fit = motion_noise(P, Q, floor=0.0)
    # trans = sqrt(0.1^2 / (2 * 1^2)); rot = sqrt(0.2^2 / ((0 + 1)^2 + (0.5 + 0)^2))
    assert fit["trans_noise"] == pytest.approx(math.sqrt(0.01 / 2.0))
    assert fit["rot_noise"] == pytest.approx(math.sqrt(0.04 / 1.25))
    big = motion_noise(P, Q, floor=0.5)                     # the floor wins over both
    assert big == {"trans_noise": 0.5, "rot_noise": 0.5, "turn_per_m": 0.5}


@pytest.mark.parametrize("shape", [(3, 4), (3, 2), (1, 3), (3,)])
def test_motion_noise_needs_two_or_more_3_column_rows(shape: tuple[int, ...]) -> None:
    P = np.zeros(shape)
    with pytest.raises(ValueError, match=r"poses and odometry must both be \(n, 3\) with n >= 2"):
        motion_noise(P, P)
    with pytest.raises(ValueError, match=r"must both be \(n, 3\)"):
        motion_noise(np.zeros((3, 3)), np.zeros((4, 3)))


def test_motion_noise_of_a_robot_that_never_moved_is_the_floor() -> None:
    P = np.array([[1.0, 2.0, 0.3]] * 4)          # no distance, no turn: both fits are 0
    assert motion_noise(P, P, floor=0.0) == {"trans_noise": 0.0, "rot_noise": 0.0, "turn_per_m": 0.0}
    assert motion_noise(P, P + [0.0, 0.0, 0.0]) == {"trans_noise": 0.01, "rot_noise": 0.01, "turn_per_m": 0.01}
