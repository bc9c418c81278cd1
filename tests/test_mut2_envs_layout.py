"""``envs/observation.py`` behaviour found unpinned by the fifth mutation pass (``tools/mutation.py``)."""

from __future__ import annotations

import numpy as np
import pytest

from dmarm_gym.envs.observation import ObservationSpec


def test_unflatten_refuses_a_vector_of_any_other_length() -> None:
    spec = ObservationSpec(n_places=4, n_sectors=5)
    for n in (spec.size - 1, spec.size + 1, 0):
        with pytest.raises(ValueError, match=f"flat observation must have length {spec.size}, got {n}"):
            spec.unflatten(np.zeros(n))
    assert set(spec.unflatten(np.zeros(spec.size))) == set(spec.keys)
