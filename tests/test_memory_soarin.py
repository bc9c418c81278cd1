"""SOARIN layer: hand-computed equations, edges, pruning, thresholds, parameter validation."""

from __future__ import annotations

import math

import numpy as np
import pytest

from dmarm_gym.memory import SOARIN, LayerParams


def _layer(K: int = 1, **kw) -> SOARIN:
    base = dict(K=K, beta=0.5, alphas=(0.6, 0.4)[: K + 1] if K <= 1 else None, a_T=0.0,
                threshold_rule="fixed", gamma_b=0.5, gamma_n=0.25, tau_b=0.3, tau_n=0.1,
                kappa=1.05, max_age=10)
    base.update(kw)
    return SOARIN(2, LayerParams(**base))


def test_default_alphas_are_published_gamma_gwr_weights() -> None:
    a = LayerParams(K=2).alpha
    np.testing.assert_allclose(a, [0.665, 0.245, 0.090], atol=1e-3)
    assert math.isclose(a.sum(), 1.0)


def test_distance_is_eq2_averaged_over_dimensions() -> None:
    layer = _layer(K=1)
    w0, e0 = np.array([0.0, 0.0]), np.array([1.0, 0.0])
    w1, e1 = np.array([1.0, 1.0]), np.array([0.0, 0.5])
    a, b = layer.add_neuron(np.stack([w0, e0])), layer.add_neuron(np.stack([w1, e1]))
    layer.add_edge(a, b)
    layer.context = np.array([[0.5, 0.5]])
    x = np.array([0.2, 0.4])
    m = layer.match(x)
    # T_j = (alpha_0 ||x - w_j||^2 + alpha_1 ||E - e_j||^2) / d, d = 2
    T0 = (0.6 * (0.2**2 + 0.4**2) + 0.4 * (0.5**2 + 0.5**2)) / 2   # 0.11
    T1 = (0.6 * (0.8**2 + 0.6**2) + 0.4 * (0.5**2 + 0.0**2)) / 2   # 0.35
    np.testing.assert_allclose(m.T, [T0, T1], atol=1e-12)
    assert (m.b, m.s) == (0, 1)
    assert math.isclose(m.a_b, math.exp(-T0))


def test_update_and_regularity_eqs_7_8_10_and_context_eq3() -> None:
    layer = _layer(K=1)  # a_T = 0: never inserts
    w0, e0 = np.array([0.0, 0.0]), np.array([1.0, 0.0])
    w1, e1 = np.array([1.0, 1.0]), np.array([0.0, 0.5])
    a = layer.add_neuron(np.stack([w0, e0]))
    b = layer.add_neuron(np.stack([w1, e1]))
    layer.add_edge(a, b)
    layer.context = np.array([[0.5, 0.5]])
    x = np.array([0.2, 0.4])
    winner, inserted, removed = layer.adapt(layer.match(x))
    assert (winner, inserted, removed) == (a, False, [])
    E = np.array([0.5, 0.5])
    # BMU: r = 1, gamma_b = 0.5 -> w += 0.5 (x - w), e += 0.5 (E - e)
    np.testing.assert_allclose(layer.vectors(0), [0.5 * x, e0 + 0.5 * (E - e0)])
    # neighbour: gamma_n = 0.25, r = 1
    np.testing.assert_allclose(layer.vectors(1), [w1 + 0.25 * (x - w1), e1 + 0.25 * (E - e1)])
    # eq. 10: r += tau (kappa (1 - r) - 1): 1 - 0.3 for the BMU, 1 - 0.1 for the neighbour
    np.testing.assert_allclose(layer.regularity, [0.7, 0.9])
    # eq. 3 with the BMU's vectors before the update: E_1 = beta w + (1 - beta) e_0 = w_old
    np.testing.assert_allclose(layer.context, [w0])
    # second step: the regularity now scales the update (0.5 * 0.7)
    x2 = np.array([0.0, 0.2])
    w_before = layer.weight(0).copy()
    layer.adapt(layer.match(x2))
    np.testing.assert_allclose(layer.weight(0), w_before + 0.5 * 0.7 * (x2 - w_before))
    r = 0.7 + 0.3 * (1.05 * 0.3 - 1.0)
    assert math.isclose(layer.regularity[0], r)


def test_context_k2_uses_previous_bmu_contexts() -> None:
    layer = SOARIN(2, LayerParams(K=2, beta=0.25, a_T=0.0, threshold_rule="fixed"))
    v0 = np.array([[0.1, 0.2], [0.3, 0.4], [0.5, 0.6]])
    v1 = np.array([[0.9, 0.9], [0.9, 0.9], [0.9, 0.9]])
    a, b = layer.add_neuron(v0), layer.add_neuron(v1)
    layer.add_edge(a, b)
    layer.adapt(layer.match(np.array([0.1, 0.2])))
    # E_1 = w_b, E_2 = beta w_b + (1 - beta) e_{b,1} (pre-update values)
    np.testing.assert_allclose(layer.context, [v0[0], 0.25 * v0[0] + 0.75 * v0[1]])


def test_insertion_eqs_5_6_and_edges() -> None:
    layer = _layer(K=1, a_T=1.0)  # every match is novel
    w0, e0 = np.array([0.0, 0.0]), np.array([1.0, 0.0])
    w1, e1 = np.array([1.0, 1.0]), np.array([0.0, 0.5])
    a = layer.add_neuron(np.stack([w0, e0]))
    b = layer.add_neuron(np.stack([w1, e1]))
    layer.add_edge(a, b)
    layer.context = np.array([[0.5, 0.5]])
    x = np.array([0.2, 0.4])
    winner, inserted, _ = layer.adapt(layer.match(x))
    assert inserted and winner == 2 and layer.n == 3
    np.testing.assert_allclose(layer.vectors(layer.row_of(winner)),
                               [0.5 * (x + w0), 0.5 * (np.array([0.5, 0.5]) + e0)])
    assert layer.regularity[layer.row_of(winner)] == 1.0
    # GWR: edge b-s replaced by N-b and N-s (age 0)
    assert b not in layer.adj[a]
    assert layer.adj[winner] == {a: 0, b: 0}
    # the context follows the new neuron (it represents the input)
    np.testing.assert_allclose(layer.context, [0.5 * (x + w0)])


def test_first_two_inputs_become_connected_neurons() -> None:
    layer = SOARIN(3, LayerParams(K=1))
    w1, _, ins1 = layer.step(np.array([0.1, 0.2, 0.3]))
    w2, _, ins2 = layer.step(np.array([0.3, 0.2, 0.1]))
    assert ins1 and ins2 and layer.n == 2 and layer.adj[w1] == {w2: 0}
    np.testing.assert_allclose(layer.weights, [[0.1, 0.2, 0.3], [0.3, 0.2, 0.1]])


def test_old_edges_and_isolated_neurons_are_pruned_and_ids_stay_stable() -> None:
    layer = _layer(K=0, alphas=(1.0,), max_age=2)
    ids = [layer.add_neuron(np.array([[v, v]])) for v in (0.0, 0.1, 0.9, 1.0)]
    layer.add_edge(ids[0], ids[1])
    layer.add_edge(ids[0], ids[2])
    layer.add_edge(ids[2], ids[3])
    # repeatedly match near neuron 0: b = 0, s = 1; edge 0-2 ages 1, 2, 3 > max_age -> removed
    for _ in range(3):
        layer.adapt(layer.match(np.array([0.0, 0.0])))
    assert ids[2] not in layer.adj[ids[0]]
    assert layer.n == 4  # neuron 2 keeps its edge to 3
    removed = layer.remove_neuron(ids[3])
    assert removed == [ids[3], ids[2]]  # 2 became isolated
    assert sorted(layer.ids.tolist()) == [ids[0], ids[1]]
    assert layer.weight(layer.row_of(ids[1]))[0] == pytest.approx(layer.weights[layer.row_of(ids[1])][0])
    assert layer.consistency_errors() == []
    with pytest.raises(ValueError, match="not alive"):
        layer.remove_neuron(ids[3])


def test_storage_grows_by_doubling_not_per_insertion() -> None:
    layer = SOARIN(4, LayerParams(K=2), capacity=4)
    caps = set()
    for i in range(100):
        layer.add_neuron(np.full((3, 4), i / 100))
        caps.add(layer.capacity)
    assert caps == {4, 8, 16, 32, 64, 128}
    assert layer.ids.tolist() == list(range(100))


def test_r1_threshold_tracks_habituated_activation_and_resets_lower() -> None:
    p = LayerParams(K=0, alphas=(1.0,), a_T=0.9, threshold_rule="r1", a_reset=0.8)
    layer = SOARIN(1, p)
    a = layer.add_neuron(np.array([[0.0]]))
    b = layer.add_neuron(np.array([[1.0]]))
    layer.add_edge(a, b)
    layer._r[:2] = 0.25
    x = np.array([0.5])  # T = 0.25 to both -> a = exp(-0.25) = 0.7788 < 0.9: novel -> insert
    w, ins, _ = layer.adapt(layer.match(x))
    assert ins and layer.rho == 0.8
    # a match (a_b = 1 at the new neuron, r = 1) keeps rho: (1 - 1) a + 1 * rho
    layer.adapt(layer.match(layer.weight(layer.row_of(w))))
    assert layer.rho == pytest.approx(0.8)
    # a habituated BMU pulls rho toward its activation, capped at a_T
    layer._r[layer.row_of(w)] = 0.5
    layer.adapt(layer.match(layer.weight(layer.row_of(w))))
    assert layer.rho == pytest.approx(min(0.9, 0.5 * 1.0 + 0.5 * 0.8))


def test_r2_second_chance_lets_habituated_bmu_absorb() -> None:
    p = LayerParams(K=0, alphas=(1.0,), a_T=0.9, threshold_rule="r2", margin=0.05)
    layer = SOARIN(1, p)
    a = layer.add_neuron(np.array([[0.0]]))
    b = layer.add_neuron(np.array([[1.0]]))
    layer.add_edge(a, b)
    layer._r[:2] = 0.1   # rho' - a_b = 0.1 * (0.9 - 0.7788) = 0.012 < margin -> update
    _, ins, _ = layer.adapt(layer.match(np.array([0.5])))
    assert not ins and layer.n == 2
    layer._r[:2] = 1.0   # 1.0 * 0.121 > 0.05 -> insert
    _, ins, _ = layer.adapt(layer.match(np.array([0.5])))
    assert ins and layer.n == 3


def test_gamma_gwr_preset_needs_habituation_to_insert() -> None:
    p = LayerParams.gamma_gwr(K=0, alphas=(1.0,), a_T=0.99, r_T=0.1)
    assert p.threshold_rule == "fixed" and p.use_regularity
    layer = SOARIN(1, p)
    layer.step(np.array([0.0]))
    layer.step(np.array([1.0]))
    # a far input cannot insert while the BMU is fresh (r = 1 >= r_T)
    _, _, ins = layer.step(np.array([0.45]))
    assert not ins and layer.n == 2 and layer.rho == 0.99


def test_frozen_step_changes_only_context() -> None:
    layer = SOARIN(2, LayerParams(K=2, a_T=0.999))
    rng = np.random.default_rng(0)
    for x in rng.random((30, 2)):
        layer.step(x)
    S, r, adj = layer._S.copy(), layer._r.copy(), {k: dict(v) for k, v in layer.adj.items()}
    n, rho = layer.n, layer.rho
    ctx = layer.context.copy()
    layer.step(rng.random(2), learn=False)
    assert np.array_equal(S, layer._S) and np.array_equal(r, layer._r)
    assert adj == layer.adj and n == layer.n and rho == layer.rho
    assert not np.array_equal(ctx, layer.context)


@pytest.mark.parametrize(
    ("kw", "match"),
    [({"beta": 1.5}, "beta"), ({"beta": -0.1}, "beta"), ({"K": -1}, "K"), ({"K": 1.5}, "K"),
     ({"a_T": float("nan")}, "a_T"), ({"kappa": 1.0}, "kappa"), ({"max_age": 0}, "max_age"),
     ({"threshold_rule": "magic"}, "threshold_rule"), ({"K": 1, "alphas": (1.0,)}, "alphas"),
     ({"K": 1, "alphas": (1.0, -1.0)}, "alphas"), ({"gamma_b": 2.0}, "gamma_b")],
)
def test_bad_layer_parameters_raise_naming_them(kw: dict, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        LayerParams(**kw)


def test_layer_param_dict_round_trip_and_unknown_keys() -> None:
    p = LayerParams(K=1, alphas=(0.7, 0.3), a_T=0.95)
    assert LayerParams.from_dict(p.to_dict()) == p
    with pytest.raises(ValueError, match="unknown layer parameter.*'bogus'"):
        LayerParams.from_dict({"bogus": 1})
    with pytest.raises(TypeError, match="beta must be a number"):
        LayerParams(beta="0.5")  # type: ignore[arg-type]


def test_step_rejects_bad_input() -> None:
    layer = SOARIN(3, LayerParams())
    with pytest.raises(ValueError, match="shape"):
        layer.step(np.zeros(4))
    with pytest.raises(ValueError, match="finite"):
        layer.step(np.array([0.0, np.nan, 0.0]))
    with pytest.raises(ValueError, match="vectors must have shape"):
        layer.add_neuron(np.zeros((2, 3)))


@pytest.mark.parametrize("distance", ["gamma", "cosine", "cosine-printed"])
def test_blocked_bmu_search_matches_brute_force_on_a_large_layer(distance: str) -> None:
    rng = np.random.default_rng(3)
    layer = SOARIN(5, LayerParams(K=2, distance=distance), capacity=2)
    V = rng.random((1500, 3, 5))   # > one block of rows
    for v in V:
        layer.add_neuron(v)
    layer.context = rng.random((2, 5))
    x = rng.random(5)
    m = layer.match(x)
    a = LayerParams(K=2).alpha
    Xq = np.vstack([x, layer.context])
    blockd = ((V - Xq[None]) ** 2).sum(axis=2)              # (n, 3)
    T = (blockd * a).sum(axis=1) / 5
    if distance != "gamma":
        cos = (V * Xq[None]).sum(axis=2) / (np.linalg.norm(V, axis=2) * np.linalg.norm(Xq, axis=1))
        S = cos.mean(axis=1) if distance == "cosine" else 1 - cos[:, 0] + cos[:, 1:].sum(axis=1)
        T = T * np.exp(-S)
    np.testing.assert_allclose(m.T, T, rtol=1e-9, atol=1e-12)
    order = np.argsort(T)
    assert (m.b, m.s) == (order[0], order[1])


def _screened_vs_exact(layer: SOARIN, x: np.ndarray) -> None:
    exact = layer.match(x, exact=True)
    fast = layer.match(x, exact=False)
    assert (fast.b, fast.s) == (exact.b, exact.s)
    # the full search's expanded form loses ~1e-16 of ||q||^2 + ||S_b||^2 (about 2 here)
    assert fast.T_b == pytest.approx(exact.T_b, rel=1e-9, abs=1e-14)
    assert fast.T[fast.s] == pytest.approx(exact.T[exact.s], rel=1e-9, abs=1e-14)
    np.testing.assert_allclose(fast.T, exact.T, rtol=1e-4, atol=1e-5)  # others: float32 grade


@pytest.mark.parametrize(("n", "dim", "K"), [(256, 5, 0), (1027, 64, 2), (2049, 3, 1), (1030, 8, 2)])
def test_float32_screened_search_equals_the_exact_search(n: int, dim: int, K: int) -> None:
    rng = np.random.default_rng(n)
    layer = SOARIN(dim, LayerParams(K=K), capacity=2)
    base = rng.random((K + 1, dim))
    for _ in range(n):  # a tight cluster: many near ties within float32 resolution
        layer.add_neuron(base + 1e-4 * rng.standard_normal((K + 1, dim)))
    for _ in range(15):
        layer.context = base[1:] + 1e-4 * rng.standard_normal((K, dim))
        _screened_vs_exact(layer, base[0] + 1e-4 * rng.standard_normal(dim))
        row = int(rng.integers(layer.n))   # exactly on a stored row, incl. the tail rows
        v = layer.vectors(row)
        layer.context = v[1:].copy()
        _screened_vs_exact(layer, v[0].copy())
        _screened_vs_exact(layer, layer.vectors(layer.n - 1 - int(rng.integers(3)))[0].copy())


def test_float32_screened_search_resolves_exact_ties_like_argmin() -> None:
    rng = np.random.default_rng(5)
    layer = SOARIN(4, LayerParams(K=1), capacity=2)
    V = rng.random((300, 2, 4))
    for v in V:
        layer.add_neuron(v)
    for _ in range(3):                      # duplicates of row 17 at higher rows
        layer.add_neuron(V[17])
    layer.context = V[17, 1:].copy()
    exact, fast = layer.match(V[17, 0], exact=True), layer.match(V[17, 0], exact=False)
    assert exact.b == 17 and (fast.b, fast.s) == (exact.b, exact.s) == (17, 300)


def test_float32_mirror_follows_learning_and_removals() -> None:
    rng = np.random.default_rng(2)
    layer = SOARIN(6, LayerParams(K=2, max_age=3, a_T=0.9999), capacity=2)
    for x in rng.random((600, 6)):
        layer.step(x)
    assert layer.n > 256 and not layer.consistency_errors()
    layer._S[3, 0] += 0.25                  # a row edited behind the mirror's back is reported
    assert "float32 search mirror differs from the rows" in layer.consistency_errors()


def test_screened_search_falls_back_to_float64_beyond_float32_range() -> None:
    layer = SOARIN(2, LayerParams(K=0), capacity=2)
    for v in np.linspace(0, 1, 300):
        layer.add_neuron(np.array([[v * 1e30, 0.0]]))
    x = np.array([0.5e30, 0.0])
    exact, fast = layer.match(x, exact=True), layer.match(x, exact=False)
    assert (fast.b, fast.s, fast.T_b) == (exact.b, exact.s, exact.T_b)
    np.testing.assert_array_equal(fast.T, exact.T)
