"""Checks of ``memory/io.py`` found missing by mutation samples (``tools/mutation.py``)."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from dmarm_gym.memory import DMARM


def test_saving_onto_a_directory_names_the_path(tmp_path: Path) -> None:
    # os.replace onto a directory fails too, but with the temp file's name: the save names the
    # target and the reason before writing anything
    (tmp_path / "d").mkdir()
    with pytest.raises(IsADirectoryError, match=r"cannot save the map to '.*d': it is a directory"):
        DMARM(3, seed=0).save(os.fspath(tmp_path / "d"))
    assert os.listdir(tmp_path) == ["d"]
    assert os.listdir(tmp_path / "d") == []
