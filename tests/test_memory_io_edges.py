"""Map-file checks of memory/io.py at their boundaries: the zip-bomb ratio, integer header
fields at the ends of their ranges, the memory estimate against ``max_bytes`` to the byte,
optional and required per-neuron arrays, foreign zip members, temp files of pid 0."""

from __future__ import annotations

import json
import struct
import zipfile
from pathlib import Path

import numpy as np
import pytest
from map_files import read_map_arrays as _arrays
from map_files import write_map_arrays as _write

from dmarm_gym.errors import MapFormatError
from dmarm_gym.memory import DMARM
from dmarm_gym.memory.io import MAX_INPUT_DIM, MAX_LABELS, clean_stale_temp_files


@pytest.fixture(scope="module")
def saved(tmp_path_factory) -> Path:
    rng = np.random.default_rng(7)
    mem = DMARM(3, labels=["a", "b"], seed=1)
    for t in range(30):
        mem.step(rng.random(3), label="a" if t % 10 == 0 else None, pose=(0.1 * t, 0.0, 0.0))
    path = tmp_path_factory.mktemp("maps") / "m.npz"
    mem.save(path)
    return path




def _deflated_with_declared_size(saved: Path, path: Path, member: str, extra: int) -> tuple[Path, int]:
    """A copy whose ``member`` is deflated and whose central directory declares
    ``1100 * compressed + 65536 + extra`` uncompressed bytes for it."""
    with zipfile.ZipFile(saved) as src, zipfile.ZipFile(path, "w") as dst:
        for info in src.infolist():
            dst.writestr(info.filename, src.read(info),
                         compress_type=zipfile.ZIP_DEFLATED if info.filename == member else zipfile.ZIP_STORED)
    with zipfile.ZipFile(path) as z:
        csize = z.getinfo(member).compress_size
    data = bytearray(path.read_bytes())
    name = member.encode()
    at = 0
    while True:                                   # the member's central directory entry
        at = data.index(b"PK\x01\x02", at)
        n = struct.unpack_from("<H", data, at + 28)[0]
        if data[at + 46: at + 46 + n] == name:
            break
        at += 4
    declared = 1100 * csize + 65536 + extra
    struct.pack_into("<I", data, at + 24, declared)
    path.write_bytes(bytes(data))
    return path, declared


def test_a_member_declaring_more_than_deflate_can_give_is_refused(saved: Path, tmp_path: Path) -> None:
    bomb, declared = _deflated_with_declared_size(saved, tmp_path / "bomb.npz", "episodic__S.npy", 1)
    with pytest.raises(MapFormatError, match=f"zip member 'episodic__S.npy' declares {declared} bytes from"):
        DMARM.load(bomb)
    # exactly at the limit the ratio check passes (and the size check against the array header
    # refuses the member instead)
    edge, declared = _deflated_with_declared_size(saved, tmp_path / "edge.npz", "episodic__S.npy", 0)
    with pytest.raises(MapFormatError, match="episodic__S: member holds"):
        DMARM.load(edge)
    # a deflated map that tells the truth loads
    with zipfile.ZipFile(saved) as src, zipfile.ZipFile(tmp_path / "ok.npz", "w", zipfile.ZIP_DEFLATED) as dst:
        for info in src.infolist():
            dst.writestr(info.filename, src.read(info))
    assert DMARM.load(tmp_path / "ok.npz").n_neurons == DMARM.load(saved).n_neurons


def test_a_member_that_is_not_an_npy_array_is_refused(saved: Path, tmp_path: Path) -> None:
    for extra in ("notes.txt", "sub/"):
        path = tmp_path / "extra.npz"
        with zipfile.ZipFile(saved) as src, zipfile.ZipFile(path, "w") as dst:
            for info in src.infolist():
                dst.writestr(info, src.read(info))
            dst.writestr(extra, b"" if extra.endswith("/") else b"hello")
        with pytest.raises(MapFormatError, match=f"unexpected zip member '{extra}'"):
            DMARM.load(path)


def _edit(saved: Path, tmp_path: Path, fn) -> Path:
    header, arrays = _arrays(saved)
    fn(header, arrays)
    return _write(tmp_path / "edited.npz", header, arrays)


def _set(*keys_and_value):
    *keys, value = keys_and_value

    def fn(h, a):
        d = h
        for k in keys[:-1]:
            d = d[k]
        d[keys[-1]] = value
    return fn


@pytest.mark.parametrize(("fn", "match"), [
    (_set("input_dim", 0), r"input_dim must be an integer in \[1, 1048576\], got 0"),
    (_set("input_dim", MAX_INPUT_DIM + 1), rf"input_dim must be an integer in \[1, {MAX_INPUT_DIM}\]"),
    (_set("input_dim", True), "input_dim must be an integer"),
    (_set("input_dim", 3.0), "input_dim must be an integer"),
    (_set("n_steps", -1), r"n_steps must be an integer in \[0, "),
    (_set("layers", "episodic", "n", -1), r"layers.episodic.n must be an integer in \[0, "),
    (_set("layers", "working", "next_id", -1), r"layers.working.next_id must be an integer in \[0, "),
    (_set("layers", "working", "prev_id", -2), r"layers.working.prev_id must be an integer in \[-1, "),
    (_set("layers", "semantic", "clock", -1), r"layers.semantic.clock must be an integer in \[0, "),
    (_set("layers", "semantic", "clock", 1.5), "layers.semantic.clock must be an integer"),
    (_set("labels", [f"l{i}" for i in range(MAX_LABELS + 1)]), f"labels must be a list of at most {MAX_LABELS}"),
    (_set("layers", {"working": {}, "episodic": {}}), r"layers must hold \['working', 'episodic', 'semantic'\]"),
    (_set("layers", "semantic", [1]), "layers must hold"),
])
def test_integer_header_fields_at_the_ends_of_their_ranges(saved: Path, tmp_path: Path, fn, match: str) -> None:
    with pytest.raises(MapFormatError, match=match):
        DMARM.load(_edit(saved, tmp_path, fn))


def test_accepted_ends_of_the_header_ranges(saved: Path, tmp_path: Path) -> None:
    ref = DMARM.load(saved)
    mem = DMARM.load(_edit(saved, tmp_path, _set("n_steps", 0)))
    assert mem.n_steps == 0
    mem = DMARM.load(_edit(saved, tmp_path, _set("layers", "working", "prev_id", -1)))
    assert mem.wm.prev_id == -1 and mem.em.prev_id == ref.em.prev_id
    mem = DMARM.load(_edit(saved, tmp_path, _set("layers", "semantic", "clock", 0)))
    assert mem.sm.clock == 0 and mem.em.clock == ref.em.clock > 0

    def no_clock(h, a):
        del h["layers"]["episodic"]["clock"]
    mem = DMARM.load(_edit(saved, tmp_path, no_clock))          # a file from before the clock
    assert mem.em.clock == 0 and mem.wm.clock == ref.wm.clock


def test_optional_per_neuron_arrays_may_be_missing_required_ones_not(saved: Path, tmp_path: Path) -> None:
    ref = DMARM.load(saved)

    def drop(*keys):
        def fn(h, a):
            for k in keys:
                del a[k]
        return fn

    # heading sums, firing clocks and the working layer's votes came after version 1: filled
    mem = DMARM.load(_edit(saved, tmp_path, drop("episodic__x_hdg", "working__x_last_win", "working__x_votes")))
    assert mem.consistency_errors() == []
    np.testing.assert_array_equal(mem.em.extra("hdg"), np.zeros((ref.em.n, 2)))
    np.testing.assert_array_equal(mem.wm.extra("last_win"), np.zeros(ref.wm.n))
    np.testing.assert_array_equal(mem.em.extra("loc"), ref.em.extra("loc"))   # the others are read
    for key in ("episodic__x_loc", "episodic__x_loc_n", "semantic__x_votes"):
        with pytest.raises(MapFormatError, match=f"missing array '{key}'"):
            DMARM.load(_edit(saved, tmp_path, drop(key)))


def _estimate(header: dict) -> int:
    """The loader's allocation estimate: per layer ``2 * max(capacity, n)`` rows of the float64
    weights and their float32 mirror (12 bytes per weight entry), (K+1) block norms, three
    scalars (norm, regularity, id) and 8 bytes per extra column (episodic 5: location, count,
    heading; semantic: one vote per label)."""
    dim, total = header["input_dim"], 0
    extras = {"working": 0, "episodic": 5, "semantic": max(len(header["labels"]), 1)}
    for name, extra in extras.items():
        K = 2                                        # the default of every layer
        rows = 2 * max(64, header["layers"][name]["n"])
        total += rows * ((K + 1) * dim * 12 + (K + 1) * 8 + 24 + 8 * extra)
    return total


def test_max_bytes_to_the_byte(saved: Path, tmp_path: Path) -> None:
    header, arrays = _arrays(saved)
    assert header["config"]["capacity"] == 64 and all(header["config"][k]["K"] == 2
                                                       for k in ("working", "episodic", "semantic"))
    est = _estimate(header)
    data = sum(a.nbytes for a in arrays.values())
    DMARM.load(saved, max_bytes=est + data)
    with pytest.raises(MapFormatError, match="the map's arrays take"):
        DMARM.load(saved, max_bytes=est + data - 1)
    with pytest.raises(MapFormatError, match="the map's arrays take"):
        DMARM.load(saved, max_bytes=est)
    with pytest.raises(MapFormatError, match=r"would need about .* \(input_dim=3, neurons"):
        DMARM.load(saved, max_bytes=est - 1)
    # more neurons than the initial capacity: the estimate follows the declared counts
    big = dict(header, layers={k: dict(v) for k, v in header["layers"].items()})
    big["layers"]["episodic"]["n"] = 100
    with pytest.raises(MapFormatError, match="would need about"):
        DMARM.load(_write(tmp_path / "big.npz", big, arrays), max_bytes=_estimate(big) - 1)
    with pytest.raises(MapFormatError, match="episodic.S: expected shape"):
        DMARM.load(tmp_path / "big.npz", max_bytes=_estimate(big))


def test_a_temp_file_of_pid_0_is_stale(tmp_path: Path) -> None:
    (tmp_path / ".m.npz.dmarm-tmp-0-0123abcd").write_bytes(b"x")
    removed = clean_stale_temp_files(tmp_path)
    assert [Path(p).name for p in removed] == [".m.npz.dmarm-tmp-0-0123abcd"]
    assert list(tmp_path.iterdir()) == []


def test_npy_format_version_2_members_load(saved: Path, tmp_path: Path) -> None:
    """numpy writes format 2.0 for headers over 64 KiB; a map whose members use it loads."""
    import io as _io

    path = tmp_path / "v2.npz"
    with zipfile.ZipFile(saved) as src, zipfile.ZipFile(path, "w") as dst:
        for info in src.infolist():
            data = src.read(info)
            if info.filename == "episodic__S.npy":
                buf = _io.BytesIO()
                np.lib.format.write_array(buf, np.load(_io.BytesIO(data)), version=(2, 0))
                data = buf.getvalue()
                assert data[6:8] == b"\x02\x00"
            dst.writestr(info.filename, data)
    ref = DMARM.load(saved)
    np.testing.assert_array_equal(DMARM.load(path).em.weights, ref.em.weights)


def test_max_bytes_messages_and_a_map_without_labels(tmp_path: Path) -> None:
    """A 600-D map without labels: the estimate counts one vote column for the semantic layer;
    the messages give both sizes in MiB."""
    mem = DMARM(600, seed=0)
    for t in range(3):
        mem.step(np.full(600, 0.3 * t))
    mem.save(tmp_path / "wide.npz")
    header, arrays = _arrays(tmp_path / "wide.npz")
    assert header["labels"] == []
    est = _estimate(header)
    data = sum(a.nbytes for a in arrays.values())
    assert est > 4 * 2**20
    DMARM.load(tmp_path / "wide.npz", max_bytes=est + data)
    with pytest.raises(MapFormatError, match=rf"would need about {est / 2**20:.0f} MiB .* more than "
                                             rf"max_bytes={(est - 1) / 2**20:.0f} MiB"):
        DMARM.load(tmp_path / "wide.npz", max_bytes=est - 1)
    with pytest.raises(MapFormatError, match=rf"the map's arrays take {data / 2**20:.0f} MiB, more than "
                                             rf"max_bytes={(est + data - 1) / 2**20:.0f} MiB allows"):
        DMARM.load(tmp_path / "wide.npz", max_bytes=est + data - 1)


def test_header_length_limit_to_the_character(saved: Path, tmp_path: Path) -> None:
    """docs/model.md: "a 1 MiB size cap" on the JSON header, i.e. 2**20 characters."""
    doc = (Path(__file__).resolve().parents[1] / "docs" / "model.md").read_text(encoding="utf-8")
    assert "a 1 MiB size cap" in doc
    limit = 2**20
    header, arrays = _arrays(saved)

    def padded(total: int) -> Path:
        h = dict(header, meta={"pad": ""})
        h["meta"]["pad"] = "x" * (total - len(json.dumps(h)))
        assert len(json.dumps(h)) == total
        return _write(tmp_path / "long.npz", h, arrays)

    assert len(DMARM.load(padded(limit)).meta["pad"]) > 10**6
    with pytest.raises(MapFormatError, match=f"expected a JSON string of at most {limit} characters"):
        DMARM.load(padded(limit + 1))


def test_the_documented_caps(saved: Path, tmp_path: Path) -> None:
    """docs/model.md: at most 2**20 input dimensions and 4,096 labels; max_bytes defaults to 4 GiB."""
    import inspect

    from dmarm_gym.memory import io

    flat = " ".join((Path(__file__).resolve().parents[1] / "docs" / "model.md").read_text(encoding="utf-8").split())
    assert "at most 2**20 input dimensions and 4,096 labels" in flat
    assert "default `io.MAX_LOAD_BYTES` = 4 GiB" in flat
    assert inspect.signature(io.load).parameters["max_bytes"].default == 4 * 2**30
    with pytest.raises(MapFormatError, match=r"input_dim must be an integer in \[1, 1048576\], got 1048577"):
        DMARM.load(_edit(saved, tmp_path, _set("input_dim", 2**20 + 1)))
    # 4,096 labels pass the label check (and fail later, on the vote arrays' width)
    with pytest.raises(MapFormatError) as exc:
        DMARM.load(_edit(saved, tmp_path, _set("labels", [f"l{i}" for i in range(4096)])))
    assert "labels must be a list" not in str(exc.value)
    with pytest.raises(MapFormatError, match="labels must be a list of at most 4096 names"):
        DMARM.load(_edit(saved, tmp_path, _set("labels", [f"l{i}" for i in range(4097)])))


@pytest.mark.parametrize("refuse", ["open", "fsync"])
def test_save_works_where_folders_cannot_be_opened_or_fsynced(tmp_path: Path, monkeypatch, refuse: str) -> None:
    """Platforms without directory file descriptors, file systems that refuse a directory
    fsync: the map is still written (the folder fsync is skipped)."""
    import os

    from dmarm_gym.memory import io

    real_open, real_fsync = os.open, os.fsync
    dir_fds: set[int] = set()

    def fake_open(path, flags, *args):
        if os.path.isdir(path):
            if refuse == "open":
                raise OSError("no directory fds here")
            fd = real_open(path, flags, *args)
            dir_fds.add(fd)
            return fd
        return real_open(path, flags, *args)

    def fake_fsync(fd):
        if fd in dir_fds:
            raise OSError("this file system refuses directory fsync")
        return real_fsync(fd)

    monkeypatch.setattr(io.os, "open", fake_open)
    monkeypatch.setattr(io.os, "fsync", fake_fsync)
    mem = DMARM(2, seed=0)
    mem.step(np.array([0.1, 0.2]))
    mem.save(tmp_path / "m.npz")
    monkeypatch.undo()
    assert DMARM.load(tmp_path / "m.npz").n_neurons == mem.n_neurons
    assert [p.name for p in tmp_path.iterdir()] == ["m.npz"]
    if refuse == "fsync":
        assert dir_fds                                  # the folder was opened and its fsync refused


def test_the_upper_ends_of_the_integer_header_fields(saved: Path, tmp_path: Path) -> None:
    """Ids, clocks and step counts up to 2**62 are read; one more is refused naming the range."""
    top = 2**62
    mem = DMARM.load(_edit(saved, tmp_path, _set("layers", "working", "next_id", top)))
    assert mem.wm.next_id == top
    mem = DMARM.load(_edit(saved, tmp_path, _set("n_steps", top)))
    assert mem.n_steps == top
    mem = DMARM.load(_edit(saved, tmp_path, _set("layers", "semantic", "clock", top)))
    assert mem.sm.clock == top
    # prev_id 2**62 passes the range check and then fails the health check (no such neuron)
    with pytest.raises(MapFormatError, match=f"prev_id {top} is neither -1 nor a live neuron"):
        DMARM.load(_edit(saved, tmp_path, _set("layers", "working", "prev_id", top)))
    for keys in (("layers", "working", "next_id"), ("layers", "working", "prev_id"), ("n_steps",),
                 ("layers", "semantic", "clock")):
        with pytest.raises(MapFormatError, match=rf"{keys[-1]} must be an integer in \[-?\d, {top}\], got {top + 1}"):
            DMARM.load(_edit(saved, tmp_path, _set(*keys, top + 1)))
    with pytest.raises(MapFormatError, match=rf"layers.episodic.n must be an integer in \[0, {2**40}\], got {2**40 + 1}"):
        DMARM.load(_edit(saved, tmp_path, _set("layers", "episodic", "n", 2**40 + 1)))
    with pytest.raises(MapFormatError, match="would need about"):
        DMARM.load(_edit(saved, tmp_path, _set("layers", "episodic", "n", 2**40)))


@pytest.mark.parametrize("version", [0, 2, "1", 1.5, None])
def test_only_format_version_1_is_read(saved: Path, tmp_path: Path, version) -> None:
    with pytest.raises(MapFormatError, match=f"unsupported dmarm-gym-memory version {version!r} "
                                             r"\(this code reads version 1\)"):
        DMARM.load(_edit(saved, tmp_path, _set("version", version)))
    if version is None:
        def drop(h, a):
            del h["version"]
        with pytest.raises(MapFormatError, match="unsupported dmarm-gym-memory version None"):
            DMARM.load(_edit(saved, tmp_path, drop))
