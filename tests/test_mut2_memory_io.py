"""``memory/io.py`` gap of the seed-411 sample, by hand: the size-mismatch message of a member
whose data is shorter or longer than its ``.npy`` header declares."""

from __future__ import annotations

import zipfile
from pathlib import Path

import numpy as np
import pytest

from dmarm_gym.errors import MapFormatError
from dmarm_gym.memory import DMARM


@pytest.mark.parametrize("extra", [-8, 8, -1])
def test_a_member_of_the_wrong_size_names_both_sizes(tmp_path: Path, extra: int) -> None:
    mem = DMARM(3, labels=["a"], seed=0)
    rng = np.random.default_rng(0)
    for _ in range(5):
        mem.step(rng.random(3))
    good = tmp_path / "m.npz"
    mem.save(good)
    with zipfile.ZipFile(good) as z:
        member = next(n for n in z.namelist() if n.startswith("working") and n.endswith("__r.npy"))
        raw = z.read(member)
    data = np.load(good)[member[:-4]].nbytes      # the data bytes its header declares
    assert data % 8 == 0 and len(raw) > data
    bad = tmp_path / "bad.npz"
    with zipfile.ZipFile(good) as src, zipfile.ZipFile(bad, "w") as dst:
        for info in src.infolist():
            b = src.read(info)
            if info.filename == member:
                b = b[:extra] if extra < 0 else b + b"\0" * extra
            dst.writestr(info.filename, b)
    with pytest.raises(MapFormatError, match=rf"member holds {data + extra} data bytes, its header declares {data} "):
        DMARM.load(bad)


def test_a_loaded_layer_has_the_saved_capacity_when_it_was_full(tmp_path: Path) -> None:
    # capacity 4 and exactly 4 working neurons: the loaded layer needs no larger arrays
    mem = DMARM(2, config={"capacity": 4}, seed=0)
    ids = [mem.wm.add_neuron(np.full((mem.wm.K + 1, 2), 0.2 * v)) for v in range(4)]
    for a, b in zip(ids, ids[1:], strict=False):
        mem.wm.add_edge(a, b)                        # a chain: no isolated neuron
    assert (mem.wm.n, mem.wm.capacity) == (4, 4)
    mem.save(tmp_path / "m.npz")
    loaded = DMARM.load(tmp_path / "m.npz")
    assert (loaded.wm.n, loaded.wm.capacity) == (4, 4)
    assert loaded.wm._S.shape == (4, mem.wm._S.shape[1])
