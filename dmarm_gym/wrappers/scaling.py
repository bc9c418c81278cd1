"""Per-dimension scaling of observation features into the memory's input range.

Dimensions with finite bounds are mapped linearly from ``[low, high]`` to the target range and
clipped. Dimensions with an infinite bound use a running minimum and maximum of the values seen
while learning; until a dimension has seen two different values it maps to the middle of the
target range. The running range only widens, so a value the memory learned early is mapped a
little differently later: this drift is the price of not knowing the bounds, and disappears once
the range has been explored. Pass explicit bounds to avoid it.
"""

from __future__ import annotations

import numpy as np


class InputScaler:
    """Map feature vectors to ``target`` per dimension, from fixed or running bounds.

    :param low: Lower bound per dimension; ``-inf`` (or ``nan``) marks a running bound.
    :param high: Upper bound per dimension; ``+inf`` (or ``nan``) marks a running bound.
    :param target: The ``(lo, hi)`` range the memory expects.
    """

    def __init__(
        self,
        low: np.ndarray,
        high: np.ndarray,
        target: tuple[float, float] = (0.0, 1.0),
    ) -> None:
        low = np.array(low, dtype=np.float64).reshape(-1)
        high = np.array(high, dtype=np.float64).reshape(-1)
        if low.shape != high.shape:
            raise ValueError(
                f"input bounds: low has shape {low.shape} but high has shape {high.shape}"
            )
        if low.size == 0:
            raise ValueError("input bounds: the feature vector has no dimensions")
        low = np.where(np.isnan(low), -np.inf, low)
        high = np.where(np.isnan(high), np.inf, high)
        if np.any(low == np.inf) or np.any(high == -np.inf):
            raise ValueError("input bounds: low must not be +inf and high must not be -inf")
        fixed = np.isfinite(low) & np.isfinite(high)
        if np.any(fixed & (high <= low)):
            bad = np.flatnonzero(fixed & (high <= low)).tolist()
            raise ValueError(f"input bounds: high must exceed low, not at dimensions {bad}")
        t_lo, t_hi = (float(v) for v in target)
        if not (np.isfinite(t_lo) and np.isfinite(t_hi) and t_hi > t_lo):
            raise ValueError(f"target range must be finite with hi > lo, got {target!r}")
        self.target = (t_lo, t_hi)
        self.fixed = fixed
        # Running dimensions start empty: +inf / -inf so the first value sets both ends.
        self.low = np.where(fixed, low, np.inf)
        self.high = np.where(fixed, high, -np.inf)

    @property
    def dim(self) -> int:
        """Number of feature dimensions."""
        return int(self.low.size)

    @property
    def running(self) -> bool:
        """Whether any dimension uses a running range."""
        return not bool(np.all(self.fixed))

    def update(self, x: np.ndarray) -> None:
        """Widen the running range of the non-fixed dimensions to include ``x``.

        :param x: Feature vector of shape ``(dim,)``, finite (not checked again here).
        """
        run = ~self.fixed
        if np.any(run):
            self.low[run] = np.minimum(self.low[run], x[run])
            self.high[run] = np.maximum(self.high[run], x[run])

    def transform(self, x: np.ndarray) -> np.ndarray:
        """Scale ``x`` into the target range (clipped); degenerate ranges give the midpoint.

        :param x: Feature vector of shape ``(dim,)``.
        :return: A new float64 array of shape ``(dim,)``.
        """
        t_lo, t_hi = self.target
        span = self.high - self.low
        ok = np.isfinite(span) & (span > 0)
        unit = np.full(self.dim, 0.5)
        unit[ok] = (x[ok] - self.low[ok]) / span[ok]
        return t_lo + (t_hi - t_lo) * np.clip(unit, 0.0, 1.0)
