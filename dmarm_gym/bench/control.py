"""Fuzzy behaviour cost and accuracy (``python -m dmarm_gym.bench control``).

The suite lives with the behaviours in :mod:`dmarm_gym.control.bench`, whose own command line
adds ``--traverse`` (10 office traverses with the paper's region rules).
"""

from dmarm_gym.control.bench import run, table

__all__ = ["run", "table"]
