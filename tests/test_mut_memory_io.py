"""Checks of ``memory/io.py`` found missing by mutation samples (``tools/mutation.py``)."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest
from map_files import read_map_arrays, write_map_arrays

from dmarm_gym.errors import MapFormatError
from dmarm_gym.memory import DMARM


def test_saving_onto_a_directory_names_the_path(tmp_path: Path) -> None:
    # os.replace onto a directory fails too, but with the temp file's name: the save names the
    # target and the reason before writing anything
    (tmp_path / "d").mkdir()
    with pytest.raises(IsADirectoryError, match=r"cannot save the map to '.*d': it is a directory"):
        DMARM(3, seed=0).save(os.fspath(tmp_path / "d"))
    assert os.listdir(tmp_path) == ["d"]
    assert os.listdir(tmp_path / "d") == []


@pytest.fixture(scope="module")
def saved(tmp_path_factory) -> Path:
    rng = np.random.default_rng(5)
    mem = DMARM(3, labels=["a", "b"], seed=1)
    for t in range(30):
        mem.step(rng.random(3), label="a" if t % 10 == 0 else None, pose=(0.1 * t, 0.0))
    path = tmp_path_factory.mktemp("maps") / "m.npz"
    mem.save(path)
    return path


@pytest.mark.parametrize("key, dtype", [
    ("working__S", np.complex128),     # not castable to float64 without loss, and not float64
    ("episodic__r", np.dtype("<U4")),
    ("semantic__context", np.int64),
    ("working__r", np.float16),
])
def test_float_arrays_must_be_exactly_float64(saved: Path, tmp_path: Path, key: str, dtype) -> None:
    header, arrays = read_map_arrays(saved)
    arrays[key] = arrays[key].astype(dtype)
    bad = write_map_arrays(tmp_path / "bad.npz", header, arrays)
    layer, field = key.split("__")
    with pytest.raises(MapFormatError, match=rf"{layer}\.{field}: expected float64, got {np.dtype(dtype)}"):
        DMARM.load(bad)


@pytest.mark.parametrize("key, dtype", [("working__ids", np.uint64), ("episodic__edges", np.complex128),
                                        ("episodic__tlinks", np.int32)])
def test_integer_arrays_must_be_exactly_int64(saved: Path, tmp_path: Path, key: str, dtype) -> None:
    header, arrays = read_map_arrays(saved)
    arrays[key] = arrays[key].astype(dtype)
    bad = write_map_arrays(tmp_path / "bad.npz", header, arrays)
    layer, field = key.split("__")
    with pytest.raises(MapFormatError, match=rf"{layer}\.{field}: expected int64, got {np.dtype(dtype)}"):
        DMARM.load(bad)


def _two_episodic_neurons(tmp_path: Path) -> tuple[dict, dict, list[int]]:
    """The arrays of a saved map with 2 episodic neurons (one input, six steps) and their ids."""
    mem = DMARM(3, seed=0)
    for _ in range(6):
        mem.step(np.full(3, 0.5), pose=(0.0, 0.0))
    assert mem.n_neurons["episodic"] == 2
    path = tmp_path / "m.npz"
    mem.save(path)
    header, arrays = read_map_arrays(path)
    return header, arrays, arrays["episodic__ids"].tolist()


def test_temporal_links_may_include_self_links_up_to_n_squared(tmp_path: Path) -> None:
    # the same episodic neuron winning twice in a row links it to itself, so a layer of n
    # neurons can hold n * n temporal links (edges: at most n * (n - 1), no self-edges)
    header, arrays, ids = _two_episodic_neurons(tmp_path)
    arrays["episodic__tlinks"] = np.array([[a, b, 1] for a in ids for b in ids], dtype=np.int64)
    full = write_map_arrays(tmp_path / "full.npz", header, arrays)
    loaded = DMARM.load(full)
    assert sorted(loaded.em.temporal_links()) == sorted((a, b, 1) for a in ids for b in ids)
    arrays["episodic__tlinks"] = np.concatenate([arrays["episodic__tlinks"], [[ids[0], ids[1], 1]]])
    over = write_map_arrays(tmp_path / "over.npz", header, arrays)
    with pytest.raises(MapFormatError, match=r"episodic.tlinks: 5 rows for 2 neurons \(at most 4\)"):
        DMARM.load(over)


def test_edges_are_limited_to_n_times_n_minus_1_rows(tmp_path: Path) -> None:
    header, arrays, ids = _two_episodic_neurons(tmp_path)
    # 2 neurons: at most 2 * 1 = 2 edge rows (n * n = 4 would be the temporal links' limit)
    arrays["episodic__edges"] = np.array([[ids[0], ids[1], 0]] * 3, dtype=np.int64)
    over = write_map_arrays(tmp_path / "over.npz", header, arrays)
    with pytest.raises(MapFormatError, match=r"episodic.edges: 3 rows for 2 neurons \(at most 2\)"):
        DMARM.load(over)
