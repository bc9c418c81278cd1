"""Scan features: raw laser ranges -> memory input in [0, 1], for any laser.

One code path for the simulator and for real logs: :class:`World` computes its range part
with :func:`bin_starts` and the same compiled min-pooling kernel :class:`ScanFeatures` uses,
so ``ScanFeatures(n_beams, max_range)(world.scan())`` equals the first ``range_bins`` entries
of ``world.features()``.

Descriptors (``kind``; combine several with ``+``, e.g. ``"bins+hist"``):

* ``"bins"``: min-pooled bins: the shortest range of each of ``bins`` equal groups of
  consecutive beams, divided by ``clip``. Heading-dependent (a turn shifts the bins).
* ``"hist"``: range histogram: share of beams whose clipped range falls into each of
  ``hist_bins`` equal intervals of ``[0, clip]``. Invariant to heading up to the field of view.
* ``"fft"``: magnitudes of the first ``fft_terms`` DFT coefficients (DC excluded) of the
  clipped, normalised range profile, divided by the number of beams: invariant to a circular
  shift of the profile (a rotation, for a 360-degree laser; approximately otherwise).

Invalid readings (the "invalid-reading convention"): NaN, +-inf, readings at or beyond
``max_range`` and readings below ``min_range`` (``min_range=0`` keeps 0 m readings valid;
lasers that write 0 for no return need ``min_range > 0``) are read as "no return" and take
the value ``clip``. Parts are weighted by ``weights`` (default 1 each) and clipped to [0, 1].
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from dmarm_gym.world import _laser_kernel

KINDS = ("bins", "hist", "fft")


def bin_starts(n_beams: int, bins: int) -> np.ndarray:
    """First beam of each of ``bins`` near-equal groups of consecutive beams."""
    if bins < 1 or bins > n_beams:
        raise ValueError(f"bins must be in [1, n_beams={n_beams}], got {bins}")
    return np.linspace(0, n_beams, bins + 1).round().astype(np.int64)[:-1]


class ScanFeatures:
    """Turn ``(n_beams,)`` range arrays into feature vectors.

    :param n_beams: beams per scan.
    :param max_range: the laser's maximum range (m): readings at or beyond it are no return.
    :param kind: ``"bins"``, ``"hist"``, ``"fft"`` or a ``+``-joined combination.
    :param bins: min-pooled bins (``"bins"``).
    :param clip: range (m) that maps to 1; ``None``: ``max_range``.
    :param min_range: readings below it are invalid (no return).
    :param hist_bins: histogram intervals (``"hist"``); ``fft_terms``: DFT magnitudes
        (default ``min(16, n_beams // 2)``).
    :param weights: factor per part, in the order of ``kind``.
    """

    def __init__(self, n_beams: int, max_range: float, kind: str = "bins", bins: int = 48,
                 clip: float | None = None, min_range: float = 0.0, hist_bins: int = 16,
                 fft_terms: int | None = None, weights: Sequence[float] | None = None) -> None:
        if isinstance(n_beams, bool) or not isinstance(n_beams, (int, np.integer)) or n_beams < 1:
            raise ValueError(f"n_beams must be a positive integer, got {n_beams!r}")
        if not (np.isfinite(max_range) and max_range > 0):
            raise ValueError(f"max_range must be a positive number, got {max_range!r}")
        clip = float(max_range) if clip is None else float(clip)
        if not (np.isfinite(clip) and clip > 0):
            raise ValueError(f"clip must be a positive number, got {clip!r}")
        if not (np.isfinite(min_range) and 0 <= min_range < max_range):
            raise ValueError(f"min_range must be in [0, max_range), got {min_range!r}")
        parts = tuple(kind.split("+")) if isinstance(kind, str) else ()
        if not parts or any(p not in KINDS for p in parts) or len(set(parts)) != len(parts):
            raise ValueError(f"kind must be one or more of {KINDS} joined by '+', got {kind!r}")
        if fft_terms is None:
            fft_terms = max(min(16, n_beams // 2), 1)
        if "bins" not in parts and isinstance(bins, (int, np.integer)) and not isinstance(bins, bool):
            bins = max(1, min(int(bins), int(n_beams)))   # unused: any laser, however few beams
        for nm, v, hi in (("bins", bins, n_beams), ("hist_bins", hist_bins, 10_000),
                          ("fft_terms", fft_terms, n_beams // 2)):
            if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or not 1 <= v <= max(hi, 1):
                raise ValueError(f"{nm} must be an integer in [1, {max(hi, 1)}], got {v!r}")
        w = [1.0] * len(parts) if weights is None else [float(x) for x in weights]
        if len(w) != len(parts) or not all(np.isfinite(x) and x > 0 for x in w):
            raise ValueError(f"weights must be {len(parts)} positive numbers, got {weights!r}")
        self.n_beams, self.max_range, self.clip = int(n_beams), float(max_range), clip
        self.min_range = float(min_range)
        self.kind, self.parts, self.weights = kind, parts, w
        self.bins, self.hist_bins, self.fft_terms = int(bins), int(hist_bins), int(fft_terms)
        self._starts = bin_starts(self.n_beams, self.bins)
        self._tex = np.full(self.n_beams, -1, dtype=np.int64)
        sizes = {"bins": self.bins, "hist": self.hist_bins, "fft": self.fft_terms}
        self.dim = int(sum(sizes[p] for p in parts))

    def to_dict(self) -> dict:
        """Constructor arguments (JSON-friendly), for saving beside a map."""
        return {"n_beams": self.n_beams, "max_range": self.max_range, "kind": self.kind,
                "bins": self.bins, "clip": self.clip, "min_range": self.min_range,
                "hist_bins": self.hist_bins, "fft_terms": self.fft_terms, "weights": self.weights}

    def clean(self, ranges: np.ndarray) -> np.ndarray:
        """Ranges with invalid readings set to ``clip`` and everything capped at ``clip``."""
        r = np.asarray(ranges, dtype=float)
        if r.shape[-1] != self.n_beams:
            raise ValueError(f"ranges must have {self.n_beams} beams, got shape {r.shape}")
        bad = ~np.isfinite(r) | (r >= self.max_range) | (r < self.min_range)
        return np.where(bad, self.clip, np.minimum(r, self.clip))

    def __call__(self, ranges: np.ndarray) -> np.ndarray:
        """Features ``(dim,)`` of one scan."""
        r = np.asarray(ranges, dtype=float)
        if r.ndim != 1:
            raise ValueError(f"ranges must be 1-D (one scan), got shape {r.shape}; use batch()")
        return self.batch(r[None, :])[0]

    def batch(self, R: np.ndarray) -> np.ndarray:
        """Features ``(n, dim)`` of ``(n, n_beams)`` scans."""
        R = np.asarray(R, dtype=float)
        if R.ndim != 2:
            raise ValueError(f"ranges must be (n, {self.n_beams}), got shape {R.shape}")
        C = self.clean(R)
        out = []
        for part, w in zip(self.parts, self.weights, strict=True):
            if part == "bins":
                f = np.empty((C.shape[0], self.bins))
                for i in range(C.shape[0]):  # the kernel World.features uses
                    _laser_kernel.scan_features(np.ascontiguousarray(C[i]), self._tex, self._starts,
                                                self.clip, 0, f[i])
            elif part == "hist":
                idx = np.minimum((C / self.clip * self.hist_bins).astype(np.int64), self.hist_bins - 1)
                f = np.zeros((C.shape[0], self.hist_bins))
                np.add.at(f, (np.repeat(np.arange(C.shape[0]), self.n_beams), idx.ravel()), 1.0)
                f /= self.n_beams
            else:
                F = np.abs(np.fft.rfft(C / self.clip, axis=1))[:, 1:1 + self.fft_terms]
                f = F / self.n_beams * 4.0  # profile amplitudes of ~0.5 map to ~1
            out.append(w * f)
        return np.clip(np.concatenate(out, axis=1), 0.0, 1.0)
