"""dmarm-gym: the DM-ARM declarative memory model, a simulated office robot and Gymnasium envs.

Subpackages:

- :mod:`dmarm_gym.memory`   -- SOARIN layers and the three-layer DM-ARM memory model.
- :mod:`dmarm_gym.world`    -- pymunk office floors, the robot, the 2-D laser, rendering.
- :mod:`dmarm_gym.control`  -- fuzzy behaviours (obstacle avoidance, wall following, fast speed).
- :mod:`dmarm_gym.envs`     -- Gymnasium environments (registered on import).
- :mod:`dmarm_gym.wrappers` -- DM-ARM as a memory wrapper for other Gymnasium environments.
- :mod:`dmarm_gym.agents`   -- behaviour-switching policies (fuzzy, fixed, random, SB3).
- :mod:`dmarm_gym.training` -- training and evaluation loops.
"""

__version__ = "0.1.0"

# Register the Gymnasium environments (idempotent; Gymnasium 1.x does not load entry points).
from dmarm_gym.envs.registration import register_envs as _register_envs  # noqa: E402

_register_envs()
