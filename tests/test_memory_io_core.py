"""Map-file checks of memory/io.py not pinned elsewhere, each on a crafted bad file (a saved map
with one member or header field changed), plus a map larger than the layers' initial capacity."""

from __future__ import annotations

import json
import zipfile
from pathlib import Path

import numpy as np
import pytest
from map_files import read_map_arrays as _arrays
from map_files import write_map_arrays as _write

from dmarm_gym.errors import MapFormatError
from dmarm_gym.memory import DMARM
from dmarm_gym.memory.io import clean_stale_temp_files


@pytest.fixture(scope="module")
def saved(tmp_path_factory) -> Path:
    rng = np.random.default_rng(5)
    mem = DMARM(3, labels=["a", "b"], seed=1)
    for t in range(40):
        mem.step(rng.random(3), label="a" if t % 10 == 0 else None, pose=(0.1 * t, 0.0))
    path = tmp_path_factory.mktemp("maps") / "m.npz"
    mem.save(path)
    return path




def _edited(saved: Path, tmp_path: Path, change) -> Path:
    header, arrays = _arrays(saved)
    header = change(header, arrays)
    return _write(tmp_path / "edited.npz", header, arrays)


def _header(key, value):
    def change(h, a):
        h[key] = value
        return h
    return change


def _layer(name, key, value):
    def change(h, a):
        h["layers"][name][key] = value
        return h
    return change


def _array(key, fn):
    def change(h, a):
        a[key] = fn(a[key])
        return h
    return change


def _drop(key):
    def change(h, a):
        del a[key]
        return h
    return change


def _add(key, value):
    def change(h, a):
        a[key] = value
        return h
    return change


def _no_header(h, a):
    return None


def _int_header(h, a):
    return np.array(7)


def _no_rng(h, a):
    del h["rng"]
    return h


def _edges_of_missing(a):
    a = a.copy()
    a[0, 0] = 10**6
    return a


def _tlink_twice(a):
    return np.concatenate([a, a[:1]])


def _tlink_count(a):
    a = a.copy()
    a[0, 2] = 0
    return a


def _too_many_edges(a):
    return np.concatenate([a] * 200)


@pytest.mark.parametrize(("change", "match"), [
    (_no_header, "not a dmarm.* file \\(no header\\)"),
    (_int_header, "corrupt header: expected a JSON string"),
    (_header("labels", "ab"), "labels must be a list of at most"),
    (_header("config", {"bogus": 1}), "corrupt or incomplete header: config: unknown config key"),
    (_header("labels", [1, 2]), "corrupt or incomplete header"),
    (_header("meta", [1]), "corrupt header: meta must be an object, got list"),
    (_no_rng, "corrupt or incomplete .* file: KeyError"),
    (_layer("episodic", "rho", "high"), "corrupt header: layers.episodic.rho must be a number, got 'high'"),
    (_layer("episodic", "rho", True), "layers.episodic.rho must be a number"),
    (_layer("working", "adj_order", "1,2"), "corrupt header: layers.working.adj_order must be a list of neuron ids"),
    (_layer("working", "adj_order", [True]), "adj_order must be a list"),
    (_layer("working", "adj_order", [0]), "working.adj_order: edge table does not match the neurons"),
    (_add("foo", np.zeros(2)), r"unexpected array\(s\) \['foo'\]"),
    (_drop("working__S"), "corrupt or incomplete file: missing array 'working__S'"),
    (_array("working__ids", lambda a: a.astype(np.float64)), "working.ids: expected int64, got float64"),
    (_array("working__S", lambda a: a.astype(np.float32)), "working.S: expected float64, got float32"),
    (_array("working__S", lambda a: a[1:]), "working.S: expected shape"),
    (_array("working__S", np.asfortranarray), "Fortran-ordered arrays are not written"),
    (_array("episodic__edges", _too_many_edges), "episodic.edges: .* rows for .* neurons \\(at most"),
    (_array("episodic__edges", _edges_of_missing), "episodic.edges: edge 1000000-.* references a missing neuron"),
    (_array("episodic__tlinks", _tlink_twice), "episodic.tlinks: temporal link .* appears twice"),
    (_array("episodic__tlinks", _tlink_count), r"episodic.tlinks: temporal link .* has count 0 \(must be >= 1\)"),
])
def test_each_loader_check_on_a_crafted_file(saved: Path, tmp_path: Path, change, match: str) -> None:
    bad = _edited(saved, tmp_path, change)
    with pytest.raises(MapFormatError, match=match):
        DMARM.load(bad)


def test_the_unedited_copy_loads(saved: Path, tmp_path: Path) -> None:
    mem = DMARM.load(_edited(saved, tmp_path, lambda h, a: h))
    assert mem.n_neurons == DMARM.load(saved).n_neurons and mem.consistency_errors() == []


def test_object_arrays_are_refused(saved: Path, tmp_path: Path) -> None:
    header, arrays = _arrays(saved)
    arrays["working__r"] = np.array([None] * len(arrays["working__r"]), dtype=object)
    path = tmp_path / "obj.npz"
    np.savez(path, header=np.array(json.dumps(header)), **arrays)
    with pytest.raises(MapFormatError, match="object arrays are not allowed"):
        DMARM.load(path)


def _rezip(saved: Path, path: Path, edit) -> Path:
    with zipfile.ZipFile(saved) as src, zipfile.ZipFile(path, "w") as dst:
        for info in src.infolist():
            edit(dst, info, src.read(info))
    return path


def test_duplicate_members_and_unsupported_compression(saved: Path, tmp_path: Path) -> None:
    def twice(dst, info, data):
        dst.writestr(info, data)
        if info.filename == "header.npy":
            dst.writestr(info.filename, data)

    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")                       # zipfile warns about the duplicate
        dup = _rezip(saved, tmp_path / "dup.npz", twice)
    with pytest.raises(MapFormatError, match="zip member 'header.npy' appears twice"):
        DMARM.load(dup)

    def bz2(dst, info, data):
        dst.writestr(info.filename, data, compress_type=zipfile.ZIP_BZIP2 if info.filename == "working__S.npy"
                     else zipfile.ZIP_STORED)

    with pytest.raises(MapFormatError, match="zip member 'working__S.npy' uses an unsupported compression"):
        DMARM.load(_rezip(saved, tmp_path / "bz2.npz", bz2))


def test_unsupported_npy_version(saved: Path, tmp_path: Path) -> None:
    def v3(dst, info, data):
        if info.filename == "working__r.npy":
            data = data[:6] + b"\x03\x00" + data[8:]
        dst.writestr(info.filename, data)

    with pytest.raises(MapFormatError, match=r"working__r: unsupported .npy version \(3, 0\)"):
        DMARM.load(_rezip(saved, tmp_path / "v3.npz", v3))


def test_max_bytes_counts_the_arrays_too(saved: Path) -> None:
    with pytest.raises(MapFormatError, match="would need about"):
        DMARM.load(saved, max_bytes=1)
    # the smallest cap that loads; just below it, the buffer estimate passes but the arrays do not
    lo, hi = 1, 1 << 30
    while lo < hi:
        mid = (lo + hi) // 2
        try:
            DMARM.load(saved, max_bytes=mid)
            hi = mid
        except MapFormatError:
            lo = mid + 1
    with pytest.raises(MapFormatError, match="the map's arrays take .* more than max_bytes"):
        DMARM.load(saved, max_bytes=lo - 1)


def test_a_map_larger_than_the_initial_capacity_round_trips(tmp_path: Path) -> None:
    mem = DMARM(2, config={"capacity": 2}, seed=0)
    for t in range(9):
        mem.step([0.4 * t, 0.0])
    assert mem.wm.n > 2                               # the working layer outgrew its 2 initial rows
    mem.save(tmp_path / "big.npz")
    back = DMARM.load(tmp_path / "big.npz")
    assert back.n_neurons == mem.n_neurons and back.consistency_errors() == []
    np.testing.assert_array_equal(back.wm.weights, mem.wm.weights)


def test_clean_stale_temp_files(tmp_path: Path) -> None:
    import os
    import subprocess
    import sys

    dead = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"], capture_output=True,
                          text=True, check=True)
    dead_pid = int(dead.stdout)
    names = {"mine": f".m.npz.dmarm-tmp-{os.getpid()}-0123abcd", "dead": f".m.npz.dmarm-tmp-{dead_pid}-89abcdef",
             "init": ".m.npz.dmarm-tmp-1-00000000", "other": "m.npz", "legacy_new": ".dmarm-abcd1234.tmp",
             "legacy_old": ".dmarm-0000aaaa.tmp", "bad_hex": f".m.npz.dmarm-tmp-{dead_pid}-XYZ"}
    for n in names.values():
        (tmp_path / n).write_bytes(b"x")
    os.utime(tmp_path / names["legacy_old"], (0, 0))
    removed = clean_stale_temp_files(tmp_path)
    assert sorted(Path(p).name for p in removed) == sorted([names["dead"], names["legacy_old"]])
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(
        names[k] for k in ("mine", "init", "other", "legacy_new", "bad_hex"))
    assert clean_stale_temp_files(tmp_path / "missing") == []
