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
        self._inv_step = 1.0 / self._step
        self._m = 0
        self._seg_data = np.zeros((0, 3))
        self._seg_tex = np.zeros(0, dtype=np.int64)
        self._seg_ids = np.arange(0)
        self._end_x = self._end_y = np.zeros(0)
        self._one_sided = np.zeros(0, dtype=bool)
        self._grow(8)

    def set_segments(self, seg_a: np.ndarray, seg_b: np.ndarray, seg_tex: np.ndarray,
                     one_sided: np.ndarray | None = None) -> None:
        """Set the static segments (walls, furniture edges) that every later scan sees.

        :param seg_a: (m, 2) segment starts; ``seg_b`` (m, 2) ends; ``seg_tex`` (m,) texture ids.
        :param one_sided: optional (m,) bool, True for edges of counter-clockwise convex
            polygons: a beam from outside enters through a front face first, so back faces
            are skipped (about half the furniture work).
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
        ends = np.concatenate([a, b])                    # (2m, 2): all starts, then all ends
        self._end_x = ends[:, 0].copy()
        self._end_y = ends[:, 1].copy()
        # Per segment: cross(a, e), e_x, e_y (one gather per scan).
        self._seg_data = np.stack([a[:, 0] * e[:, 1] - a[:, 1] * e[:, 0], e[:, 0], e[:, 1]], axis=1)
        self._seg_tex = np.asarray(seg_tex, dtype=np.int64).copy()
        self._seg_ids = np.arange(self._m)
        self._grow(self._m + 8)
        self._one_sided = (np.zeros(self._m, dtype=bool) if one_sided is None
                           else np.asarray(one_sided, dtype=bool).copy())
        if self._one_sided.shape != (self._m,):
            raise ValueError("one_sided must have one flag per segment")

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
        if not (math.isfinite(x) and math.isfinite(y) and math.isfinite(th)):
            raise ValueError(f"laser pose must be finite, got {pose!r}")
        if centres is not None and len(centres):
            p = len(centres)
            if (np.shape(centres) != (p, 2) or np.shape(radii) != (p,)
                    or np.shape(circle_tex) != (p,)):
                raise ValueError("centres must be (p, 2) with radii and circle_tex of shape (p,)")
        n, rmax = self.n_beams, self.max_range
        world_angles = self.angles + th
        dx, dy = np.cos(world_angles), np.sin(world_angles)
        best = np.full(n, np.inf)
        tex = np.full(n, -1, dtype=np.int64)
        self._cast_all(x, y, th, dx, dy, centres, radii, circle_tex, best, tex)
        hit = best <= rmax
        tex[~hit] = -1
        ranges = np.where(hit, best, rmax)
        if rng is not None and self.noise_std > 0.0:
            noisy = ranges + rng.normal(0.0, self.noise_std, n)
            ranges = np.where(hit, np.minimum(np.maximum(noisy, 0.0), rmax), rmax)
        return ranges, tex

    def _runs(self, start: np.ndarray, stop: np.ndarray, ids: np.ndarray,
              skip: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """(beam, object) index pairs of angular intervals in beam-index units.

        ``start`` lies in [0, 2 pi / step) counted from the first beam and ``stop >= start``;
        the part of an interval past a full turn continues at beam 0. ``skip`` (bool per
        interval) drops intervals.
        """
        n = self.n_beams
        lo = np.ceil(start)
        hi = np.minimum(np.floor(stop), n - 1)
        hi2 = np.floor(stop - self._turn)
        if skip is not None:
            hi[skip] = -1.0
            hi2[skip] = -1.0
        if hi2.max() >= 0.0:
            wrap = np.flatnonzero(hi2 >= 0.0)
            lo = np.concatenate([lo, np.zeros(len(wrap))])
            hi = np.concatenate([hi, np.minimum(hi2[wrap], n - 1)])
            ids = np.concatenate([ids, ids[wrap]])
        cnt = hi - lo
        cnt += 1.0
        cnt = np.maximum(cnt, 0.0).astype(np.int64)
        total = int(cnt.sum())
        first = np.cumsum(cnt)
        first -= cnt
        beam = np.repeat(lo.astype(np.int64) - first, cnt)
        beam += np.arange(total)
        return beam, np.repeat(ids, cnt)

    def _cast_all(self, x: float, y: float, th: float, dx: np.ndarray, dy: np.ndarray,
                  centres: np.ndarray | None, radii: np.ndarray | None,
                  circle_tex: np.ndarray | None, best: np.ndarray, tex: np.ndarray) -> None:
        """Fill ``best`` and ``tex`` with the nearest segment or circle hit of every beam.

        Only (beam, object) pairs whose bearings overlap are tested: the angular span of each
        segment seen from the sensor, and the angular width of each circle, give a run of
        beam indices. Back faces of furniture are skipped; circles that contain the sensor
        are ignored; hits beyond max_range are discarded by the caller.
        """
        m = self._m
        two_pi = 2.0 * math.pi
        a0 = th + self._a0                          # bearings are measured from the first beam
        ang = np.arctan2(self._end_y - y, self._end_x - x)
        ang -= a0
        ang_a = ang[:m]
        d = ang[m:] - ang_a
        d += math.pi
        np.remainder(d, two_pi, out=d)
        d -= math.pi                                # signed angular span in (-pi, pi)
        start = ang_a + np.minimum(d, 0.0)
        stop = np.abs(d)
        data = self._seg_data
        skip = self._one_sided & (data[:, 0] - x * data[:, 2] + y * data[:, 1] >= 0.0)
        tab, tex_tab, ids = self._tab, self._tex_tab, self._seg_ids
        q = 0
        if centres is not None and len(centres):
            fx = x - centres[:, 0]
            fy = y - centres[:, 1]
            ff = fx * fx + fy * fy
            rr = radii * radii
            reach = self.max_range + radii
            near = np.flatnonzero((ff > rr) & (ff < reach * reach))
            q = len(near)
            if q:
                fx, fy, ff, rr = fx[near], fy[near], ff[near], rr[near]
                half = np.arcsin(np.sqrt(rr / ff))
                c_start = np.arctan2(-fy, -fx) - a0 - half
                start = np.concatenate([start, c_start])
                stop = np.concatenate([stop, 2.0 * half])
                skip = np.concatenate([skip, np.zeros(q, dtype=bool)])
                if len(tab) < m + q:
                    self._grow(m + q)
                    tab, tex_tab = self._tab, self._tex_tab
                # Circle rows of the pair table: (f_x, f_y, |f|^2 - r^2), f = sensor - centre.
                tab[m: m + q, 0] = fx
                tab[m: m + q, 1] = fy
                tab[m: m + q, 2] = ff - rr
                tex_tab[m: m + q] = circle_tex[near]
                ids = np.arange(m + q)
        if m + q == 0:
            return
        np.remainder(start, two_pi, out=start)
        start *= self._inv_step
        stop *= self._inv_step
        stop += start
        beam, j = self._runs(start, stop, ids, skip)
        if len(beam) == 0:
            return
        row = tab[j]
        c0, c1, c2 = row[:, 0], row[:, 1], row[:, 2]
        dxb, dyb = dx[beam], dy[beam]
        # Segments: t = cross(a - o, e) / cross(d, e), rows (cross(a, e), e_x, e_y).
        with np.errstate(divide="ignore", invalid="ignore"):
            t = (c0 - x * c2 + y * c1) / (dxb * c2 - dyb * c1)
        if q:
            # Circles: t = -b - sqrt(b^2 - c) with b = d . f.
            is_c = j >= m
            b = dxb * c0 + dyb * c1
            disc = b * b - c2
            tc = -b - np.sqrt(np.maximum(disc, 0.0))
            tc[disc < 0.0] = -1.0
            t = np.where(is_c, tc, t)
        t[~(t >= 0.0)] = np.inf
        np.minimum.at(best, beam, t)
        win = t == best[beam]
        tex[beam[win]] = tex_tab[j[win]]

    def _grow(self, rows: int) -> None:
        """Make room for ``rows`` rows (segments first) in the per-pair lookup tables."""
        m = self._m
        tab = np.zeros((max(rows, m + 8), 3))
        tab[:m] = self._seg_data
        tex_tab = np.full(len(tab), -1, dtype=np.int64)
        tex_tab[:m] = self._seg_tex
        self._tab, self._tex_tab = tab, tex_tab
