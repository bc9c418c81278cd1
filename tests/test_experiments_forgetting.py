"""The forgetting experiment's CLI rejects bad configurations before recording anything."""

from __future__ import annotations

import pytest

from dmarm_gym.experiments import forgetting


@pytest.mark.parametrize("argv, needle", [
    (["--only", "no such"], "unknown configuration"),
    (["--only", "--config", "x={bad"], "not valid JSON"),
    (["--only", "--config", "novalue"], "NAME=JSON"),
    (["--only", "--config", "x=[1]"], "JSON must be an object"),
    (["--only", "--config", 'x={"episodic": {"eviction": "mru"}}'], "eviction"),
    (["--only"], "no configuration"),
])
def test_cli_errors(argv: list[str], needle: str, capsys, monkeypatch) -> None:
    monkeypatch.setattr(forgetting, "streams", lambda *a, **k: pytest.fail("recorded a stream"))
    with pytest.raises(SystemExit) as e:
        forgetting.main(argv)
    assert e.value.code == 2
    err = capsys.readouterr().err
    assert needle in err and "Traceback" not in err


def test_named_configs_are_valid() -> None:
    from dmarm_gym.memory import DMARM

    for cfg in forgetting.CONFIGS.values():
        DMARM(input_dim=4, config=cfg)
    assert forgetting.CONFIGS["default"] is None
