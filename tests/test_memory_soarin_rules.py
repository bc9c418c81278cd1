"""SOARIN rule defaults against docs/model.md, and the removal bookkeeping of small layers
(orphaned neighbours, the two-neuron floor), on layers built neuron by neuron."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np

from dmarm_gym.memory import DMARM
from dmarm_gym.memory.soarin import SOARIN, LayerParams

DOC = Path(__file__).resolve().parents[1] / "docs" / "model.md"


def _rule_fields() -> dict[str, object]:
    """The "New rule fields (SOARIN defaults)" sentence of docs/model.md, parsed."""
    text = DOC.read_text(encoding="utf-8").split("New rule fields (SOARIN defaults):", 1)[1].split("\n\n", 1)[0]
    out: dict[str, object] = {}
    for name, raw in re.findall(r"`(\w+)=([^`]+)`", text):
        out[name] = {"True": True, "False": False}.get(raw, raw.strip('"') if raw.startswith('"') else None)
        if out[name] is None:
            out[name] = int(raw)
    return out


def test_rule_field_defaults_are_the_documented_ones() -> None:
    doc = _rule_fields()
    assert set(doc) == {"context_rule", "context_source", "habituate_inserts", "habituate_first",
                        "edge_rule", "epoch_steps"}
    cfg = DMARM.default_config("soarin")
    for name, value in doc.items():
        assert getattr(LayerParams(), name) == value, name
        for layer in ("working", "episodic", "semantic"):
            assert cfg[layer][name] == value, (layer, name)


def _star(n_leaves: int) -> SOARIN:
    """Neuron 0 in the middle, leaves 1..n connected to it only; 0 idle, the leaves fresh."""
    layer = SOARIN(1, LayerParams(K=0, a_T=0.9, max_age=1000))
    for v in range(n_leaves + 1):
        layer.add_neuron(np.full((1, 1), float(v)))
    for leaf in range(1, n_leaves + 1):
        layer.add_edge(0, leaf)
    layer.clock = 10
    layer.extra("last_win")[:] = 10.0
    layer.extra("last_win")[0] = 0.0
    return layer


def _edges(layer: SOARIN) -> set[tuple[int, int]]:
    return {(a, b) for a, b, _ in layer.edges()}


def test_removal_takes_orphans_but_a_layer_keeps_two_connected_neurons() -> None:
    # 0 - 1, 0 - 2: removing 0 leaves 1 and 2 without edges and only two neurons: the pair is
    # re-connected instead of removed
    layer = _star(2)
    assert layer.prune_idle(max_idle=5) == [0]
    assert sorted(layer.ids.tolist()) == [1, 2] and _edges(layer) == {(1, 2)}
    assert layer.consistency_errors() == []
    # three leaves: the first orphan looked at (the last neighbour, 3) goes while three
    # neurons are left, the next one (2) is re-connected to the other survivor
    layer = _star(3)
    assert layer.prune_idle(max_idle=5) == [0, 3]
    assert sorted(layer.ids.tolist()) == [1, 2] and _edges(layer) == {(1, 2)}
    # a protected orphan is neither removed nor looked at: the others go down to the floor
    layer = _star(3)
    assert layer.prune_idle(max_idle=5, protect=(3,)) == [0, 2]
    assert sorted(layer.ids.tolist()) == [1, 3] and _edges(layer) == {(1, 3)}
    assert layer.consistency_errors() == []


def test_idle_removal_boundaries() -> None:
    # last firing exactly max_idle steps ago is not idle yet; one more step is
    layer = _star(2)
    layer.extra("last_win")[0] = 5.0
    assert layer.prune_idle(max_idle=5) == []
    layer.extra("last_win")[0] = 4.0
    assert layer.prune_idle(max_idle=5) == [0]
    # a two-neuron layer is never pruned; without any limit nothing is checked
    pair = SOARIN(1, LayerParams(K=0, a_T=0.9))
    pair.add_neuron(np.zeros((1, 1)))
    pair.add_neuron(np.ones((1, 1)))
    pair.clock = 100
    assert pair.prune_idle(max_idle=1) == [] and pair.n == 2
    assert _star(2).prune_idle() == []            # params.max_idle None, no probation
