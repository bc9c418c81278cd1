"""Observation layout of the office environments: a gymnasium ``Dict`` space and its flat form.

Every entry is a 1-D ``float32`` Box with fixed bounds (see ``docs/env.md``). The flat form
concatenates the entries in the ``Dict`` space's (sorted) key order, so
``flatten(obs) == gymnasium.spaces.flatten(dict_space, obs)``.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
from gymnasium import spaces

__all__ = ["MEMORY_KEYS", "ObservationSpec", "dict_and_flat"]

#: entries derived from the DM-ARM map; ``use_memory_obs=False`` zeroes them (the waypoint then
#: falls back to the route, as when the map cannot plan)
MEMORY_KEYS: tuple[str, ...] = ("activation", "novelty", "place_belief", "place_confidence", "plan_ok")


def dict_and_flat(boxes: dict[str, spaces.Box]) -> tuple[spaces.Dict, tuple[str, ...], dict[str, slice], spaces.Box]:
    """The ``Dict`` space of 1-D ``boxes``, its (sorted) keys, each key's slice of the flat
    vector, and the flat ``Box`` (the entries concatenated in key order)."""
    dict_space = spaces.Dict(boxes)
    keys: tuple[str, ...] = tuple(dict_space.spaces)
    slices: dict[str, slice] = {}
    start = 0
    for k in keys:
        n = boxes[k].shape[0]
        slices[k] = slice(start, start + n)
        start += n
    low = np.concatenate([boxes[k].low for k in keys])
    high = np.concatenate([boxes[k].high for k in keys])
    return dict_space, keys, slices, spaces.Box(low, high, dtype=np.float32)


class ObservationSpec:
    """Shapes, bounds and flattening of the observation.

    :param n_places: number of place labels (length of ``place_belief``).
    :param n_sectors: number of laser sectors (length of ``laser``).
    """

    def __init__(self, n_places: int, n_sectors: int) -> None:
        if n_places < 1 or n_sectors < 1:
            raise ValueError(f"n_places and n_sectors must be >= 1, got {n_places}, {n_sectors}")
        unit = (0.0, 1.0)
        sym = (-1.0, 1.0)
        # name -> (length, low, high)
        layout: dict[str, tuple[int, tuple[float, ...], tuple[float, ...]]] = {
            "activation": (3, (0.0,) * 3, (1.0,) * 3),
            "laser": (n_sectors, (0.0,) * n_sectors, (1.0,) * n_sectors),
            "mode": (3, (0.0,) * 3, (1.0,) * 3),
            "novelty": (3, (0.0,) * 3, (1.0,) * 3),
            "place_belief": (n_places, (0.0,) * n_places, (1.0,) * n_places),
            "place_confidence": (1, unit[:1], unit[1:]),
            "plan_ok": (1, unit[:1], unit[1:]),
            "progress": (1, unit[:1], unit[1:]),
            "speed": (2, sym[:1] * 2, sym[1:] * 2),
            "waypoint": (3, (-1.0, -1.0, 0.0), (1.0, 1.0, 1.0)),
        }
        boxes = {
            k: spaces.Box(np.array(lo, np.float32), np.array(hi, np.float32), dtype=np.float32)
            for k, (_, lo, hi) in layout.items()
        }
        self.dict_space, self.keys, self.slices, self.flat_space = dict_and_flat(boxes)
        self.size = self.flat_space.shape[0]

    def zeros(self) -> dict[str, np.ndarray]:
        """A fresh observation dict with every entry zero."""
        return {k: np.zeros(self.dict_space[k].shape, np.float32) for k in self.keys}

    def clip(self, obs: Mapping[str, np.ndarray]) -> dict[str, np.ndarray]:
        """Copy ``obs`` into float32 arrays clipped to the bounds (NaN raises).

        :raises ValueError: on a missing/unknown key, a wrong length or a NaN value.
        """
        if set(obs) != set(self.keys):
            raise ValueError(f"observation keys {sorted(obs)} != expected {list(self.keys)}")
        out = {}
        for k in self.keys:
            box = self.dict_space[k]
            a = np.asarray(obs[k], dtype=np.float32).reshape(-1)
            if a.shape != box.shape:
                raise ValueError(f"observation entry {k!r} has shape {a.shape}, expected {box.shape}")
            if np.isnan(a).any():
                raise ValueError(f"observation entry {k!r} contains NaN")
            out[k] = np.clip(a, box.low, box.high)
        return out

    def flatten(self, obs: Mapping[str, np.ndarray]) -> np.ndarray:
        """Concatenate the entries in key order into one float32 vector of length ``size``."""
        return np.concatenate([np.asarray(obs[k], np.float32).reshape(-1) for k in self.keys])

    def unflatten(self, flat: np.ndarray) -> dict[str, np.ndarray]:
        """Split a flat vector back into the dict form (copies).

        :raises ValueError: if ``flat`` does not have length ``size``.
        """
        flat = np.asarray(flat, dtype=np.float32).reshape(-1)
        if flat.shape[0] != self.size:
            raise ValueError(f"flat observation must have length {self.size}, got {flat.shape[0]}")
        return {k: flat[s].copy() for k, s in self.slices.items()}
