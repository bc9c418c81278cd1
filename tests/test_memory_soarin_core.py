"""LayerParams checks not pinned elsewhere (each with its message), at their edges, and the
input magnitude limit of SOARIN layers."""

from __future__ import annotations

import numpy as np
import pytest

from dmarm_gym.memory.soarin import MAX_ABS_INPUT, LayerParams, check_input_range


@pytest.mark.parametrize(("kw", "exc", "match"), [
    ({"max_neurons": 2}, ValueError, r"max_neurons must be None or an integer >= 3, got 2"),
    ({"max_neurons": True}, ValueError, "max_neurons"), ({"max_neurons": 3.0}, ValueError, "max_neurons"),
    ({"max_idle": 0}, ValueError, r"max_idle must be None or an integer >= 1, got 0"),
    ({"max_idle": True}, ValueError, "max_idle"), ({"max_idle": 2.0}, ValueError, "max_idle"),
    ({"context_rule": "merge"}, ValueError, r"context_rule must be one of \('printed', 'gamma'\)"),
    ({"edge_rule": "knn"}, ValueError, r"edge_rule must be one of \('bmu', 'gwr'\)"),
    ({"habituate_inserts": 1}, TypeError, "habituate_inserts must be a bool, got int"),
    ({"habituate_first": None}, TypeError, "habituate_first must be a bool, got NoneType"),
    ({"context_source": "best"}, ValueError, "context_source must be 'winner' or 'bmu', got 'best'"),
    ({"epoch_steps": -1}, ValueError, r"epoch_steps must be an integer >= 0, got -1"),
    ({"epoch_steps": True}, ValueError, "epoch_steps"), ({"epoch_steps": 1.0}, ValueError, "epoch_steps"),
    ({"distance": "euclid"}, ValueError, "distance must be one of"),
    ({"threshold_rule": "r3"}, ValueError, "threshold_rule must be one of"),
])
def test_each_layer_parameter_check(kw: dict, exc: type, match: str) -> None:
    with pytest.raises(exc, match=match):
        LayerParams(**kw)


def test_layer_parameters_at_their_edges() -> None:
    p = LayerParams(max_neurons=3, max_idle=1, epoch_steps=0, habituate_inserts=np.bool_(True),
                    habituate_first=False, context_source="bmu", context_rule="printed", edge_rule="gwr")
    assert (p.max_neurons, p.max_idle, p.epoch_steps, p.context_source) == (3, 1, 0, "bmu")
    assert LayerParams(max_neurons=None, max_idle=None, epoch_steps=np.int64(5)).epoch_steps == 5


def test_input_magnitude_limit() -> None:
    check_input_range(np.array([MAX_ABS_INPUT, -MAX_ABS_INPUT]))          # at the limit: fine
    check_input_range(np.zeros(0))
    with pytest.raises(ValueError, match=r"y has entries of magnitude up to 2e\+12, beyond 1e\+12"):
        check_input_range(np.array([0.0, -2e12]), name="y")
    with pytest.raises(ValueError, match="x must be finite"):
        check_input_range(np.array([np.inf]))
    assert MAX_ABS_INPUT == 1e12


def test_nbytes_adds_28_bytes_per_id_and_link_count() -> None:
    import sys

    from dmarm_gym.memory.soarin import SOARIN

    layer = SOARIN(2, LayerParams(K=0, a_T=0.0, threshold_rule="fixed"), capacity=4, temporal=True)
    ids = [layer.add_neuron(np.full((1, 2), float(i))) for i in range(3)]
    layer.link(ids[0], ids[1])
    layer.link(ids[0], ids[2])
    layer.link(ids[1], ids[2])

    def containers() -> int:
        c = sum(sys.getsizeof(d) for d in (layer._row, layer.adj, layer.t_out, layer.t_in))
        return c + sum(sys.getsizeof(v) for d in (layer.adj, layer.t_out, layer.t_in) for v in d.values())

    arrays = sum(a.nbytes for a in (layer._S, layer._S32, layer._bn, layer._sq, layer._r, layer._ids))
    arrays += sum(a.nbytes for a, _ in layer._extras.values())
    # 3 neuron ids and 3 link counts: 6 int objects of 28 bytes
    assert layer.nbytes() == arrays + containers() + 28 * 6
