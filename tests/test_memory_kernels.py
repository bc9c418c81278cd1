"""The compiled SOARIN kernels: equal to their own Python source and to plain numpy formulas."""

from __future__ import annotations

import numpy as np
import pytest

from dmarm_gym.memory import _kernels as K


def _rows(rng: np.random.Generator, n: int, D: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    S = rng.random((n + 5, D)) * 0.3            # spare capacity rows, as a layer has
    S32 = S.astype(np.float32)
    sq = np.einsum("ij,ij->i", S, S)
    return S, S32, sq


@pytest.mark.parametrize("screen", [False, True])
@pytest.mark.parametrize("n", [1, 2, 300, 2100])   # 2100 rows: several BLAS blocks
def test_gamma_search_matches_numpy_and_its_python_source(n: int, screen: bool) -> None:
    rng = np.random.default_rng(n)
    D = 12
    S, S32, sq = _rows(rng, n, D)
    q = rng.random(D) * 0.3
    T = np.empty(n)
    b, s, T_b, ok = K.gamma_search(S, S32, sq, n, q, 1e-5, screen, T)
    ref = ((S[:n] - q) ** 2).sum(axis=1)
    order = np.argsort(ref, kind="stable")
    assert ok and b == order[0] and s == (order[1] if n > 1 else -1)
    assert T_b == pytest.approx(ref[b], rel=1e-12, abs=1e-14)
    np.testing.assert_allclose(T, ref, rtol=1e-4 if screen else 1e-12, atol=1e-6 if screen else 1e-13)
    T2 = np.empty(n)
    assert K.gamma_search.py_func(S, S32, sq, n, q, 1e-5, screen, T2) == (b, s, T_b, ok)
    np.testing.assert_array_equal(T2, T)                 # no fastmath: the same IEEE sums


def test_gamma_search_reports_float32_overflow_and_leaves_the_fallback_to_the_caller() -> None:
    S = np.array([[1e30], [2e30], [0.0]])
    sq = (S ** 2).ravel()
    T = np.full(3, -1.0)
    b, s, _, ok = K.gamma_search(S, S.astype(np.float32), sq, 3, np.array([1e30]), 1e-5, True, T)
    assert (b, s, ok) == (-1, -1, False) and np.all(T == -1.0)


@pytest.mark.parametrize("printed", [False, True])
def test_cosine_search_matches_eq16_written_with_numpy(printed: bool) -> None:
    rng = np.random.default_rng(3)
    n, B, d = 40, 3, 5
    S = rng.random((n, B * d))
    S[7, d:2 * d] = 0.0                                  # a zero block: cosine 0, no NaN
    q = rng.random(B * d)
    blk, qb = S.reshape(n, B, d), q.reshape(B, d)
    bn = np.einsum("rkd,rkd->rk", blk, blk)
    sq = bn.sum(axis=1)
    dots = np.einsum("rkd,kd->rk", blk, qb)
    qn = (qb ** 2).sum(axis=1)
    cos = dots / np.maximum(np.sqrt(bn * qn), 1e-12)
    dist = ((S - q) ** 2).sum(axis=1)
    ref = dist * (np.exp(-(1 - cos[:, 0] + cos[:, 1:].sum(axis=1))) if printed else np.exp(-cos.mean(axis=1)))
    T = np.empty(n)
    b, s, T_b = K.cosine_search(S, sq, bn, n, q, B, printed, T)
    np.testing.assert_allclose(T, ref, rtol=1e-10, atol=1e-13)
    order = np.argsort(ref, kind="stable")
    assert (b, s) == (order[0], order[1]) and T_b == T[b]
    T2 = np.empty(n)
    assert K.cosine_search.py_func(S, sq, bn, n, q, B, printed, T2) == (b, s, T_b)
    np.testing.assert_array_equal(T2, T)


def test_update_applies_eqs_7_8_10_to_the_bmu_and_its_neighbours_only() -> None:
    rng = np.random.default_rng(4)
    n, B, d = 6, 2, 3
    S = rng.random((n, B * d))
    S32, bn, sq = S.astype(np.float32), np.zeros((n, B)), np.zeros(n)
    K.set_norms(S, np.arange(n), bn, sq, B, d)
    r = rng.random(n)
    q = rng.random(B * d)
    rows = np.array([2, 4, 0], dtype=np.int64)           # BMU 2, neighbours 4 and 0
    S0, r0 = S.copy(), r.copy()
    K.update(S, S32, bn, sq, r, rows, q, 0.1, 0.01, 0.3, 0.1, 1.05, True, B, d)
    g = np.array([0.1 * r0[2], r0[4] * 0.01, r0[0] * 0.01])
    np.testing.assert_allclose(S[rows], S0[rows] + g[:, None] * (q - S0[rows]), rtol=1e-15)
    tau = np.array([0.3, 0.1, 0.1])
    np.testing.assert_allclose(r[rows], r0[rows] + tau * (1.05 * (1 - r0[rows]) - 1), rtol=1e-15)
    untouched = [1, 3, 5]
    np.testing.assert_array_equal(S[untouched], S0[untouched])
    np.testing.assert_array_equal(r[untouched], r0[untouched])
    np.testing.assert_array_equal(S32, S.astype(np.float32))
    np.testing.assert_allclose(bn, np.einsum("rkd,rkd->rk", S.reshape(n, B, d), S.reshape(n, B, d)))
    np.testing.assert_allclose(sq, bn.sum(axis=1))
    # move=False (an insertion step): regularity only
    S1 = S.copy()
    K.update(S, S32, bn, sq, r, rows, q, 0.1, 0.01, 0.3, 0.1, 1.05, False, B, d)
    np.testing.assert_array_equal(S, S1)


def test_context_from_is_eq3() -> None:
    rng = np.random.default_rng(5)
    Kc, d, beta = 3, 4, 0.7
    scale = np.array([0.5, 0.3, 0.2, 0.1])
    raw = rng.random((Kc + 1, d))                        # w, c_1, c_2, c_3
    row = (raw * scale[:, None]).ravel()
    out = np.empty((Kc, d))
    K.context_from(row, Kc, d, scale, beta, out)
    expect = [beta * raw[0] + (1 - beta) * raw[k] for k in range(Kc)]  # c_1 from w, c_k from c_{k-1}
    np.testing.assert_allclose(out, expect, rtol=1e-14)


def test_argmin_at_returns_the_first_smallest_position() -> None:
    T = np.array([5.0, 1.0, 3.0, 1.0, 0.5])
    assert K.argmin_at(T, np.array([0, 2, 3, 1], dtype=np.int64)) == 2   # T[3] and T[1] tie: first
    assert K.argmin_at(T, np.array([4], dtype=np.int64)) == 0
