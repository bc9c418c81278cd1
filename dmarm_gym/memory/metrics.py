"""Map-quality metrics: quantisation error, neuron counts, localization rate, label accuracy."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np


def quantisation_errors(inputs: Any, bmu_weights: Any) -> np.ndarray:
    """Per-sample ``||x_t - w_bmu(t)||`` for ``(n, d)`` inputs and BMU weights."""
    X = np.asarray(inputs, dtype=float)
    W = np.asarray(bmu_weights, dtype=float)
    if X.shape != W.shape or X.ndim != 2:
        raise ValueError(f"inputs and bmu_weights must be equal (n, d) arrays, got {X.shape} and {W.shape}")
    if not (np.all(np.isfinite(X)) and np.all(np.isfinite(W))):
        raise ValueError("inputs and bmu_weights must be finite")
    return np.linalg.norm(X - W, axis=1)


def total_quantisation_error(errors: Any) -> float:
    """Total quantisation error (TQE): the sum of per-step errors."""
    e = _finite_1d(errors, "errors")
    return float(e.sum())


def mean_quantisation_error(errors: Any) -> float:
    """Mean per-step quantisation error (0.0 for no steps)."""
    e = _finite_1d(errors, "errors")
    return float(e.mean()) if e.size else 0.0


def neurons_per_layer(memory: Any) -> dict[str, int]:
    """Neuron counts of a :class:`~dmarm_gym.memory.DMARM` (``memory.n_neurons``)."""
    return dict(memory.n_neurons)


def localization_rate(estimates: Sequence[Any], truths: Any, radius: float) -> float:
    """Share of steps whose estimate lies within ``radius`` metres of the true ``(x, y)``.

    ``None`` estimates (unknown location) count as failures.
    """
    if not (np.isfinite(radius) and radius >= 0):
        raise ValueError(f"radius must be a finite number >= 0, got {radius!r}")
    T = np.asarray(truths, dtype=float)
    if T.ndim != 2 or T.shape[1] < 2:
        raise ValueError(f"truths must have shape (n, 2) or (n, 3), got {T.shape}")
    if len(estimates) != len(T):
        raise ValueError(f"estimates has {len(estimates)} entries for {len(T)} truths")
    if len(T) == 0:
        return 0.0
    E = np.full((len(T), 2), np.nan)
    for i, e in enumerate(estimates):
        if e is not None:
            e = np.asarray(e, dtype=float)
            if e.shape[0] < 2 or not np.all(np.isfinite(e[:2])):
                raise ValueError(f"estimates[{i}] must be None or finite (x, y), got {e!r}")
            E[i] = e[:2]
    ok = np.isfinite(E[:, 0])
    d = np.full(len(T), np.inf)
    d[ok] = np.hypot(*(E[ok] - T[ok, :2]).T)
    return float(np.mean(d <= radius))


def label_accuracy(pred: Sequence[str | None], truth: Sequence[str]) -> float:
    """Share of equal predicted and true labels (``None`` predictions are wrong)."""
    if len(pred) != len(truth):
        raise ValueError(f"pred has {len(pred)} entries for {len(truth)} truths")
    if len(truth) == 0:
        return 0.0
    return float(np.mean([p is not None and p == t for p, t in zip(pred, truth, strict=True)]))


def _finite_1d(a: Any, name: str) -> np.ndarray:
    e = np.asarray(a, dtype=float).ravel()
    if not np.all(np.isfinite(e)):
        raise ValueError(f"{name} must be finite")
    return e
