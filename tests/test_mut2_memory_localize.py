"""``memory/localize.py`` gaps of the seed-402 sample, by hand: the temporal-link reach limit of
four typical hops and ``motion_noise``'s finiteness check."""

from __future__ import annotations

import math

import numpy as np
import pytest
from test_memory_localize_core import _EM, _Mem

from dmarm_gym.memory.localize import SequenceLocalizer, motion_noise


def test_reach_along_the_links_stops_at_four_typical_hops() -> None:
    # neurons 0 -> 1 -> ... -> 6 stored 2 m apart: the typical hop is 2 m, the reach limit 8 m,
    # so from neuron 0 the reachable neurons are 0..4 at 0, 2, 4, 6, 8 m (5 at 10 m is not)
    loc = SequenceLocalizer(_Mem(_EM(np.zeros((7, 2)), loc=[(2.0 * i, 0.0) for i in range(7)],
                                     links=[(i, i + 1, 1) for i in range(6)])), jump=0.0)
    loc.rebuild()
    assert loc._hop_med == 2.0
    loc._build_reach()
    src, dst, dist = loc._reach
    from0 = np.argsort(dst[src == 0])
    np.testing.assert_array_equal(dst[src == 0][from0], [0, 1, 2, 3, 4])
    np.testing.assert_allclose(dist[src == 0][from0], [0.0, 2.0, 4.0, 6.0, 8.0])
    # forwards only: from neuron 5 only 5 and 6
    np.testing.assert_array_equal(np.sort(dst[src == 5]), [5, 6])
    # an odometry move of 8 m from neuron 0 puts the most mass on neuron 4
    assert int(np.argmax(loc.predict(np.eye(7)[0], 8.0))) == 4


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
@pytest.mark.parametrize("which", ["poses", "odometry"])
def test_motion_noise_refuses_non_finite_poses(which: str, bad: float) -> None:
    P = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.1], [2.0, 0.1, 0.2]])
    Q = P.copy()
    (P if which == "poses" else Q)[1, 2] = bad
    with pytest.raises(ValueError, match="poses and odometry must be finite"):
        motion_noise(P, Q)


def test_global_particles_bounds() -> None:
    from test_memory_localize_core import three

    from dmarm_gym.memory.localize import ParticleLocalizer

    assert ParticleLocalizer(three(), global_particles=2).global_particles == 2
    assert ParticleLocalizer(three(), global_particles=np.int64(3)).global_particles == 3
    assert ParticleLocalizer(three(), global_particles=None).global_particles is None
    for bad in (1, 0, -2, True, 2.0, "5"):
        with pytest.raises(ValueError, match=r"global_particles must be None or an integer >= 2, got "):
            ParticleLocalizer(three(), global_particles=bad)


@pytest.mark.parametrize("n", [16, 3])
def test_particle_estimate_ties_go_to_the_lowest_row_up_to_16_neurons(n: int) -> None:
    from dmarm_gym.memory.localize import ParticleLocalizer

    # neurons 0 and 1 at x = 0 and 0.2, the others far away; four particles, two nearest to
    # each of 0 and 1, every one within radius 1 of both: both neighbourhoods hold all the mass
    locs = [(0.0, 0.0), (0.2, 0.0)] + [(10.0 + 3 * i, 0.0) for i in range(n - 2)]
    mem = _Mem(_EM(np.zeros((n, 2)), loc=locs, ids=np.arange(n) + 100))
    pf = ParticleLocalizer(mem, particles=4, radius=1.0)
    pf.rebuild()
    pf._p = np.array([[-0.1, 0.0, 0.0], [0.0, 0.1, 0.0], [0.2, 0.1, 0.0], [0.3, 0.0, 0.0]])
    pf._w = np.full(4, 0.25)
    r = pf._estimate(np.zeros(n), np.array([0, 0, 1, 1]))
    assert r.neuron == 100                              # the tie: the lowest row, neuron id 100
    np.testing.assert_allclose(r.location, [0.1, 0.05])
    assert r.confidence == 1.0


def test_diffusion_without_odometry_is_centred_on_the_particles() -> None:
    from test_memory_localize_core import three

    from dmarm_gym.memory.localize import ParticleLocalizer

    pf = ParticleLocalizer(three(), particles=2000, diffusion=0.05, min_travel=0.0)
    pf.reset((1.0, 0.0, 0.0))
    pf.update(np.zeros(3))                      # uniform likelihood: no resampling, no drift
    for _ in range(4):
        pf.update(np.zeros(3))                  # no odometry: 4 diffusion steps of s.d. 0.05 m
    P = pf.particles
    np.testing.assert_allclose(P[:, :2].mean(axis=0), [1.0, 0.0], atol=0.01)
    assert 0.08 < P[:, 0].std() < 0.12          # sqrt(4) * 0.05 = 0.1


def test_predict_moves_the_particles_of_a_one_neuron_map_between_weighings() -> None:
    from dmarm_gym.memory.localize import ParticleLocalizer

    pf = ParticleLocalizer(_Mem(_EM(np.zeros((1, 2)), loc=[(0.0, 0.0)])), particles=50, min_travel=0.4)
    pf.reset((0.0, 0.0, 0.0))
    pf.update(np.zeros(1), (0.0, 0.0, 0.0))
    before = pf.particles
    assert pf.predict((0.1, 0.0, 0.0)) is False    # 0.1 m < min_travel: the next update only carries
    moved = pf.particles[:, 0] - before[:, 0]
    assert abs(moved.mean() - 0.1) < 0.02
    r = pf.update(None, (0.1, 0.0, 0.0))
    assert r.location is not None


def test_a_map_that_gains_its_first_location_moves_the_particles_from_then_on() -> None:
    from dmarm_gym.memory.localize import ParticleLocalizer

    mem = _Mem(_EM(np.zeros((1, 2)), loc=[None]))             # no stored location yet: no estimate
    pf = ParticleLocalizer(mem, particles=200, min_travel=0.0)
    pf.reset((0.0, 0.0, 0.0))
    assert pf.update(np.zeros(1), (0.0, 0.0, 0.0)).location is None
    mem.em.set(np.zeros((1, 2)), loc=[(0.0, 0.0)])
    mem.em.version += 1
    pf.update(np.zeros(1), (0.0, 0.0, 0.0))                 # particles start at the pose
    pf.update(np.zeros(1), (1.0, 0.0, 0.0))                 # and follow one metre of odometry
    assert abs(pf.particles[:, 0].mean() - 1.0) < 0.05
