"""``memory/soarin.py``: the float32 screen's error bound against its derivation.

The screen (``_kernels.gamma_search``, ``screen=True``) is exact only if ``SOARIN._f32_err``
is at least twice ``gamma_{D+2} = (D+2) u / (1 - (D+2) u)`` (``D = (K+1) d`` columns, ``u`` the
unit roundoff of float32, 2**-24): the float32 dot of a row is off by at most
``gamma_{D+2} ||S_j|| ||q||`` in any summation order. Real rounding rarely comes near that
worst case, so a bound two or three times too small passes every behavioural test; this pins
the bound itself (from below: a larger bound only re-ranks more rows exactly)."""

from __future__ import annotations

import pytest

from dmarm_gym.memory.soarin import SOARIN, LayerParams

U = 2.0 ** -24


@pytest.mark.parametrize("K,d", [(0, 1), (1, 3), (2, 5), (4, 64)])
def test_the_screen_bound_is_at_least_twice_gamma_d_plus_2(K: int, d: int) -> None:
    layer = SOARIN(d, LayerParams(K=K))
    D = (K + 1) * d
    gamma = (D + 2) * U / (1.0 - (D + 2) * U)
    assert layer._f32_err >= 2.0 * gamma
    assert layer._f32_err < 1e-3          # and it is a float32-sized bound (the screen rules rows out)



@pytest.mark.parametrize("first,w_after", [(True, 0.1 * 0.3575), (False, 0.1 * 0.5)])
def test_habituate_first_moves_the_bmu_by_its_decayed_regularity(first: bool, w_after: float) -> None:
    # one update step of a BMU at 0 with regularity 0.5 towards x = 1 (gamma_b 0.1, tau_b 0.3,
    # kappa 1.05; a_T = 0: no insertion): eq. 10 gives r = 0.5 + 0.3 (1.05 * 0.5 - 1) = 0.3575;
    # habituate_first moves by gamma_b * 0.3575, else by gamma_b * 0.5 (the value before the step)
    import numpy as np

    layer = SOARIN(1, LayerParams(K=0, a_T=0.0, gamma_b=0.1, tau_b=0.3, kappa=1.05, habituate_first=first))
    a = layer.add_neuron(np.zeros((1, 1)), regularity=0.5)
    layer.add_neuron(np.full((1, 1), 10.0))
    winner, _, inserted = layer.step(np.array([1.0]))
    assert winner == a and not inserted
    assert layer.weight(layer.row_of(a))[0] == pytest.approx(w_after, rel=1e-12)
    assert layer._r[layer.row_of(a)] == pytest.approx(0.3575, rel=1e-12)


def test_idle_removal_keeps_two_neurons_of_an_all_idle_triangle() -> None:
    import numpy as np

    layer = SOARIN(1, LayerParams(K=0, max_idle=5))
    ids = [layer.add_neuron(np.full((1, 1), float(v))) for v in (0.0, 1.0, 2.0)]
    for a, b in ((0, 1), (1, 2), (0, 2)):
        layer.add_edge(ids[a], ids[b])
    layer.clock = 100
    layer.extra("last_win")[:] = (3.0, 1.0, 2.0)          # all idle; neuron 1 the oldest
    assert layer.prune_idle() == [ids[1]]
    assert layer.n == 2 and sorted(layer._row) == [ids[0], ids[2]]


def test_probation_idle_of_one_step_is_accepted_zero_is_not() -> None:
    assert LayerParams(probation_idle=1).probation_idle == 1
    for bad in (0, -1, True, 1.5):
        with pytest.raises(ValueError, match="probation_idle must be None or an integer >= 1"):
            LayerParams(probation_idle=bad)
