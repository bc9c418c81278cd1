"""The batched float32 screen of the working/episodic BMU search (``memory.batched._screened_bmus``)
finds what the single robot's ``_kernels.gamma_search`` finds, ties and near ties included."""

from __future__ import annotations

import numpy as np

from dmarm_gym.memory import _kernels as _k
from dmarm_gym.memory.batched import _screened_bmus


def test_screened_bmus_equal_the_single_search_with_ties() -> None:
    rng = np.random.default_rng(7)
    n, D, N = 1500, 96, 9
    S = rng.random((n, D))
    S[10] = S[900]                    # exact duplicates: ties resolve to the lowest row
    S[11] = S[900]
    S[40] = S[41] + 1e-13             # a near tie below float32 resolution
    S32 = S.astype(np.float32)
    sq = np.einsum("ij,ij->i", S, S)
    err = 2.0 * 1.01 * (D + 2) * 2.0 ** -24 / (1.0 - (D + 2) * 2.0 ** -24)
    Q = np.stack([S[900], S[41], S[0] + 1e-3, *rng.random((N - 3, D))])
    b, s = np.empty(N, np.int64), np.empty(N, np.int64)
    tb, ok = np.empty(N), np.empty(N, np.bool_)
    T, E = np.empty((N, n)), np.empty(N)
    _screened_bmus(S, S32, sq, n, Q, err, b, s, tb, ok, T, E)
    assert ok.all()
    for r in range(N):
        Tr = np.empty(n)
        want = _k.gamma_search(S, S32, sq, n, Q[r], err, True, Tr)
        assert (int(b[r]), int(s[r]), float(tb[r])) == (want[0], want[1], want[2])
        exact = np.einsum("ij,ij->i", S - Q[r], S - Q[r])
        assert np.all(np.abs(T[r] - exact) <= E[r])           # the screen's bound holds
    assert (b[0], s[0]) == (10, 11) and (b[1], s[1]) == (41, 40)   # 40 is 1e-13 off row 41
