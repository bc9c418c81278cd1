"""Hostile input to the memory and hostile map files (issue 14, items 1-3, 6, 7).

Every test here failed on main ``fbe7547``: huge inputs poisoned the memory, map files were
decompressed before any check, bad contents with valid checksums loaded, temp files of killed
saves stayed behind, and complex/string input or ``learn="no"`` were accepted.
"""

from __future__ import annotations

import io
import json
import os
import signal
import subprocess
import sys
import textwrap
import tracemalloc
import zipfile
from pathlib import Path

import numpy as np
import pytest
from map_files import read_map_arrays as _arrays
from map_files import write_map_arrays as _write

from dmarm_gym.errors import MapFormatError
from dmarm_gym.memory import DMARM
from dmarm_gym.memory.streams import PLACES, route_arrays


@pytest.fixture(scope="module")
def saved(tmp_path_factory) -> Path:
    X, L, P, _ = route_arrays(1, 8, seed=2)
    mem = DMARM(8, labels=PLACES, seed=3)
    mem.partial_fit(X[:300], labels=[lab if i % 20 == 0 else None for i, lab in enumerate(L[:300])],
                    poses=P[:300])
    mem.replay()
    path = tmp_path_factory.mktemp("maps") / "m.npz"
    mem.save(path)
    return path




# ------------------------------------------------------------------ item 1: huge finite inputs
@pytest.mark.parametrize("value", [1e154, 1e200, 1e13, -1e20])
def test_huge_finite_input_is_rejected_before_any_change(value: float) -> None:
    mem = DMARM(input_dim=4, seed=0)
    mem.step(np.full(4, 0.5))
    before = (mem.n_neurons, mem.em.weights.copy(), mem.n_steps, mem.wm.rho)
    x = np.full(4, 0.5)
    x[2] = value
    with pytest.raises(ValueError, match=r"x has entries of magnitude .* beyond 1e\+12"):
        mem.step(x)
    with pytest.raises(ValueError, match="X has entries of magnitude"):
        mem.partial_fit(np.stack([np.full(4, 0.5), x]))
    assert (mem.n_neurons, mem.n_steps, mem.wm.rho) == (before[0], before[2], before[3])
    np.testing.assert_array_equal(mem.em.weights, before[1])
    r = mem.step(np.full(4, 0.9))  # still learns normally
    assert np.isfinite(r.quantisation_error) and mem.consistency_errors() == []


def test_health_check_flags_poisoned_weights_and_thresholds() -> None:
    mem = DMARM(input_dim=4, seed=0)
    for v in (0.1, 0.9, 0.5):
        mem.step(np.full(4, v))
    assert mem.consistency_errors() == []
    mem.em._S[0, :4] = 1e154   # what two 1e154 inputs used to leave behind
    mem.em._set_norms(0)
    errs = mem.consistency_errors()
    assert any(e.startswith("episodic: S (weights/contexts)") for e in errs), errs
    mem2 = DMARM(input_dim=4, seed=0)
    mem2.step(np.full(4, 0.2))
    mem2.sm.rho = float("nan")
    assert any("semantic: rho (activation threshold)" in e for e in mem2.consistency_errors())
    mem2.sm.rho = 7.5
    assert any("semantic: rho (activation threshold) must be in [0, 1], got 7.5" in e
               for e in mem2.consistency_errors())


# ------------------------------------------------------------------ item 7 (memory part): types
@pytest.mark.parametrize("x", [[1 + 2j] * 4, np.full(4, 0.5 + 0j), ["0.1", "0.2", "0.3", "0.4"],
                               np.array([0.1, 0.2, 0.3, 0.4], dtype=object)])
def test_step_rejects_complex_string_and_object_input(x) -> None:
    mem = DMARM(input_dim=4, seed=0)
    with pytest.raises(TypeError, match=r"x must be an array of 4 floats \(real numbers\)"):
        mem.step(x)
    assert mem.n_neurons["working"] == 0


def test_learn_must_be_a_bool() -> None:
    mem = DMARM(input_dim=4, seed=0)
    for bad in ("no", 0, 1, None, 0.0):
        with pytest.raises(TypeError, match="learn must be a bool"):
            mem.step(np.full(4, 0.5), learn=bad)
    assert mem.n_neurons["working"] == 0
    mem.step(np.full(4, 0.5), learn=np.bool_(True))   # numpy bools are bools
    assert mem.n_neurons["working"] == 1
    with pytest.raises(TypeError, match="pose must be None or"):
        mem.step(np.full(4, 0.5), pose=[1 + 1j, 2])


# ------------------------------------------------------------------ item 2: memory on load
def _npy_header(shape: tuple[int, ...], dtype: str = "<f8") -> bytes:
    b = io.BytesIO()
    np.lib.format.write_array_header_1_0(b, {"descr": dtype, "fortran_order": False, "shape": shape})
    return b.getvalue()


def test_member_declaring_8_tib_is_refused_without_allocating(saved: Path, tmp_path: Path) -> None:
    header, arrays = _arrays(saved)
    n = header["layers"]["episodic"]["n"]
    bomb = tmp_path / "bomb.npz"
    with zipfile.ZipFile(bomb, "w") as z:
        for k, a in arrays.items():
            buf = io.BytesIO()
            np.save(buf, a)
            z.writestr(f"{k}.npy", buf.getvalue())
        buf = io.BytesIO()
        header["layers"]["episodic"]["n"] = 2**40 // 8
        np.save(buf, np.array(json.dumps(header)))
        z.writestr("header.npy", buf.getvalue())
    tracemalloc.start()
    try:
        with pytest.raises(MapFormatError, match="more than max_bytes"):
            DMARM.load(bomb)
        # the same with a consistent header but a member whose .npy header lies about its size
        header["layers"]["episodic"]["n"] = n
        with zipfile.ZipFile(bomb, "w") as z:
            for k, a in arrays.items():
                buf = io.BytesIO()
                np.save(buf, a)
                data = buf.getvalue()
                if k == "episodic__S":
                    data = _npy_header((2**40, a.shape[1])) + data[128:]
                z.writestr(f"{k}.npy", data)
            buf = io.BytesIO()
            np.save(buf, np.array(json.dumps(header)))
            z.writestr("header.npy", buf.getvalue())
        with pytest.raises(MapFormatError, match="episodic__S: member holds"):
            DMARM.load(bomb)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert peak < 20 * 2**20


def test_foreign_npz_is_refused_before_decompressing(tmp_path: Path) -> None:
    p = tmp_path / "foreign.npz"
    np.savez_compressed(p, weights=np.zeros(2**21))   # 16 MiB of zeros in ~16 kB
    assert p.stat().st_size < 2**17
    q = tmp_path / "foreign_with_header.npz"
    np.savez_compressed(q, header=np.array(json.dumps({"format": "dmarm-gym-memory", "version": 1})),
                        weights=np.zeros(2**21))
    tracemalloc.start()
    try:
        with pytest.raises(MapFormatError, match="no header"):
            DMARM.load(p)
        with pytest.raises(MapFormatError, match="corrupt or incomplete header"):
            DMARM.load(q)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert peak < 4 * 2**20   # main decompressed all 16 MiB first


def test_npy_file_given_as_a_map_raises_the_format_error(tmp_path: Path) -> None:
    p = tmp_path / "m.npy"
    np.save(p, np.zeros(3))
    with pytest.raises(MapFormatError, match="not a readable dmarm-gym-memory file"):
        DMARM.load(p)
    with pytest.raises(MapFormatError, match="is a directory"):
        DMARM.load(tmp_path)


def test_max_bytes_caps_a_load(saved: Path) -> None:
    assert DMARM.load(saved).n_neurons["episodic"] > 0
    with pytest.raises(MapFormatError, match="max_bytes"):
        DMARM.load(saved, max_bytes=10_000)


# ------------------------------------------------------------------ item 3: semantic validation
def _edit(saved: Path, tmp_path: Path, change) -> Path:
    header, arrays = _arrays(saved)
    change(header, arrays)
    return _write(tmp_path / "edited.npz", header, arrays)


def _set_layer(layer: str, key: str, value):
    def change(h, a):
        h["layers"][layer][key] = value
    return change


def _set_array(key: str, fn):
    def change(h, a):
        a[key] = fn(a[key].copy())
    return change


def _first(value):
    def fn(a):
        a.flat[0] = value
        return a
    return fn


def _one_sided(a):
    return a[1:]   # drops one direction of the first edge


def _self_loop(a):
    a[0, 1] = a[0, 0]
    return a


def _dup_ids(a):
    a[1] = a[0]
    return a


def _bad_edge_shape(a):
    return a[:, :2]


@pytest.mark.parametrize(("change", "match"), [
    (_set_layer("semantic", "rho", float("nan")), "semantic.*rho"),
    (_set_layer("episodic", "rho", 7.5), r"episodic: rho \(activation threshold\) must be in \[0, 1\], got 7.5"),
    (_set_array("episodic__edges", _one_sided), "episodic: edge .* asymmetric"),
    (_set_array("episodic__edges", _self_loop), "episodic: edge .* loop"),
    (_set_array("episodic__edges", lambda a: np.concatenate([a[:, :2], -np.ones((len(a), 1), np.int64)], 1)),
     "episodic: edges: negative edge age"),
    (_set_array("semantic__r", _first(-0.5)), r"semantic: r \(regularity\)"),
    (_set_layer("episodic", "prev_id", 10**6), "episodic: prev_id 1000000"),
    (_set_array("working__ids", _dup_ids), "working.ids: duplicate"),
    (_set_layer("episodic", "next_id", 1), "episodic.ids: ids must lie in"),
    (_set_array("episodic__edges", _bad_edge_shape), r"episodic.edges: expected shape \(m, 3\)"),
    (_set_array("episodic__tlinks", lambda a: a.reshape(-1)), r"episodic.tlinks: expected shape \(m, 3\)"),
    (_set_array("episodic__tlinks", lambda a: a.astype(np.float64)), "episodic.tlinks: expected int64"),
    (_set_array("episodic__tlinks", _first(10**6)), "episodic.tlinks: temporal link 1000000"),
    (_set_array("semantic__x_votes", _first(-1.0)), "semantic: x_votes has negative"),
    (_set_array("episodic__x_loc_n", _first(-3.0)), "episodic: x_loc_n has negative"),
    (_set_layer("working", "n", "12"), "layers.working.n must be an integer"),
])
def test_loader_rejects_bad_contents_naming_the_field(saved: Path, tmp_path: Path, change, match: str) -> None:
    bad = _edit(saved, tmp_path, change)
    with pytest.raises(MapFormatError, match=match):
        DMARM.load(bad)


def test_deeply_nested_header_json_is_a_format_error(saved: Path, tmp_path: Path) -> None:
    _, arrays = _arrays(saved)
    p = tmp_path / "deep.npz"
    np.savez(p, header=np.array("[" * 100_000 + "]" * 100_000), **arrays)
    with pytest.raises(MapFormatError, match="corrupt header"):
        DMARM.load(p)


def test_floor_is_recorded_and_older_files_load(saved: Path, tmp_path: Path) -> None:
    from dmarm_gym.memory.io import read_header

    assert DMARM.load(saved).meta == {}
    mem = DMARM.load(saved)
    mem.meta["floor"] = "office_b"
    mem.save(tmp_path / "b.npz")
    assert DMARM.load(tmp_path / "b.npz").meta == {"floor": "office_b"}
    assert read_header(tmp_path / "b.npz")["meta"] == {"floor": "office_b"}
    header, arrays = _arrays(tmp_path / "b.npz")
    del header["meta"]   # a file written before the field existed
    assert DMARM.load(_write(tmp_path / "old.npz", header, arrays)).meta == {}


# ------------------------------------------------------------------ item 6: temp files
_KILLED_SAVE = textwrap.dedent("""
    import sys, time
    import numpy as np
    from dmarm_gym.memory import DMARM
    mem = DMARM(4, seed=0)
    mem.step(np.full(4, 0.5))
    def slow_savez(f, **arrays):
        f.write(b"PK partial")
        f.flush()
        print("writing", flush=True)
        time.sleep(60)
    np.savez = slow_savez
    mem.save(sys.argv[1])
""")


def test_kill_during_save_leaves_a_recognisable_temp_file_that_the_next_save_removes(tmp_path: Path) -> None:
    target = tmp_path / "map.npz"
    mem = DMARM(4, seed=0)
    mem.step(np.full(4, 0.5))
    mem.save(target)
    before = target.read_bytes()
    env = {**os.environ, "PYTHONPATH": str(Path(__file__).resolve().parents[1])}
    proc = subprocess.Popen([sys.executable, "-c", _KILLED_SAVE, str(target)], stdout=subprocess.PIPE, env=env)
    try:
        assert proc.stdout.readline().strip() == b"writing"
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
    left = [p for p in os.listdir(tmp_path) if p != "map.npz"]
    assert len(left) == 1 and left[0].startswith(".map.npz.dmarm-tmp-") and str(proc.pid) in left[0]
    assert target.read_bytes() == before   # the existing map survived
    live = tmp_path / f".other.npz.dmarm-tmp-{os.getppid()}-0123abcd"   # a live writer's file stays
    live.write_bytes(b"x")
    legacy_old, legacy_new = tmp_path / ".dmarm-abcd1234.tmp", tmp_path / ".dmarm-wxyz_987.tmp"
    legacy_old.write_bytes(b"y")   # left by a kill -9 under main's mkstemp names
    os.utime(legacy_old, (1e9, 1e9))
    legacy_new.write_bytes(b"z")   # written since this process started: may have a live writer
    mem.step(np.full(4, 0.7))
    mem.save(tmp_path / "other_name.npz")   # any save into the folder cleans stale temp files
    assert sorted(os.listdir(tmp_path)) == sorted(["map.npz", "other_name.npz", live.name, legacy_new.name])


def test_save_fsyncs_the_file_and_the_folder(tmp_path: Path, monkeypatch) -> None:
    synced: list[str] = []
    real = os.fsync

    def spy(fd: int) -> None:
        synced.append("dir" if os.path.isdir(os.readlink(f"/proc/self/fd/{fd}")) else "file")
        real(fd)

    monkeypatch.setattr(os, "fsync", spy)
    DMARM(3, seed=0).save(tmp_path / "m.npz")
    assert synced == ["file", "dir"]


def test_save_into_a_directory_path_is_refused(tmp_path: Path) -> None:
    (tmp_path / "d").mkdir()
    with pytest.raises(IsADirectoryError):
        DMARM(3, seed=0).save(tmp_path / "d")
    assert os.listdir(tmp_path) == ["d"]


def test_temp_name_is_recognisable() -> None:
    from dmarm_gym.memory.io import _TMP_RE, temp_name

    name = os.path.basename(temp_name("/x/map.npz"))
    assert name.startswith(".map.npz.dmarm-tmp-") and _TMP_RE.match(name)


# ------------------------------------------------------------------ property: byte-level corruption
from hypothesis import HealthCheck, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402


@pytest.fixture(scope="module")
def small_map_bytes(tmp_path_factory) -> bytes:
    X, _, P, _ = route_arrays(1, 4, seed=5)
    mem = DMARM(4, labels=PLACES, seed=0)
    mem.partial_fit(X[:60], labels=[PLACES[0]] + [None] * 59, poses=P[:60])
    path = tmp_path_factory.mktemp("small") / "s.npz"
    mem.save(path)
    return path.read_bytes()


_edits = st.lists(st.tuples(st.floats(0.0, 1.0, allow_nan=False), st.integers(0, 255)), min_size=1, max_size=6)


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(edits=_edits, cut=st.one_of(st.none(), st.floats(0.0, 1.0, allow_nan=False)),
       tail_bias=st.booleans())
def test_corrupted_map_loads_healthy_or_raises_the_format_error(small_map_bytes: bytes, tmp_path: Path,
                                                                edits, cut, tail_bias: bool) -> None:
    raw = bytearray(small_map_bytes)
    n = len(raw)
    for where, value in edits:   # tail_bias aims at the zip central directory and the last members
        pos = int(where * (n - 1)) if not tail_bias else n - 1 - int(where * min(n - 1, 600))
        raw[pos] = value
    if cut is not None:
        raw = raw[: int(cut * n)]
    p = tmp_path / "corrupt.npz"
    p.write_bytes(bytes(raw))
    tracemalloc.start()
    try:
        try:
            mem = DMARM.load(p)
        except MapFormatError:
            mem = None
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    if mem is not None:
        assert mem.consistency_errors() == []
    assert peak < 16 * 2**20, peak   # the file is ~20 kB


def test_npy_header_that_breaks_numpys_tokenizer_is_a_format_error(tmp_path) -> None:
    # numpy parses a member's header dict with tokenize: an unterminated string raises
    # tokenize.TokenError there (hypothesis found one by byte corruption), not a ValueError
    mem = DMARM(input_dim=4, labels=("a", "b"), seed=0)
    rng = np.random.default_rng(0)
    for _ in range(20):
        mem.step(rng.random(4))
    good, bad = tmp_path / "good.npz", tmp_path / "bad.npz"
    mem.save(good)
    with zipfile.ZipFile(good) as zin, zipfile.ZipFile(bad, "w") as zout:
        for name in zin.namelist():
            data = zin.read(name)
            if name.startswith("episodic__S"):
                data = data.replace(b"'descr'", b"'''descr'", 1)
            zout.writestr(name, data)
    with pytest.raises(MapFormatError, match="unreadable array header"):
        DMARM.load(bad)
