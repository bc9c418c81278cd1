"""The paper's experiments in simulation: ``dmarm demo``, ``dmarm map`` and ``dmarm reproduce``.

- :mod:`dmarm_gym.experiments.runner`    -- drive the robot, feed DM-ARM, per-traverse metrics.
- :mod:`dmarm_gym.experiments.plots`     -- semantic map and per-traverse figures (matplotlib).
- :mod:`dmarm_gym.experiments.mapping`   -- ``dmarm map``; :mod:`.demo` -- ``dmarm demo``.
- :mod:`dmarm_gym.experiments.reproduce` -- ``dmarm reproduce``: every experiment, results, plots.
"""
