"""A Hokuyo-like 2-D laser that casts all beams at once with numpy (no pymunk queries)."""

from __future__ import annotations

import math

import numpy as np


class Laser:
    """Planar laser scanner.

    :param fov_deg: field of view in degrees, centred on the robot heading (0 < fov <= 360).
    :param n_beams: number of beams, evenly spaced over the field of view (>= 2).
    :param max_range: maximum range in metres; beams that hit nothing return this value.
    :param noise_std: standard deviation (m) of the Gaussian noise added to hits.
    """

    def __init__(self, fov_deg: float = 240.0, n_beams: int = 180, max_range: float = 5.6,
                 noise_std: float = 0.01) -> None:
        if not 0.0 < fov_deg <= 360.0:
            raise ValueError(f"laser fov_deg must be in (0, 360], got {fov_deg!r}")
        if not isinstance(n_beams, (int, np.integer)) or n_beams < 2:
            raise ValueError(f"laser n_beams must be an integer >= 2, got {n_beams!r}")
        if not 0.0 < max_range < 1e3:
            raise ValueError(f"laser max_range must be in (0, 1000) m, got {max_range!r}")
        if not 0.0 <= noise_std < max_range:
            raise ValueError(f"laser noise_std must be in [0, max_range), got {noise_std!r}")
        half = np.deg2rad(fov_deg) / 2.0
        if fov_deg == 360.0:
            self.angles = np.linspace(-np.pi, np.pi, n_beams, endpoint=False)
        else:
            self.angles = np.linspace(-half, half, n_beams)
        self.n_beams = int(n_beams)
        self.max_range = float(max_range)
        self.noise_std = float(noise_std)
        self._cos = np.cos(self.angles)
        self._sin = np.sin(self.angles)
        self._a0 = float(self.angles[0])
        self._step = float(self.angles[1] - self.angles[0])
        self._turn = 2.0 * math.pi / self._step

    def set_segments(self, seg_a: np.ndarray, seg_b: np.ndarray, seg_tex: np.ndarray) -> None:
        """Set the static segments (walls, furniture edges) that every later scan sees.

        :param seg_a: (m, 2) segment starts; ``seg_b`` (m, 2) ends; ``seg_tex`` (m,) texture ids.
        """
        a = np.asarray(seg_a, dtype=np.float64).reshape(-1, 2)
        b = np.asarray(seg_b, dtype=np.float64).reshape(-1, 2)
        if a.shape != b.shape or len(seg_tex) != len(a):
            raise ValueError("seg_a, seg_b and seg_tex must describe the same number of segments")
        if not (np.isfinite(a).all() and np.isfinite(b).all()):
            raise ValueError("laser segments must be finite")
        e = b - a
        if np.any((e * e).sum(axis=1) == 0.0):
            raise ValueError("laser segments must have non-zero length")
        self._m = len(a)
        self._ends = np.concatenate([a, b])              # (2m, 2) endpoints
        self._ex = e[:, 0].copy()
        self._ey = e[:, 1].copy()
        self._cross_ae = a[:, 0] * e[:, 1] - a[:, 1] * e[:, 0]
        self._seg_tex = np.asarray(seg_tex, dtype=np.int64).copy()
        self._seg_ids = np.arange(self._m)

    def cast(
        self,
        pose: tuple[float, float, float],
        centres: np.ndarray | None = None,
        radii: np.ndarray | None = None,
        circle_tex: np.ndarray | None = None,
        rng: np.random.Generator | None = None,
    ) -> tuple[np.ndarray, np.ndarray]:
        """Cast every beam from ``pose`` against the static segments and optional circles.

        :param pose: sensor pose (x, y, theta) in the world frame.
        :param centres: (p, 2) circle centres (people); ``radii`` (p,), ``circle_tex`` (p,).
        :param rng: noise source; None gives noise-free ranges.
        :return: ranges (n_beams,) in [0, max_range] and texture ids (n_beams,), -1 for no hit.
        """
        x, y, th = float(pose[0]), float(pose[1]), float(pose[2])
        c, s = math.cos(th), math.sin(th)
        dx = c * self._cos - s * self._sin
        dy = s * self._cos + c * self._sin
        rmax = self.max_range
        beams, ts, texs = [], [], []
        if getattr(self, "_m", 0):
            self._segment_pairs(x, y, th, dx, dy, beams, ts, texs)
        if centres is not None and len(centres):
            self._circle_pairs(x, y, th, dx, dy, centres, radii, circle_tex, beams, ts, texs)
        best = np.full(self.n_beams, np.inf)
        tex = np.full(self.n_beams, -1, dtype=np.int64)
        if beams:
            beam = np.concatenate(beams) if len(beams) > 1 else beams[0]
            t = np.concatenate(ts) if len(ts) > 1 else ts[0]
            np.minimum.at(best, beam, t)
            win = (t == best[beam]) & (t <= rmax)
            tex[beam[win]] = (np.concatenate(texs) if len(texs) > 1 else texs[0])[win]
        hit = best <= rmax
        ranges = np.where(hit, best, rmax)
        if rng is not None and self.noise_std > 0.0:
            noisy = ranges + rng.normal(0.0, self.noise_std, self.n_beams)
            ranges = np.where(hit, np.minimum(np.maximum(noisy, 0.0), rmax), rmax)
        return ranges, tex

    def _pairs(self, start: np.ndarray, stop: np.ndarray,
               ids: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(beam, object) index pairs for angular intervals given in beam-index units.

        ``start`` lies in [0, 2 pi / step) counted from the first beam, ``stop >= start``;
        intervals that run past a full turn continue at beam 0.
        """
        n = self.n_beams
        lo = np.ceil(start)
        hi = np.minimum(np.floor(stop), n - 1)
        hi2 = np.minimum(np.floor(stop - self._turn), n - 1)
        if hi2.max() >= 0.0:
            keep = hi2 >= 0.0
            lo = np.concatenate([lo, np.zeros(int(keep.sum()))])
            hi = np.concatenate([hi, hi2[keep]])
            ids = np.concatenate([ids, ids[keep]])
        cnt = np.maximum(hi - lo + 1.0, 0.0).astype(np.int64)
        total = int(cnt.sum())
        beam = np.repeat(lo.astype(np.int64) - (np.cumsum(cnt) - cnt), cnt) + np.arange(total)
        return beam, np.repeat(ids, cnt)

    def _segment_pairs(self, x: float, y: float, th: float, dx: np.ndarray, dy: np.ndarray,
                       beams: list, ts: list, texs: list) -> None:
        """Append (beam, range, texture) candidates for beams that cross each segment's span."""
        m = self._m
        two_pi = 2.0 * math.pi
        ends = self._ends
        # Endpoint bearings measured from the first beam.
        ang = np.arctan2(ends[:, 1] - y, ends[:, 0] - x) - (th + self._a0)
        ang_a, ang_b = ang[:m], ang[m:]
        d = np.mod(ang_b - ang_a + math.pi, two_pi) - math.pi   # signed angular span
        start = np.mod(ang_a + np.minimum(d, 0.0), two_pi) / self._step
        beam, sj = self._pairs(start, start + np.abs(d) / self._step, self._seg_ids)
        if len(beam) == 0:
            return
        ex, ey = self._ex[sj], self._ey[sj]
        # t = cross(a - o, e) / cross(d, e)
        num = self._cross_ae[sj] - (x * ey - y * ex)
        den = dx[beam] * ey - dy[beam] * ex
        t = np.divide(num, den, out=np.full(len(beam), np.inf), where=den != 0.0)
        t[t < 0.0] = np.inf
        beams.append(beam)
        ts.append(t)
        texs.append(self._seg_tex[sj])

    def _circle_pairs(self, x: float, y: float, th: float, dx: np.ndarray, dy: np.ndarray,
                      centres: np.ndarray, radii: np.ndarray, circle_tex: np.ndarray,
                      beams: list, ts: list, texs: list) -> None:
        """Append candidates for beams within each circle's angular width (sensor outside)."""
        fx = x - centres[:, 0]
        fy = y - centres[:, 1]
        ff = fx * fx + fy * fy
        rr = radii * radii
        near = np.flatnonzero((ff > rr) & (ff < (self.max_range + radii) ** 2))
        if len(near) == 0:
            return
        fx, fy, ff, rr = fx[near], fy[near], ff[near], rr[near]
        half = np.arcsin(np.sqrt(rr / ff))
        bearing = np.arctan2(-fy, -fx) - (th + self._a0)
        start = np.mod(bearing - half, 2.0 * math.pi) / self._step
        beam, k = self._pairs(start, start + 2.0 * half / self._step, np.arange(len(near)))
        if len(beam) == 0:
            return
        b = dx[beam] * fx[k] + dy[beam] * fy[k]
        disc = b * b - (ff[k] - rr[k])
        t = -b - np.sqrt(np.maximum(disc, 0.0))
        t[(disc < 0.0) | (t < 0.0)] = np.inf
        beams.append(beam)
        ts.append(t)
        texs.append(circle_tex[near[k]])
