"""Save/load of a DM-ARM memory: exact continuation, format validation, atomic writes."""

from __future__ import annotations

import json
import os
import zipfile
from pathlib import Path

import numpy as np
import pytest

from dmarm_gym.memory import DMARM, FORMAT_NAME
from dmarm_gym.memory.streams import PLACES, route_arrays


@pytest.fixture(scope="module")
def data():
    return route_arrays(2, 16, seed=1)


def _trained(data) -> DMARM:
    X, L, P, _ = data
    mem = DMARM(16, labels=PLACES, seed=11)
    mem.partial_fit(X[:500], labels=[lab if i % 25 == 0 else None for i, lab in enumerate(L[:500])],
                    poses=P[:500])
    mem.replay()
    mem.partial_fit(X[500:600], poses=P[500:600])  # mid-traverse: non-trivial contexts
    return mem


def _run(mem: DMARM, data) -> list[tuple]:
    X, L, P, _ = data
    out = []
    for i in range(600, 900):
        r = mem.step(X[i], label=L[i] if i % 30 == 0 else None, pose=P[i])
        out.append((r.wm_bmu, r.em_bmu, r.sm_bmu, r.wm_activation, r.em_activation,
                    r.sm_activation, r.label, r.confidence, r.quantisation_error))
    mem.replay()
    out.append(mem.n_neurons)
    out.append(mem.em.weights.tobytes())
    out.append(mem.sm.weights.tobytes())
    return out


def test_round_trip_continues_identically(tmp_path: Path, data) -> None:
    mem = _trained(data)
    path = tmp_path / "mem.npz"
    mem.save(path)
    loaded = DMARM.load(path)
    assert loaded.n_neurons == mem.n_neurons and loaded.labels == mem.labels
    assert loaded.config == mem.config and loaded.variant == mem.variant
    for a, b in zip((mem.wm, mem.em, mem.sm), (loaded.wm, loaded.em, loaded.sm), strict=True):
        assert a.rho == b.rho and a.prev_id == b.prev_id and a.next_id == b.next_id
        np.testing.assert_array_equal(a.context, b.context)
        assert b.consistency_errors() == []
    assert _run(loaded, data) == _run(mem, data)   # includes replay (uses the RNG)
    assert sorted(os.listdir(tmp_path)) == ["mem.npz"]  # no temp file left


def test_empty_memory_round_trip(tmp_path: Path) -> None:
    mem = DMARM(3, labels=("x",), variant="gamma-gwr", seed=0)
    mem.save(tmp_path / "e.npz")
    m2 = DMARM.load(tmp_path / "e.npz")
    assert m2.n_neurons == {"working": 0, "episodic": 0, "semantic": 0}
    assert m2.variant == "gamma-gwr"
    r = m2.step(np.zeros(3), label="x")
    assert r.em_inserted


def test_corrupt_file_raises_value_error(tmp_path: Path, data) -> None:
    p = tmp_path / "bad.npz"
    p.write_bytes(b"not a zip at all" * 10)
    with pytest.raises(ValueError, match="not a readable dmarm-gym-memory file"):
        DMARM.load(p)
    good = tmp_path / "good.npz"
    _trained(data).save(good)
    raw = good.read_bytes()
    p.write_bytes(raw[: len(raw) // 2])   # truncated
    with pytest.raises(ValueError, match="dmarm-gym-memory"):
        DMARM.load(p)


def test_foreign_file_and_wrong_version(tmp_path: Path) -> None:
    p = tmp_path / "foreign.npz"
    np.savez(p, weights=np.zeros(3))
    with pytest.raises(ValueError, match="not a dmarm-gym-memory file"):
        DMARM.load(p)
    np.savez(p, header=np.array(json.dumps({"format": "something-else", "version": 1})))
    with pytest.raises(ValueError, match="format='something-else'"):
        DMARM.load(p)
    np.savez(p, header=np.array(json.dumps({"format": FORMAT_NAME, "version": 99})))
    with pytest.raises(ValueError, match="unsupported dmarm-gym-memory version 99"):
        DMARM.load(p)
    np.savez(p, header=np.array("{broken json"))
    with pytest.raises(ValueError, match="corrupt header"):
        DMARM.load(p)


def test_shape_mismatch_is_rejected(tmp_path: Path, data) -> None:
    path = tmp_path / "m.npz"
    _trained(data).save(path)
    with np.load(path) as z:
        arrays = {k: z[k] for k in z.files}
    arrays["episodic__S"] = arrays["episodic__S"][:, :-1]
    np.savez(tmp_path / "s.npz", **arrays)
    with pytest.raises(ValueError, match="episodic.S: expected shape"):
        DMARM.load(tmp_path / "s.npz")
    with np.load(path) as z:
        arrays = {k: z[k] for k in z.files}
    del arrays["semantic__r"]
    np.savez(tmp_path / "k.npz", **arrays)
    with pytest.raises(ValueError, match="corrupt or incomplete"):
        DMARM.load(tmp_path / "k.npz")
    with np.load(path) as z:
        arrays = {k: z[k] for k in z.files}
    arrays["working__S"] = arrays["working__S"].copy()
    arrays["working__S"][0, 0] = np.nan
    np.savez(tmp_path / "n.npz", **arrays)
    with pytest.raises(ValueError, match="non-finite"):
        DMARM.load(tmp_path / "n.npz")


def test_failed_save_leaves_existing_file_untouched(tmp_path: Path, data, monkeypatch) -> None:
    path = tmp_path / "mem.npz"
    mem = _trained(data)
    mem.save(path)
    before = path.read_bytes()
    mem.step(np.full(16, 0.5))

    def boom(*args, **kwargs):
        raise OSError("disk full")

    monkeypatch.setattr(np, "savez", boom)
    with pytest.raises(OSError, match="disk full"):
        mem.save(path)
    assert path.read_bytes() == before
    assert sorted(os.listdir(tmp_path)) == ["mem.npz"]
    monkeypatch.undo()
    assert zipfile.is_zipfile(path) and DMARM.load(path).n_neurons == _trained(data).n_neurons


def test_missing_file_raises_file_not_found(tmp_path: Path) -> None:
    with pytest.raises(FileNotFoundError):
        DMARM.load(tmp_path / "nope.npz")


@pytest.mark.parametrize("umask", [0o022, 0o077])
def test_saved_file_gets_normal_permissions(tmp_path: Path, umask: int) -> None:
    mem = DMARM(4, labels=("a",), seed=0)
    mem.step(np.full(4, 0.5), label="a")
    old = os.umask(umask)
    try:
        mem.save(tmp_path / "m.npz")
    finally:
        os.umask(old)
    assert (tmp_path / "m.npz").stat().st_mode & 0o777 == 0o666 & ~umask  # not mkstemp's 0600


def test_file_without_rest_counters_loads_but_missing_locations_do_not(tmp_path: Path, data) -> None:
    mem = _trained(data)
    mem.save(tmp_path / "m.npz")
    with np.load(tmp_path / "m.npz") as z:
        arrays = {k: z[k] for k in z.files}
    old = {k: v for k, v in arrays.items() if k not in ("episodic__x_fired", "episodic__x_active_rests")}
    np.savez(tmp_path / "old.npz", **old)   # a file written before the rest counters existed
    loaded = DMARM.load(tmp_path / "old.npz")
    assert loaded.n_neurons == mem.n_neurons and np.all(loaded.em.extra("fired") == 0.0)
    del old["episodic__x_loc"]
    np.savez(tmp_path / "bad.npz", **old)
    with pytest.raises(ValueError, match="corrupt or incomplete"):
        DMARM.load(tmp_path / "bad.npz")
