"""A Hokuyo-like 2-D laser that casts all beams at once (numpy + one compiled loop; no pymunk
queries)."""

from __future__ import annotations

import math

import numpy as np

from dmarm_gym.world import _laser_kernel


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
        self._no_hit = np.full(self.n_beams, np.inf)
        self._empty = np.zeros(0)
        self._circ = np.empty((5, 8))        # circle rows of the compiled cast (see near_circles)
        self.last_min_range = math.inf       #: shortest range of the last cast
        self._no_tex = np.full(self.n_beams, -1, dtype=np.int64)
        self._m = 0
        self._seg_cx = self._seg_ex = self._seg_ey = np.zeros(0)
        self._seg_tex = np.zeros(0, dtype=np.int64)
        self._run_id_cache: dict[int, np.ndarray] = {}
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
        # Per segment: cross(a, e), e_x, e_y.
        self._seg_cx = a[:, 0] * e[:, 1] - a[:, 1] * e[:, 0]
        self._seg_ex = e[:, 0].copy()
        self._seg_ey = e[:, 1].copy()
        self._seg_tex = np.asarray(seg_tex, dtype=np.int64).copy()
        self._run_id_cache = {}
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
        reference: bool = False,
    ) -> tuple[np.ndarray, np.ndarray]:
        """Cast every beam from ``pose`` against the static segments and optional circles.

        :param pose: sensor pose (x, y, theta) in the world frame.
        :param centres: (p, 2) circle centres (people); ``radii`` (p,), ``circle_tex`` (p,).
        :param rng: noise source; None gives noise-free ranges.
        :param reference: use the pure-numpy pair evaluation instead of the compiled kernel
            (same results bit for bit; kept as the reference the kernel is tested against).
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
        best = self._no_hit.copy()
        tex = self._no_tex.copy()
        if reference:
            self._cast_all(x, y, th, dx, dy, centres, radii, circle_tex, best, tex)
        else:
            self._cast_compiled(x, y, th, dx, dy, centres, radii, circle_tex, best, tex)
        noise = (rng.normal(0.0, self.noise_std, n) if rng is not None and self.noise_std > 0.0
                 else self._empty)
        if reference:
            miss = best > rmax                 # best is inf (no hit) or a finite range >= 0
            tex[miss] = -1
            ranges = np.minimum(best, rmax)
            if len(noise):
                ranges += noise
                np.maximum(ranges, 0.0, out=ranges)
                np.minimum(ranges, rmax, out=ranges)
                ranges[miss] = rmax
            self.last_min_range = float(ranges.min())
        else:
            ranges = np.empty(n)
            self.last_min_range = _laser_kernel.finish_scan(best, tex, rmax, noise, ranges)
        return ranges, tex

    def _expand(self, lo: np.ndarray, hi: np.ndarray, ids: np.ndarray
                ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Beam runs ``ceil-ed lo .. min(hi, n - 1)`` (float arrays, ``hi`` is changed) as
        (beam, object) pairs, and the exclusive running count of pairs per run."""
        np.minimum(hi, self.n_beams - 1, out=hi)
        hi -= lo
        hi += 1.0
        np.maximum(hi, 0.0, out=hi)
        cnt = hi.astype(np.int64)
        first = cnt.cumsum()
        total = int(first[-1]) if len(first) else 0
        first -= cnt
        beam = (lo.astype(np.int64) - first).repeat(cnt)
        beam += np.arange(total)
        return beam, ids.repeat(cnt), first

    def _cast_compiled(self, x: float, y: float, th: float, dx: np.ndarray, dy: np.ndarray,
                       centres: np.ndarray | None, radii: np.ndarray | None,
                       circle_tex: np.ndarray | None, best: np.ndarray, tex: np.ndarray) -> None:
        """:meth:`_cast_all` with the pair loop in one compiled call (see ``_laser_kernel``)."""
        m = self._m
        a0 = th + self._a0                          # bearings are measured from the first beam
        ang = np.arctan2(self._end_y - y, self._end_x - x)
        q = 0
        if centres is not None and len(centres):
            p = len(centres)
            if self._circ.shape[1] < p:
                self._circ = np.empty((5, p))
            circ = self._circ
            q = _laser_kernel.near_circles(x, y, np.ascontiguousarray(centres, dtype=np.float64),
                                           np.ascontiguousarray(radii, dtype=np.float64),
                                           self.max_range, circ)
        if q:
            fx, fy, ff, rr = circ[0, :q], circ[1, :q], circ[2, :q], circ[3, :q]
            near = circ[4, :q].astype(np.int64)
            half = np.arcsin(np.sqrt(rr / ff))
            c_start = np.arctan2(-fy, -fx) - a0 - half
            c_span = 2.0 * half
            cc = ff - rr
            if len(self._tex_tab) < m + q:
                self._grow(m + q)
            obj_tex = self._tex_tab
            obj_tex[m: m + q] = circle_tex[near]
        else:
            fx = fy = cc = c_start = c_span = self._empty
            obj_tex = self._seg_tex
        _laser_kernel.cast_pairs(x, y, a0, ang, self._one_sided, self._seg_cx, self._seg_ex,
                                 self._seg_ey, c_start, c_span, fx, fy, cc, obj_tex, dx, dy,
                                 self._inv_step, self._turn, best, tex)

    def _cast_all(self, x: float, y: float, th: float, dx: np.ndarray, dy: np.ndarray,
                  centres: np.ndarray | None, radii: np.ndarray | None,
                  circle_tex: np.ndarray | None, best: np.ndarray, tex: np.ndarray) -> None:
        """Fill ``best`` and ``tex`` with the nearest segment or circle hit of every beam.

        Only (beam, object) pairs whose bearings overlap are tested: the angular span of each
        segment seen from the sensor, and the angular width of each circle, give a run of
        beam indices. Back faces of furniture are skipped; circles that contain the sensor
        are ignored; hits beyond max_range are discarded by the caller.

        The pair list holds the segment pairs first (runs before the turn, then the parts
        past it), then the circle pairs, so each formula runs on a contiguous slice.
        """
        m = self._m
        two_pi = 2.0 * math.pi
        a0 = th + self._a0                          # bearings are measured from the first beam
        q = 0
        if centres is not None and len(centres):
            fx = x - centres[:, 0]
            fy = y - centres[:, 1]
            ff = fx * fx + fy * fy
            rr = radii * radii
            reach = self.max_range + radii
            near = ((ff > rr) & (ff < reach * reach)).nonzero()[0]
            q = len(near)
        k = m + q
        if k == 0:
            return
        # Interval starts and stops of every object (segments, then circles) in radians.
        start = np.empty(k)
        stop = np.empty(k)
        ang = np.arctan2(self._end_y - y, self._end_x - x)
        ang -= a0
        ang_a = ang[:m]
        d = ang[m:] - ang_a
        d += math.pi
        np.remainder(d, two_pi, out=d)
        d -= math.pi                                # signed angular span in (-pi, pi)
        np.minimum(d, 0.0, out=start[:m])
        start[:m] += ang_a
        np.abs(d, out=stop[:m])
        # Per segment: cross(a - o, e) (the numerator of the hit distance); >= 0 means the
        # sensor is behind a one-sided (furniture) face.
        cx, ex, ey = self._seg_cx, self._seg_ex, self._seg_ey
        num = cx - x * ey + y * ex
        skip = self._one_sided & (num >= 0.0)
        if q:
            fx, fy, ff, rr = fx[near], fy[near], ff[near], rr[near]
            half = np.arcsin(np.sqrt(rr / ff))
            np.arctan2(-fy, -fx, out=start[m:])
            start[m:] -= a0
            start[m:] -= half
            np.multiply(half, 2.0, out=stop[m:])
        np.remainder(start, two_pi, out=start)
        start *= self._inv_step
        stop *= self._inv_step
        stop += start
        stop[:m][skip] = -np.inf                   # no beams for back faces
        # Runs: [segment parts before the turn, segment parts past it, circle parts ...].
        lo = np.zeros(2 * k)
        hi = np.empty(2 * k)
        np.ceil(start[:m], out=lo[:m])
        np.floor(stop[:m], out=hi[:m])
        np.subtract(stop[:m], self._turn, out=hi[m:2 * m])
        np.floor(hi[m:2 * m], out=hi[m:2 * m])
        if q:
            np.ceil(start[m:], out=lo[2 * m:2 * m + q])
            np.floor(stop[m:], out=hi[2 * m:2 * m + q])
            np.subtract(stop[m:], self._turn, out=hi[2 * m + q:])
            np.floor(hi[2 * m + q:], out=hi[2 * m + q:])
        beam, j, first = self._expand(lo, hi, self._run_ids(m, q))
        total = len(beam)
        if total == 0:
            return
        ns = int(first[2 * m]) if q else total      # number of segment pairs
        t = np.empty(total)
        bs, js = beam[:ns], j[:ns]
        # Segments: t = cross(a - o, e) / cross(d, e).
        den = dx.take(bs) * ey.take(js) - dy.take(bs) * ex.take(js)
        with np.errstate(divide="ignore", invalid="ignore"):
            np.divide(num.take(js), den, out=t[:ns])
        if ns < total:
            # Circles: t = -b - sqrt(b^2 - c) with f = sensor - centre, b = d . f, c = |f|^2 - r^2.
            bc, jc = beam[ns:], j[ns:] - m
            b = dx.take(bc) * fx.take(jc) + dy.take(bc) * fy.take(jc)
            disc = b * b - (ff - rr).take(jc)
            tc = t[ns:]
            np.negative(b, out=tc)
            tc -= np.sqrt(np.maximum(disc, 0.0))
            tc[disc < 0.0] = -1.0
        t[~(t >= 0.0)] = np.inf
        np.minimum.at(best, beam, t)
        win = (t == best.take(beam)).nonzero()[0]
        if q:
            if len(self._tex_tab) < k:
                self._grow(k)
            tex_tab = self._tex_tab
            tex_tab[m:k] = circle_tex[near]
        else:
            tex_tab = self._seg_tex
        tex[beam.take(win)] = tex_tab.take(j.take(win))

    def _run_ids(self, m: int, q: int) -> np.ndarray:
        """Object id of each run: ``[0..m-1, 0..m-1, m..m+q-1, m..m+q-1]`` (cached per q)."""
        ids = self._run_id_cache.get(q)
        if ids is None:
            seg = np.arange(m)
            circ = np.arange(m, m + q)
            ids = np.concatenate([seg, seg, circ, circ])
            self._run_id_cache[q] = ids
        return ids

    def _grow(self, rows: int) -> None:
        """Make room for ``rows`` objects (segments first, then circles) in the texture table."""
        m = self._m
        tex_tab = np.full(max(rows, m + 8), -1, dtype=np.int64)
        tex_tab[:m] = self._seg_tex
        self._tex_tab = tex_tab
