"""The simulated office: pymunk physics, a differential-drive robot, people and a 2-D laser."""

from __future__ import annotations

import copy
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pymunk

from dmarm_gym.world import _laser_kernel
from dmarm_gym.world.floor import Floor
from dmarm_gym.world.geometry import point_segment_distance, polygon_edges, wrap_angle
from dmarm_gym.world.laser import Laser
from dmarm_gym.world.people import People
from dmarm_gym.world.scan_features import bin_starts

ROBOT, WALL, FURNITURE, PERSON = 1, 2, 3, 4
"""pymunk collision types."""

ROBOT_CATEGORY = 0b1
"""pymunk shape-filter category bit of the robot (the laser ignores it)."""

LASER_FILTER = pymunk.ShapeFilter(mask=pymunk.ShapeFilter.ALL_MASKS() ^ ROBOT_CATEGORY)
"""Shape filter that sees everything except the robot (for pymunk queries)."""

_DEFAULT_CONFIG: dict[str, Any] = {
    "dt": 0.1,
    "substeps": 4,
    "laser": {"fov_deg": 240.0, "n_beams": 180, "max_range": 5.6, "noise_std": 0.01},
    "robot": {"radius": 0.17, "mass": 3.6, "v_min": 0.05, "v_max": 0.5, "v_reverse": 0.1,
              "omega_max": 1.5, "friction": 0.3, "max_force": 200.0},
    "odometry": {"trans_noise": 0.05, "rot_noise": 0.05, "rot_per_m": 0.02},
    "people": {"enabled": True, "count": None, "mass": 70.0, "max_force": 600.0,
               "yield_gap": 0.5, "attentive": 1.0},
    "features": {"range_bins": 48, "appearance": True, "appearance_bins": 16, "people_filter": False},
    "furniture_jitter": True,
    "render": {"pixels_per_metre": 24, "margin": 0.5, "beams": True},
}


@dataclass
class StepInfo:
    """What happened during one :meth:`World.step`.

    ``collisions`` counts contacts that began this step, by kind ("wall", "furniture",
    "person"); ``time`` is the world time after the step (s); ``region`` the place name at the
    true pose; ``min_range`` the shortest laser range of the new scan (m).
    """

    collisions: dict[str, int] = field(default_factory=dict)
    time: float = 0.0
    region: str | None = None
    min_range: float = math.inf


def _merge(base: dict, override: dict, where: str) -> dict:
    out = copy.deepcopy(base)
    for k, v in override.items():
        if k not in base:
            raise ValueError(f"unknown config key {where}{k!r} (allowed: {sorted(base)})")
        if isinstance(base[k], dict) and k != "count":
            if not isinstance(v, dict):
                raise TypeError(f"config key {where}{k!r} must be a dict, got {type(v).__name__}")
            out[k] = _merge(base[k], v, f"{where}{k}.")
        else:
            out[k] = v
    return out


def _number(cfg: dict, path: str, lo: float, hi: float, integer: bool = False) -> None:
    node = cfg
    keys = path.split(".")
    for k in keys[:-1]:
        node = node[k]
    val = node[keys[-1]]
    if isinstance(val, bool) or not isinstance(val, (int, float, np.integer, np.floating)):
        raise TypeError(f"config {path} must be a number, got {type(val).__name__}")
    if integer and int(val) != val:
        raise ValueError(f"config {path} must be an integer, got {val!r}")
    if not (math.isfinite(val) and lo <= val <= hi):
        raise ValueError(f"config {path} must be in [{lo}, {hi}], got {val!r}")



def _detach_space(space: pymunk.Space) -> None:
    """Let a replaced space be freed as soon as nothing else refers to it.

    pymunk's collision handlers refer back to their space and are kept alive by their own cffi
    handle, a reference cycle that only a full ``gc`` collection breaks, and Python runs those
    rarely once the heap is large: every reset left the previous space's chipmunk buffers
    (~0.4 MB after a traverse) allocated until then, which was the frozen-map RSS creep of
    issue 11. Cutting the handlers' back-references lets reference counting free the space (the
    small bodies and shapes still wait for the collector). The old space must not be stepped
    afterwards (its contact callbacks are gone); the world never does.
    """
    handlers = getattr(space, "_handlers", None)
    if isinstance(handlers, dict):
        for h in handlers.values():
            if hasattr(h, "_space"):
                h._space = None
        handlers.clear()

class World:
    """The office floor with a Roomba-sized robot, moving people and a 2-D laser.

    :param floor: bundled floor name, path to a floor JSON file, or a :class:`Floor`.
    :param config: dict merged over :meth:`default_config`; unknown keys raise ValueError.
    :param seed: seed of all randomness (people, furniture offsets, laser and odometry noise).
    """

    def __init__(self, floor: str | Floor = "office", config: dict | None = None,
                 seed: int | None = 0) -> None:
        self.floor = floor if isinstance(floor, Floor) else Floor.load(floor)
        if config is not None and not isinstance(config, dict):
            raise TypeError(f"config must be a dict or None, got {type(config).__name__}")
        self.config = self._validate(_merge(_DEFAULT_CONFIG, config or {}, ""))
        lc = self.config["laser"]
        self.laser = Laser(lc["fov_deg"], int(lc["n_beams"]), lc["max_range"], lc["noise_std"])
        fc = self.config["features"]
        self._bins = int(fc["range_bins"])
        self._app_bins = int(fc["appearance_bins"]) if fc["appearance"] else 0
        self._bin_starts = bin_starts(self.laser.n_beams, self._bins)  # shared with real logs
        self._renderer = None
        self._seed_seq: np.random.SeedSequence | None = None
        self.reset(seed=seed)

    # ------------------------------------------------------------------ config
    @staticmethod
    def default_config() -> dict[str, Any]:
        """A fresh copy of the default configuration (see ``docs/world.md``)."""
        return copy.deepcopy(_DEFAULT_CONFIG)

    def _validate(self, cfg: dict) -> dict:
        _number(cfg, "dt", 1e-3, 1.0)
        _number(cfg, "substeps", 1, 100, integer=True)
        _number(cfg, "laser.fov_deg", 1.0, 360.0)
        _number(cfg, "laser.n_beams", 2, 10_000, integer=True)
        _number(cfg, "laser.max_range", 0.1, 100.0)
        _number(cfg, "laser.noise_std", 0.0, 1.0)
        _number(cfg, "robot.radius", 0.05, 1.0)
        _number(cfg, "robot.mass", 0.1, 1000.0)
        _number(cfg, "robot.v_min", 0.0, 5.0)
        _number(cfg, "robot.v_max", 0.0, 5.0)
        _number(cfg, "robot.v_reverse", 0.0, 5.0)
        _number(cfg, "robot.omega_max", 0.0, 20.0)
        _number(cfg, "robot.friction", 0.0, 10.0)
        if cfg["robot"]["v_min"] > cfg["robot"]["v_max"]:
            raise ValueError("config robot.v_min must be <= robot.v_max")
        for k in ("trans_noise", "rot_noise", "rot_per_m"):
            _number(cfg, f"odometry.{k}", 0.0, 10.0)
        _number(cfg, "people.mass", 1.0, 1000.0)
        _number(cfg, "people.max_force", 0.0, 1e5)
        _number(cfg, "people.yield_gap", 0.0, 5.0)
        _number(cfg, "people.attentive", 0.0, 1.0)
        _number(cfg, "robot.max_force", 0.0, 1e5)
        if not isinstance(cfg["people"]["enabled"], bool):
            raise TypeError("config people.enabled must be a bool")
        counts = cfg["people"]["count"]
        if counts is not None:
            if not isinstance(counts, dict):
                raise TypeError("config people.count must be None or a dict {group name: int}")
            names = [g.name for g in self.floor.people]
            for k, v in counts.items():
                if k not in names:
                    raise ValueError(f"config people.count: unknown people group {k!r} "
                                     f"(floor {self.floor.name!r} has {names})")
                if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < 0:
                    raise ValueError(f"config people.count[{k!r}] must be an integer >= 0")
        _number(cfg, "features.range_bins", 1, cfg["laser"]["n_beams"], integer=True)
        _number(cfg, "features.appearance_bins", 1, 1024, integer=True)
        if not isinstance(cfg["features"]["appearance"], bool):
            raise TypeError("config features.appearance must be a bool")
        if not isinstance(cfg["features"]["people_filter"], bool):
            raise TypeError("config features.people_filter must be a bool")
        if cfg["features"]["appearance"]:
            used = [t for _, t in self.floor.walls] + [f.texture for f in self.floor.furniture] + [
                g.texture for g in self.floor.people]
            if max(used) >= cfg["features"]["appearance_bins"]:
                raise ValueError(f"config features.appearance_bins={cfg['features']['appearance_bins']}"
                                 f" is too small for texture id {max(used)} of floor "
                                 f"{self.floor.name!r}")
        if not isinstance(cfg["furniture_jitter"], bool):
            raise TypeError("config furniture_jitter must be a bool")
        _number(cfg, "render.pixels_per_metre", 2, 200)
        _number(cfg, "render.margin", 0.0, 10.0)
        return cfg

    # ------------------------------------------------------------------ reset
    def reset(self, seed: int | None = None, start: Sequence[float] | None = None) -> None:
        """Put the robot on the dock (or at ``start``), re-draw furniture offsets and re-spawn people.

        :param seed: re-seed all generators; None continues the current random streams.
        :param start: ``(x, y, theta)`` to start from instead of the dock (people spawn away
            from it as they do from the dock); it must lie inside the floor's outline.
        :raises ValueError: if ``start`` is not three finite numbers or lies outside every region.
        """
        if start is not None:
            start = self._check_start(start)
        if seed is not None or self._seed_seq is None:
            if seed is not None and (isinstance(seed, bool) or not isinstance(seed, (int, np.integer))):
                raise TypeError(f"seed must be an int or None, got {type(seed).__name__}")
            if seed is not None and seed < 0:
                raise ValueError(f"seed must be >= 0, got {seed}")
            self._seed_seq = np.random.SeedSequence(seed)
            layout, people, laser, odo = (np.random.default_rng(s) for s in self._seed_seq.spawn(4))
            self._rng_layout, self._rng_people = layout, people
            self._rng_laser, self._rng_odo = laser, odo
        cfg = self.config
        rc = cfg["robot"]
        self._offsets = self._furniture_offsets()
        a, b, tex, kind = self.floor.static_segments(self._offsets)
        self._seg_a, self._seg_b = a, b
        self._seg_e = b - a
        self._seg_tex = tex
        self._seg_kind = kind
        self.laser.set_segments(a, b, tex, one_sided=kind == 1)

        if getattr(self, "space", None) is not None:
            _detach_space(self.space)
        space = pymunk.Space()
        space.gravity = (0.0, 0.0)
        space.collision_slop = 0.002  # metres; the pymunk default (0.1) is for pixel units
        static = space.static_body
        shapes = []
        for pts, _ in self.floor.walls:
            for p, q in zip(pts[:-1], pts[1:], strict=True):
                s = pymunk.Segment(static, tuple(p), tuple(q), 0.0)
                s.collision_type = WALL
                shapes.append(s)
        for i, f in enumerate(self.floor.furniture):
            s = pymunk.Poly(static, [tuple(v) for v in f.polygon + self._offsets[i]])
            s.collision_type = FURNITURE
            shapes.append(s)
        for s in shapes:
            s.friction = 0.5
            s.elasticity = 0.0
        space.add(*shapes)

        body = pymunk.Body(rc["mass"], math.inf)
        x, y, th = self.floor.dock if start is None else start
        body.position = (x, y)
        body.angle = th
        shape = pymunk.Circle(body, rc["radius"])
        shape.collision_type = ROBOT
        shape.friction = rc["friction"]
        shape.elasticity = 0.0
        shape.filter = pymunk.ShapeFilter(categories=ROBOT_CATEGORY)
        space.add(body, shape)
        # The motors: a velocity-only joint to a kinematic body that carries the command, so
        # the contact solver can stop the robot (no penetration) and the force stays bounded.
        self._robot_ctrl = self._motor(space, body, rc["max_force"])
        self._body = body
        self._robot_shape = shape

        counts = cfg["people"]["count"]
        if not cfg["people"]["enabled"]:
            counts = {g.name: 0 for g in self.floor.people}
        self.people = People(self.floor, self._rng_people, counts, avoid=(x, y), avoid_radius=1.0,
                             attentive=cfg["people"]["attentive"])
        self._person_bodies: list[pymunk.Body] = []
        self._person_ctrls: list[pymunk.Body] = []
        for i in range(self.people.n):
            pb = pymunk.Body(cfg["people"]["mass"], math.inf)
            pb.position = tuple(self.people.start_positions[i])
            ps = pymunk.Circle(pb, float(self.people.radius[i]))
            ps.collision_type = PERSON
            ps.friction = 0.3
            ps.elasticity = 0.0
            space.add(pb, ps)
            self._person_bodies.append(pb)
            self._person_ctrls.append(self._motor(space, pb, cfg["people"]["max_force"]))
        self._people_pos = self.people.start_positions.copy()

        self._contacts = {"wall": 0, "furniture": 0, "person": 0}
        for ctype, name in ((WALL, "wall"), (FURNITURE, "furniture"), (PERSON, "person")):
            space.on_collision(ROBOT, ctype, begin=self._count, data=name)
        self.space = space

        self.time = 0.0
        self._pose = (float(x), float(y), float(wrap_angle(th)))
        self._odom = self._pose
        self._velocity = (0.0, 0.0)
        self._scan()

    def _check_start(self, start: Sequence[float]) -> tuple[float, float, float]:
        try:
            vals = tuple(float(v) for v in start)
        except (TypeError, ValueError):
            raise ValueError(f"start must be (x, y, theta), got {start!r}") from None
        if len(vals) != 3 or not all(math.isfinite(v) for v in vals):
            raise ValueError(f"start must be three finite numbers (x, y, theta), got {start!r}")
        if self.floor.region_at(vals[0], vals[1]) is None:
            raise ValueError(f"start {vals[:2]} lies outside every region of floor {self.floor.name!r}")
        return vals

    @staticmethod
    def _motor(space: pymunk.Space, body: pymunk.Body, max_force: float) -> pymunk.Body:
        ctrl = pymunk.Body(body_type=pymunk.Body.KINEMATIC)
        ctrl.position = body.position
        joint = pymunk.PivotJoint(ctrl, body, (0.0, 0.0), (0.0, 0.0))
        joint.max_bias = 0.0
        joint.max_force = max_force
        space.add(ctrl, joint)
        return ctrl

    def _count(self, arbiter: pymunk.Arbiter, space: pymunk.Space, kind: str) -> None:
        self._contacts[kind] += 1

    def _furniture_offsets(self) -> np.ndarray:
        """Seeded small offsets of furniture with ``jitter``; zero if they would block the route."""
        fl = self.floor
        off = np.zeros((len(fl.furniture), 2))
        if not self.config["furniture_jitter"]:
            return off
        keep_clear = [(np.asarray(fl.route), self.config["robot"]["radius"]),
                      (np.array([fl.dock[:2]]), self.config["robot"]["radius"])]
        keep_clear += [(g.goals, g.radius) for g in fl.people]
        for i, f in enumerate(fl.furniture):
            if f.jitter <= 0.0:
                continue
            cand = self._rng_layout.uniform(-f.jitter, f.jitter, 2)
            a, b = polygon_edges(f.polygon + cand)
            ok = all(point_segment_distance(pts, a, b).min() >= r for pts, r in keep_clear)
            if ok:
                off[i] = cand
        return off

    # ------------------------------------------------------------------ stepping
    def clip_command(self, v: float, omega: float) -> tuple[float, float]:
        """The command the robot executes for a requested (v, omega).

        v > 0 is clipped to [v_min, v_max], v == 0 stops, v < 0 reverses slowly, clipped to
        [-v_reverse, -v_min] (or 0 if v_reverse is 0); omega is clipped to +-omega_max.
        """
        if type(v) is not float or type(omega) is not float or not (
                math.isfinite(v) and math.isfinite(omega)):
            self._check_command(v, omega)   # raises TypeError / ValueError as documented
        rc = self.config["robot"]
        if v > 0.0:
            v = min(max(v, rc["v_min"]), rc["v_max"])
        elif v < 0.0:
            v = 0.0 if rc["v_reverse"] <= 0.0 else -min(max(-v, rc["v_min"]), rc["v_reverse"])
        omega = min(max(omega, -rc["omega_max"]), rc["omega_max"])
        return float(v), float(omega)

    @staticmethod
    def _check_command(v: float, omega: float) -> None:
        for name, val in (("v", v), ("omega", omega)):
            if isinstance(val, bool) or not isinstance(val, (int, float, np.integer, np.floating)):
                raise TypeError(f"{name} must be a real number, got {type(val).__name__}")
            if not math.isfinite(val):
                raise ValueError(f"{name} must be finite, got {val!r}")

    def step(self, v: float, omega: float) -> StepInfo:
        """Drive with (v, omega) for one control period (``dt`` = 0.1 s) and take a scan.

        :param v: forward speed command (m/s), see :meth:`clip_command`.
        :param omega: turn rate command (rad/s, counter-clockwise positive).
        :return: :class:`StepInfo` with the new contacts by kind.
        """
        self._advance(v, omega)
        self._scan()
        return self._step_info()

    def _step_info(self) -> StepInfo:
        return StepInfo(dict(self._contacts), self.time, self.region, self.laser.last_min_range)

    def _advance(self, v: float, omega: float) -> None:
        """:meth:`step` up to the scan: people, motors, physics, pose, velocity and odometry
        (``dmarm_gym.world.batched`` casts the scans of many worlds at once after it)."""
        v, omega = self.clip_command(v, omega)
        cfg = self.config
        dt = cfg["dt"]
        n_sub = int(cfg["substeps"])
        h = dt / n_sub
        for k in self._contacts:
            self._contacts[k] = 0
        if self.people.n:
            pc = cfg["people"]
            vel = self.people.velocities(self._people_pos, dt, self._pose[:2],
                                         cfg["robot"]["radius"], pc["yield_gap"])
            for ctrl, (a, b) in zip(self._person_ctrls, vel.tolist(), strict=True):
                ctrl.velocity = (a, b)
        self._robot_ctrl.velocity = self._chord_velocity(v, omega, dt)
        self._body.angular_velocity = omega
        step = self.space.step
        for _ in range(n_sub):
            step(h)
        if self.people.n:
            self._people_pos = np.array([tuple(pb.position) for pb in self._person_bodies])
        px, py = self._body.position
        self._finish_step(px, py, self._body.angle, dt)

    def _chord_velocity(self, v: float, omega: float, dt: float) -> tuple[float, float]:
        """The motor's velocity for a step of (v, omega): the chord of the unicycle arc at the
        mid-step heading, so a free robot ends the step exactly where (v, omega) take it."""
        th = self._pose[2] + 0.5 * omega * dt
        half = 0.5 * omega * dt
        chord = v * (math.sin(half) / half if half != 0.0 else 1.0)
        return (chord * math.cos(th), chord * math.sin(th))

    def _finish_step(self, px: float, py: float, angle: float, dt: float) -> None:
        """After the physics of a step: the clock, the pose from the robot body's position and
        angle, the velocity over the step and the odometry."""
        self.time += dt
        x0, y0, th0 = self._pose
        th1 = wrap_angle(angle)
        self._pose = (float(px), float(py), th1)
        dth = wrap_angle(th1 - th0)
        mid = th0 + 0.5 * dth
        ds = (px - x0) * math.cos(mid) + (py - y0) * math.sin(mid)
        self._velocity = (ds / dt, dth / dt)
        self._integrate_odometry(ds, dth)

    def _integrate_odometry(self, ds: float, dth: float) -> None:
        oc = self.config["odometry"]
        rng = self._rng_odo
        n_s, n_th = rng.standard_normal(2).tolist()
        ds_m = ds + n_s * oc["trans_noise"] * abs(ds)
        dth_m = dth + n_th * (oc["rot_noise"] * abs(dth) + oc["rot_per_m"] * abs(ds))
        x, y, th = self._odom
        mid = th + 0.5 * dth_m
        self._odom = (x + ds_m * math.cos(mid), y + ds_m * math.sin(mid), wrap_angle(th + dth_m))

    def _scan(self) -> None:
        p = self.people
        ranges, tex = self.laser.cast(self._pose, self._people_pos, p.radius, p.texture, self._rng_laser)
        self._set_scan(ranges, tex)

    def _set_scan(self, ranges: np.ndarray, tex: np.ndarray) -> None:
        """Take a sweep (from :meth:`_scan` or a batched cast of many worlds): the scan and the
        inputs of :meth:`features`."""
        p = self.people
        self._ranges, self._tex = ranges, tex
        self._features: np.ndarray | None = None
        self._feat_ranges, self._feat_tex = self._ranges, self._tex
        if self.config["features"]["people_filter"] and p.n:
            # an ideal dynamic-obstacle filter: beams that hit a person take the static scene
            # behind them (noise-free static cast, so the laser's noise stream is not consumed)
            hit = np.isin(self._tex, p.texture)
            if hit.any():
                sr, st = self.laser.cast(self._pose)
                self._feat_ranges = np.where(hit, sr, self._ranges)
                self._feat_tex = np.where(hit, st, self._tex)

    # ------------------------------------------------------------------ observations
    @property
    def pose(self) -> tuple[float, float, float]:
        """True pose (x, y, theta) of the robot (theta in [-pi, pi))."""
        return self._pose

    @property
    def odometry(self) -> tuple[float, float, float]:
        """Dead-reckoned pose from noisy wheel odometry, starting at the dock."""
        return self._odom

    @property
    def velocity(self) -> tuple[float, float]:
        """(v, omega) achieved during the last step (contacts can slow the robot)."""
        return self._velocity

    @property
    def region(self) -> str | None:
        """Place name at the true pose, or None between regions."""
        return self.floor.region_at(self._pose[0], self._pose[1])

    @property
    def people_positions(self) -> np.ndarray:
        """(n_people, 2) positions of the people (a copy)."""
        return self._people_pos.copy()

    def scan(self) -> np.ndarray:
        """Ranges (n_beams,) in metres of the latest sweep; max_range where nothing is hit."""
        return self._ranges.copy()

    def scan_textures(self) -> np.ndarray:
        """Texture id hit by each beam of the latest sweep, -1 for no hit."""
        return self._tex.copy()

    @property
    def feature_dim(self) -> int:
        """Length of :meth:`features`: range bins plus appearance bins (default 48 + 16)."""
        return self._bins + self._app_bins

    def features(self) -> np.ndarray:
        """Memory input in [0, 1]: min-pooled normalised ranges, then the texture histogram.

        The appearance part is the share of beams that hit each texture id (it sums to at most
        1; beams that hit nothing count in no bin). With ``features.people_filter`` (default
        off) beams that hit a person are replaced by the static scene behind the person (the
        features of an ideal dynamic-obstacle filter; :meth:`scan` still sees the people).
        """
        if self._features is None:
            f = np.empty(self._bins + self._app_bins)
            _laser_kernel.scan_features(self._feat_ranges, self._feat_tex, self._bin_starts,
                                        float(self.laser.max_range), self._app_bins, f)
            self._features = f
        return self._features.copy()

    def features_reference(self) -> np.ndarray:
        """:meth:`features` with numpy calls (the reference of the compiled version)."""
        r = np.minimum.reduceat(self._feat_ranges, self._bin_starts) / self.laser.max_range
        parts = [r]
        if self._app_bins:
            t = self._feat_tex[self._feat_tex >= 0]
            parts.append(np.bincount(t, minlength=self._app_bins)[: self._app_bins]
                         / self.laser.n_beams)
        return np.clip(np.concatenate(parts), 0.0, 1.0)

    @property
    def static_segments(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(starts, ends, kind) of the current wall (0) and furniture (1) edges."""
        return self._seg_a.copy(), self._seg_b.copy(), self._seg_kind.copy()

    @property
    def furniture_offsets(self) -> np.ndarray:
        """(n_furniture, 2) seeded offsets applied to the furniture this episode."""
        return self._offsets.copy()

    # ------------------------------------------------------------------ rendering
    def render(self, mode: str = "rgb_array", memory_graph: Any = None,
               status: Any = None) -> np.ndarray | None:
        """Draw the floor top-down.

        :param mode: "rgb_array" returns an (H, W, 3) uint8 image; "human" shows a window.
        :param memory_graph: optional networkx graph (nodes with ``pos`` and ``label``).
        :param status: optional lines of text drawn in a status bar below the floor.
        """
        if mode not in ("rgb_array", "human"):
            raise ValueError(f"render mode must be 'rgb_array' or 'human', got {mode!r}")
        if self._renderer is None:
            from dmarm_gym.world.render import Renderer

            self._renderer = Renderer(self)
        return self._renderer.render(mode, memory_graph, status)

    def close(self) -> None:
        """Close the render window, if any."""
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
