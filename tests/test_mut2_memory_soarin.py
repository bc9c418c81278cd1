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

