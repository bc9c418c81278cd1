"""DMARM's remaining config checks at their edges, input and ``learn`` checks, the health check
on corrupted per-neuron data, and ``end_epoch`` (small maps, no slow streams)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from dmarm_gym.memory import DMARM


@pytest.mark.parametrize(("config", "match"), [
    ({"readout": "bogus"}, r"config\['readout'\] must be one of"),
    ({"replay_budget": 0}, r"config\['replay_budget'\] must be None or an integer >= 1"),
    ({"replay_budget": True}, "replay_budget"), ({"replay_budget": 1.5}, "replay_budget"),
    ({"location_mismatch": 0.0}, r"config\['location_mismatch'\] must be None or a number > 0"),
    ({"location_mismatch": -1.0}, "location_mismatch"), ({"location_mismatch": math.nan}, "location_mismatch"),
    ({"location_mismatch": math.inf}, "location_mismatch"), ({"location_mismatch": True}, "location_mismatch"),
    ({"location_mismatch": "1"}, "location_mismatch"),
    ({"heading_mismatch": 0.0}, r"config\['heading_mismatch'\] must be None or degrees in \(0, 180\)"),
    ({"heading_mismatch": 180.0}, "heading_mismatch"), ({"heading_mismatch": True}, "heading_mismatch"),
    ({"heading_mismatch": "90"}, "heading_mismatch"), ({"heading_mismatch": -5}, "heading_mismatch"),
])
def test_more_dmarm_config_checks(config: dict, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        DMARM(2, config=config)


def test_those_settings_at_their_edges_are_accepted() -> None:
    m = DMARM(2, config={"replay_budget": 1, "location_mismatch": 1e-9, "heading_mismatch": 179.9})
    assert (m.config["replay_budget"], m.config["location_mismatch"], m.config["heading_mismatch"]) == \
        (1, 1e-9, 179.9)
    m = DMARM(2, config={"replay_budget": None, "location_mismatch": None, "heading_mismatch": 0.1,
                         "readout": DMARM.default_config()["readout"]})
    assert m.config["replay_budget"] is None and m.config["heading_mismatch"] == 0.1
    assert DMARM(2, config={"location_mismatch": np.float32(0.5), "heading_mismatch": np.int64(30)}) \
        .config["heading_mismatch"] == 30


def test_inputs_that_are_not_real_arrays_are_type_errors() -> None:
    m = DMARM(2)
    for bad, match in (([[1.0, 2.0], [3.0]], "must be"), ("ab", "must be"), (None, "must be"),
                       ([1 + 2j, 0j], "real numbers")):
        with pytest.raises(TypeError, match=match):
            m.step(bad)
    assert m.n_steps == 0


def test_learn_accepts_numpy_bools_only() -> None:
    m = DMARM(2, seed=0)
    m.step([0.0, 0.0])
    n = dict(m.n_neurons)
    m.step([1.0, 1.0], learn=np.bool_(False))                 # frozen: no new neuron
    assert m.n_neurons == n
    m.step([1.0, 1.0], learn=np.bool_(True))
    assert m.n_neurons["working"] == n["working"] + 1
    for bad in (1, 0, None, "yes"):
        with pytest.raises(TypeError, match=f"learn must be a bool, got {type(bad).__name__}"):
            m.step([1.0, 1.0], learn=bad)


@pytest.mark.parametrize(("layer", "key"), [("em", "loc_n"), ("em", "fired"), ("em", "active_rests"),
                                            ("sm", "votes")])
@pytest.mark.parametrize("value", [-1.0, math.nan])
def test_health_check_names_negative_or_nan_per_neuron_data(layer: str, key: str, value: float) -> None:
    m = DMARM(2, labels=["a"], seed=0)
    for t in range(3):
        m.step([0.1 * t, 0.0], label="a", pose=(float(t), 0.0))
    assert m.consistency_errors() == []
    a = getattr(m, layer).extra(key)
    a.flat[0] = value
    name = "episodic" if layer == "em" else "semantic"
    errors = m.consistency_errors()
    assert f"{name}: x_{key} has negative or NaN values" in errors
    if value == -1.0:                                   # NaN is also a non-finite value of the layer
        assert len(errors) == 1


@pytest.mark.parametrize("bad", [-1, True, 1.0])
def test_health_check_names_a_bad_step_count(bad) -> None:
    m = DMARM(2)
    m.step([0.0, 0.0])
    m.n_steps = bad
    assert m.consistency_errors() == [f"n_steps must be an integer >= 0, got {bad!r}"]


def test_end_epoch_reports_every_layer() -> None:
    m = DMARM(2)
    m.step([0.0, 0.0])
    assert m.end_epoch() == {"working": [], "episodic": [], "semantic": []}   # soarin edges: nothing to do
    g = DMARM(2, variant="gamma-gwr")
    for t in range(4):
        g.step([0.3 * t, 0.0])
    out = g.end_epoch()
    assert set(out) == {"working", "episodic", "semantic"} and all(isinstance(v, list) for v in out.values())
