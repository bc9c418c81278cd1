"""Synthetic, seeded sensor streams imitating a robot traverse (study -> corridor -> rest -> back)."""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np

PLACES = ("study area", "corridor", "rest area")
# route waypoints (metres): study area x in [0, 4], corridor x in [4, 14], rest area x in [14, 18]
_WAYPOINTS = np.array([[1.0, 1.0], [3.0, 2.5], [4.0, 2.0], [14.0, 2.0], [15.5, 3.0], [17.0, 1.5]])


def place_at(x: float, y: float) -> str:
    """Place label of a point of the synthetic floor."""
    return PLACES[0] if x < 4.0 else (PLACES[1] if x < 14.0 else PLACES[2])


def _path(step_m: float) -> np.ndarray:
    pts = [_WAYPOINTS[0]]
    for a, b in zip(_WAYPOINTS[:-1], _WAYPOINTS[1:], strict=True):
        n = max(int(np.ceil(np.linalg.norm(b - a) / step_m)), 1)
        t = np.arange(1, n + 1)[:, None] / n
        pts.extend(a + t * (b - a))
    out = np.array(pts)
    return np.vstack([out, out[-2::-1]])  # there and back


def route_arrays(n_traverses: int = 1, dim: int = 64, seed: int | None = 0, step_m: float = 0.05,
                 noise: float = 0.02) -> tuple[np.ndarray, list[str], np.ndarray, np.ndarray]:
    """The stream of :func:`route_stream` as arrays.

    :return: ``X (n, dim)`` features in ``[0, 1]``, labels, poses ``(n, 3)``, traverse index ``(n,)``.
    """
    if isinstance(n_traverses, bool) or not isinstance(n_traverses, (int, np.integer)) or n_traverses < 1:
        raise ValueError(f"n_traverses must be an integer >= 1, got {n_traverses!r}")
    if isinstance(dim, bool) or not isinstance(dim, (int, np.integer)) or dim < 1:
        raise ValueError(f"dim must be an integer >= 1, got {dim!r}")
    if not (np.isfinite(step_m) and step_m > 0):
        raise ValueError(f"step_m must be > 0, got {step_m!r}")
    if not (np.isfinite(noise) and noise >= 0):
        raise ValueError(f"noise must be >= 0, got {noise!r}")
    rng = np.random.default_rng(seed)
    # fixed "appearance" of the floor, drawn once from the seed
    offsets = rng.uniform(0.25, 0.75, size=(len(PLACES), dim))      # place-dependent structure
    scales = np.array([1.2, 0.25, 0.6])                              # spatial frequency per place
    freqs = rng.normal(size=(len(PLACES), dim, 2))
    phases = rng.uniform(0, 2 * np.pi, size=(len(PLACES), dim))
    amp = np.array([0.2, 0.12, 0.16])
    path = _path(step_m)
    X, labels, poses, trav = [], [], [], []
    for t in range(n_traverses):
        wobble = rng.normal(scale=0.03, size=path.shape).cumsum(axis=0) * 0.1
        p = path + wobble
        heading = np.arctan2(np.gradient(p[:, 1]), np.gradient(p[:, 0]))
        for (px, py), th in zip(p, heading, strict=True):
            lab = place_at(px, py)
            k = PLACES.index(lab)
            f = offsets[k] + amp[k] * np.sin(scales[k] * (freqs[k] @ np.array([px, py])) + phases[k])
            f = f + rng.normal(scale=noise, size=dim)
            X.append(np.clip(f, 0.0, 1.0))
            labels.append(lab)
            poses.append((px, py, th))
            trav.append(t)
    return np.array(X), labels, np.array(poses), np.array(trav)


def route_stream(n_traverses: int = 1, dim: int = 64, seed: int | None = 0, step_m: float = 0.05,
                 noise: float = 0.02) -> Iterator[tuple[np.ndarray, str, np.ndarray]]:
    """Yield ``(feature, place label, pose)`` along study -> corridor -> rest -> back traverses.

    Features vary smoothly with the position (random Fourier structure per place, a
    place-dependent offset) plus Gaussian noise, clipped to ``[0, 1]``. Poses are
    ``(x, y, theta)`` with a small random lateral wobble per traverse.
    """
    X, labels, poses, _ = route_arrays(n_traverses, dim, seed, step_m, noise)
    yield from zip(X, labels, poses, strict=True)
