"""``envs/office.py`` behaviours found unpinned by the fifth mutation pass (``tools/mutation.py``)."""

from __future__ import annotations

import numpy as np
import pytest

from dmarm_gym.envs.office import DMARMOfficeEnv


def test_python_ints_past_the_last_mode_are_refused() -> None:
    env = DMARMOfficeEnv(config={"learn": False, "label_rate": 0.0, "max_episode_time": 2.0})
    try:
        env.reset(seed=0)
        # three modes, 0..2: every larger int is out of range, whatever its form
        for bad in (4, 10, 2**40, np.int64(7)):
            with pytest.raises(ValueError, match=rf"action must be in \[0, 2\], got {int(bad)}"):
                env.step(bad)
        assert env.world.time == 0.0              # nothing was stepped
    finally:
        env.close()
