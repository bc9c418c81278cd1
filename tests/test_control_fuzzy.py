"""Rule bases, fast evaluation vs scikit-fuzzy, and behaviours on synthetic laser scans."""

from __future__ import annotations

import math

import numpy as np
import pytest

from dmarm_gym.control import Behaviours, Mode, lookup_table, rulebase
from dmarm_gym.control.fuzzy import LookupTable, Rule, RuleBase, Term, Variable
from dmarm_gym.control.sensing import SectorSummary, wall_estimate

pytestmark = pytest.mark.filterwarnings("ignore::DeprecationWarning:skfuzzy")

ANGLES = np.radians(np.linspace(-120.0, 120.0, 180))
CAP = 5.6


def cast(walls=(), circles=(), angles=ANGLES, max_range=CAP) -> np.ndarray:
    """Ranges from the origin (heading +x) to line segments and circles, ``inf`` beyond range."""
    d = np.stack([np.cos(angles), np.sin(angles)], axis=1)
    r = np.full(len(angles), np.inf)
    for (ax, ay), (bx, by) in walls:
        e = np.array([bx - ax, by - ay])
        den = d[:, 0] * (-e[1]) - d[:, 1] * (-e[0])
        with np.errstate(divide="ignore", invalid="ignore"):
            t = (ax * (-e[1]) - ay * (-e[0])) / den
            s = (d[:, 0] * ay - d[:, 1] * ax) / den
        hit = (np.abs(den) > 1e-12) & (t > 0) & (s >= 0) & (s <= 1)
        r = np.where(hit, np.minimum(r, t), r)
    for (cx, cy), rad in circles:
        b = d[:, 0] * cx + d[:, 1] * cy
        disc = b ** 2 - (cx ** 2 + cy ** 2 - rad ** 2)
        t = b - np.sqrt(np.maximum(disc, 0.0))
        hit = (disc >= 0) & (t > 0)
        r = np.where(hit, np.minimum(r, t), r)
    return np.where(r <= max_range, r, np.inf)


def rotated_wall(dist: float, heading: float, side: str = "right") -> tuple:
    """A long straight wall at perpendicular ``dist``; the robot is turned ``heading`` away."""
    sgn = -1.0 if side == "right" else 1.0
    rot = -heading if side == "right" else heading   # wall direction in the robot frame
    n = np.array([-math.sin(rot), math.cos(rot)]) * sgn * dist
    u = np.array([math.cos(rot), math.sin(rot)])
    return ((tuple(n - 20 * u), tuple(n + 20 * u)),)


OPEN = cast()


# ---------------------------------------------------------------- fast evaluation vs skfuzzy
def _random_inputs(rb: RuleBase, n: int, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    lo = np.array([v.low for v in rb.inputs])
    hi = np.array([v.high for v in rb.inputs])
    return lo + (hi - lo) * rng.random((n, len(lo)))


@pytest.fixture(scope="module", params=list(Mode), ids=[m.name for m in Mode])
def reference(request):
    """skfuzzy's own results on 30 random inputs for one mode's rule base."""
    from skfuzzy import control as ctrl

    rb = rulebase(request.param)
    sim = ctrl.ControlSystemSimulation(rb.to_skfuzzy())
    x = _random_inputs(rb, 30, seed=int(request.param))
    return request.param, rb, x, np.array([rb.skfuzzy_compute(xi, sim) for xi in x])


def test_vectorised_mamdani_matches_skfuzzy(reference):
    _, rb, x, ref = reference
    assert np.abs(rb.evaluate(x) - ref).max() < 2e-3


def test_lookup_table_matches_skfuzzy_within_tolerance(reference):
    mode, _, x, ref = reference
    tab = lookup_table(mode)
    got = np.array([tab(*xi) for xi in x])
    err = np.abs(got - ref)
    # Stated tolerance (docs/control.md): mean |dv| <= 0.006 m/s, mean |domega| <= 0.03
    # rad/s; every point within 0.1 m/s and 0.45 rad/s.
    assert err[:, 0].mean() <= 0.006 and err[:, 1].mean() <= 0.03
    assert err[:, 0].max() <= 0.1 and err[:, 1].max() <= 0.45
    np.testing.assert_allclose(tab.batch(x), got, atol=1e-9)


def test_lookup_table_is_exact_on_grid_nodes():
    tab = lookup_table(Mode.FAST)
    rng = np.random.default_rng(3)
    idx = [rng.integers(0, len(a), 25) for a in tab.axes]
    pts = np.stack([a[i] for a, i in zip(tab.axes, idx, strict=True)], axis=1)
    np.testing.assert_allclose([tab(*p) for p in pts], tab.rulebase.evaluate(pts), atol=1e-12)


@pytest.mark.parametrize("mode", list(Mode))
def test_compiled_interpolation_equals_python_reference_bit_for_bit(mode):
    tab = lookup_table(mode)
    rng = np.random.default_rng(int(mode))
    lo = np.array([a[0] for a in tab.axes])
    hi = np.array([a[-1] for a in tab.axes])
    for i in range(2000):
        if i % 4 == 0:                      # grid nodes, where the bisection can go either way
            x = [float(a[rng.integers(len(a))]) for a in tab.axes]
        else:                               # also outside the grid (clipped)
            x = rng.uniform(lo - 0.3 * (hi - lo), hi + 0.3 * (hi - lo)).tolist()
        assert tab.interpolate(x) == tab.interpolate_reference(x)
    with pytest.raises(ValueError, match="expected"):
        tab.interpolate([0.0])


def test_outputs_stay_in_the_paper_speed_range():
    for mode in Mode:
        tab = lookup_table(mode)
        assert tab.values[..., 0].min() >= 0.05 and tab.values[..., 0].max() <= 0.5
        assert np.abs(tab.values[..., 1]).max() <= 1.5


# ---------------------------------------------------------------- rule-base validation
def _tiny(**kw) -> RuleBase:
    x = Variable("x", 0.0, 1.0, 11, (Term("lo", "tri", (0, 0, 1)), Term("hi", "tri", (0, 1, 1))))
    y = Variable("y", 0.0, 1.0, 11, (Term("lo", "tri", (0, 0, 1)), Term("hi", "tri", (0, 1, 1))))
    rules = kw.pop("rules", (Rule({"x": "lo"}, {"y": "hi"}), Rule({"x": "hi"}, {"y": "lo"})))
    return RuleBase("tiny", (x,), (y,), rules)


def test_tiny_rule_base_is_monotone_and_matches_skfuzzy():
    rb = _tiny()
    x = np.linspace(0, 1, 9)[:, None]
    out = rb.evaluate(x)[:, 0]
    assert np.all(np.diff(out) < 0)
    np.testing.assert_allclose(out, [rb.skfuzzy_compute(xi)[0] for xi in x], atol=2e-3)


@pytest.mark.parametrize("make, match", [
    (lambda: Term("a", "gauss", (0, 1, 2)), "shape"),
    (lambda: Term("a", "tri", (0, 1)), "needs 3"),
    (lambda: Term("a", "tri", (0, 2, 1)), "non-decreasing"),
    (lambda: Variable("v", 1.0, 0.0, 11, (Term("a", "tri", (0, 0, 1)),)), "low < high"),
    (lambda: Variable("v", 0.0, 1.0, 11, (Term("a", "tri", (0, 0, 2)),)), "leaves the universe"),
    (lambda: _tiny(rules=(Rule({"x": "mid"}, {"y": "hi"}),)), "no term 'mid'"),
    (lambda: _tiny(rules=(Rule({"z": "lo"}, {"y": "hi"}),)), "unknown input 'z'"),
    (lambda: _tiny(rules=()), "no rules"),
    (lambda: LookupTable(_tiny(), refine=-1), "refine"),
    (lambda: LookupTable(_tiny(), refine={"q": 1}), "unknown input 'q'"),
    (lambda: LookupTable(_tiny(), max_step={"x": 0.0}), "max_step"),
])
def test_bad_definitions_raise(make, match):
    with pytest.raises(ValueError, match=match):
        make()


def test_evaluate_rejects_bad_inputs():
    rb = _tiny()
    with pytest.raises(ValueError, match="shape"):
        rb.evaluate(np.zeros((3, 2)))
    with pytest.raises(ValueError, match="finite"):
        rb.evaluate(np.array([[np.nan]]))
    with pytest.raises(ValueError, match="expected 1 inputs"):
        LookupTable(rb)(0.1, 0.2)


# ---------------------------------------------------------------- sensing
def test_sector_summary_caps_and_handles_empty_sectors():
    s = SectorSummary(cap=3.0)(OPEN, ANGLES)
    assert s == dict.fromkeys(s, 3.0)
    narrow = np.radians(np.linspace(-10, 10, 5))
    s = SectorSummary(cap=3.0)(np.full(5, 1.2), narrow)
    assert s["front"] == pytest.approx(1.2) and s["left"] == 3.0 and s["right"] == 3.0


@pytest.mark.parametrize("side", ["left", "right"])
@pytest.mark.parametrize("dist, heading", [(0.5, 0.0), (0.8, 0.3), (0.35, -0.4)])
def test_wall_estimate_recovers_distance_and_heading(side, dist, heading):
    r = cast(rotated_wall(dist, heading, side))
    d, h = wall_estimate(r, ANGLES, side)
    assert d == pytest.approx(dist, abs=1e-6) and h == pytest.approx(heading, abs=1e-6)
    assert wall_estimate(OPEN, ANGLES, side) is None


# ---------------------------------------------------------------- behaviours on synthetic scans
@pytest.fixture(scope="module")
def beh() -> Behaviours:
    return Behaviours()


@pytest.mark.parametrize("mode", list(Mode))
def test_goal_seeking_in_open_space(beh, mode):
    v_l, w_l = beh.command(mode, OPEN, ANGLES, 0.8, 3.0)
    v_r, w_r = beh.command(mode, OPEN, ANGLES, -0.8, 3.0)
    assert w_l > 0.2 and w_r < -0.2
    if mode != Mode.WALL:   # WALL without a wall in sight turns towards its default side
        assert w_l == pytest.approx(-w_r, abs=1e-9) and v_l == pytest.approx(v_r, abs=1e-9)
    v_b, w_b = beh.command(mode, OPEN, ANGLES, 3.0, 3.0)   # goal behind: turn slowly
    assert v_b < 0.1 and w_b > 0.9


def test_speeds_by_mode(beh):
    v_avoid, _ = beh.command(Mode.AVOID, OPEN, ANGLES, 0.0, 3.0)
    v_fast, _ = beh.command(Mode.FAST, OPEN, ANGLES, 0.0, 3.0)
    assert v_fast >= 0.45 and v_avoid <= 0.26 and v_avoid < v_fast
    for mode in Mode:                             # slow down at the goal
        assert beh.command(mode, OPEN, ANGLES, 0.0, 0.05)[0] < 0.1


@pytest.mark.parametrize("mode", [Mode.AVOID, Mode.FAST])
@pytest.mark.parametrize("side", [1.0, -1.0])
def test_obstacle_ahead_turns_to_the_free_side(beh, mode, side):
    # A person 0.4 m ahead, slightly to one side, with a wall close on that side.
    r = cast(walls=(((-1, side * 0.45), (3, side * 0.45)),), circles=(((0.6, side * 0.1), 0.22),))
    v, w = beh.command(mode, r, ANGLES, 0.0, 3.0)
    assert v < 0.15 and np.sign(w) == -side and abs(w) > 0.3
    v_open, _ = beh.command(mode, OPEN, ANGLES, 0.0, 3.0)
    assert v < v_open


@pytest.mark.parametrize("side", ["left", "right"])
def test_wall_following_steers_back_to_the_reference(side):
    b = Behaviours(wall_side=side, wall_distance=0.5)
    away = 1.0 if side == "right" else -1.0           # turning left leaves a right wall
    _, w_close = b.command(Mode.WALL, cast(rotated_wall(0.3, 0.0, side)), ANGLES, 0.0, 5.0)
    _, w_far = b.command(Mode.WALL, cast(rotated_wall(0.85, 0.0, side)), ANGLES, 0.0, 5.0)
    v_ok, w_ok = b.command(Mode.WALL, cast(rotated_wall(0.5, 0.0, side)), ANGLES, 0.0, 5.0)
    _, w_toward = b.command(Mode.WALL, cast(rotated_wall(0.5, -0.4, side)), ANGLES, 0.0, 5.0)
    assert np.sign(w_close) == away and np.sign(w_far) == -away
    assert np.sign(w_toward) == away
    assert abs(w_ok) < 0.05 and v_ok > 0.35
    assert b.last_side == side


def test_wall_following_picks_the_nearer_wall():
    b = Behaviours(wall_side="nearest")
    walls = (((-5, -0.5), (20, -0.5)), ((-5, 1.5), (20, 1.5)))
    b.command(Mode.WALL, cast(walls), ANGLES, 0.0, 5.0)
    assert b.last_side == "right"
    b.command(Mode.WALL, cast((((-5, 0.5), (20, 0.5)), ((-5, -1.5), (20, -1.5)))), ANGLES, 0.0, 5.0)
    assert b.last_side == "left"


# ---------------------------------------------------------------- input validation
@pytest.mark.parametrize("args, exc, match", [
    ((Mode.AVOID, np.full(180, np.nan), ANGLES, 0.0, 1.0), ValueError, "NaN"),
    ((Mode.AVOID, np.ones(10), ANGLES, 0.0, 1.0), ValueError, "angles must have the shape"),
    ((Mode.AVOID, np.ones((2, 90)), ANGLES, 0.0, 1.0), ValueError, "1-D"),
    ((Mode.AVOID, -np.ones(180), ANGLES, 0.0, 1.0), ValueError, ">= 0"),
    ((Mode.AVOID, OPEN, ANGLES, math.inf, 1.0), ValueError, "goal_bearing"),
    ((Mode.AVOID, OPEN, ANGLES, 0.0, -1.0), ValueError, "goal_distance"),
    ((7, OPEN, ANGLES, 0.0, 1.0), ValueError, "mode"),
    (("AVOID", OPEN, ANGLES, 0.0, 1.0), TypeError, "mode"),
    ((True, OPEN, ANGLES, 0.0, 1.0), TypeError, "mode"),
    ((Mode.FAST, OPEN, ANGLES, "0", 1.0), TypeError, "goal_bearing"),
])
def test_command_rejects_bad_input(beh, args, exc, match):
    with pytest.raises(exc, match=match):
        beh.command(*args)


@pytest.mark.parametrize("kw, match", [({"wall_side": "up"}, "wall_side"),
                                       ({"wall_distance": 5.0}, "wall_distance"),
                                       ({"range_cap": -1.0}, "range_cap")])
def test_bad_behaviour_parameters(kw, match):
    with pytest.raises(ValueError, match=match):
        Behaviours(**kw)


def test_random_scans_give_bounded_commands(beh):
    rng = np.random.default_rng(0)
    for _ in range(200):
        r = rng.uniform(0.1, 6.0, 180)
        r[rng.random(180) < 0.2] = np.inf
        mode = Mode(int(rng.integers(3)))
        v, w = beh.command(mode, r, ANGLES, float(rng.uniform(-4, 4)), float(rng.uniform(0, 9)))
        assert 0.05 <= v <= 0.5 and abs(w) <= 1.5


# ---------------------------------------------------------------- disk cache
def test_table_cache_round_trip_and_corrupt_file(tmp_path, monkeypatch):
    from dmarm_gym.control import behaviours as B

    monkeypatch.setenv(B.CACHE_ENV, str(tmp_path))
    rb = _tiny()
    first = B._load_or_build(rb, {"x": 3})
    files = list(tmp_path.glob("table_tiny_*.npz"))
    assert len(files) == 1 and not list(tmp_path.glob("*.tmp"))
    again = B._load_or_build(rb, {"x": 3})
    np.testing.assert_array_equal(again.values, first.values)
    assert again(0.37) == pytest.approx(first(0.37))
    files[0].write_bytes(b"not a numpy file")             # corrupt: rebuilt and rewritten
    fixed = B._load_or_build(rb, {"x": 3})
    np.testing.assert_array_equal(fixed.values, first.values)
    with np.load(files[0]) as z:
        np.testing.assert_array_equal(z["values"], first.values)
    monkeypatch.setenv(B.CACHE_ENV, "0")
    assert B.cache_dir() is None


def test_from_arrays_validates():
    rb = _tiny()
    tab = LookupTable(rb)
    with pytest.raises(ValueError, match="values"):
        LookupTable.from_arrays(rb, tab.axes, tab.values[:-1])
    with pytest.raises(ValueError, match="axes"):
        LookupTable.from_arrays(rb, [tab.axes[0][::-1]], tab.values)
    bad = tab.values.copy()
    bad[0, 0] = np.nan
    with pytest.raises(ValueError, match="finite"):
        LookupTable.from_arrays(rb, tab.axes, bad)


def test_sector_minima_kernel_matches_reduceat_and_validates():
    from dmarm_gym.control import _kernels

    rng = np.random.default_rng(4)
    angles = np.linspace(-2.0, 2.0, 180)
    summary = SectorSummary(cap=3.0)
    for _ in range(200):
        ranges = rng.uniform(0.0, 6.0, 180)
        ranges[rng.integers(180)] = np.inf
        out = summary(ranges, angles)
        lo, hi, starts, _ = summary._runs
        mins = np.empty(len(starts))
        assert _kernels.piece_minima(ranges, lo, hi, starts, mins)
        np.testing.assert_array_equal(mins, np.minimum.reduceat(ranges[lo:hi], starts))
        capped = np.minimum(ranges, 3.0)
        assert out == {name: float(capped[ix].min()) for name, ix in summary._idx.items()}
    for bad, msg in ((np.nan, "NaN"), (-0.5, ">= 0")):
        ranges = np.full(180, 1.0)
        ranges[7] = bad
        with pytest.raises(ValueError, match=msg):
            summary(ranges, angles, check=False, validate=True)
        with pytest.raises(ValueError, match=msg):
            Behaviours().command(Mode.AVOID, ranges, angles, 0.0, 1.0)


def test_wall_estimate_with_cached_window_beams_is_unchanged():
    rng = np.random.default_rng(6)
    for angles in (np.linspace(-2.09, 2.09, 180), np.linspace(-np.pi, np.pi, 90, endpoint=False)):
        summary = SectorSummary(cap=3.0)
        for _ in range(100):
            ranges = rng.uniform(0.2, 6.0, len(angles))
            summary(ranges, angles)
            trig = (summary.cos, summary.sin, summary.deg)
            for side in ("left", "right"):
                assert wall_estimate(ranges, angles, side, trig=trig,
                                     candidates=summary.window_beams(side)) == \
                    wall_estimate(ranges, angles, side, trig=trig)
