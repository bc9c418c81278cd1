"""rl-zoo3: the shipped hyperparameter files come from algos.json and the zoo trains with them."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

from dmarm_gym.envs.registration import ENV_IDS
from dmarm_gym.training.algos import algo_defaults
from dmarm_gym.training.zoo import ZOO_ALGOS, main, yaml_path, zoo_hyperparams


@pytest.mark.parametrize("algo", ZOO_ALGOS)
def test_zoo_files_cover_every_env_id_with_the_values_of_algos_json(algo) -> None:
    yaml = pytest.importorskip("yaml")
    shipped = yaml.safe_load(yaml_path(algo).read_text(encoding="utf-8"))
    assert set(shipped) == set(ENV_IDS)
    assert shipped == zoo_hyperparams(algo)
    ours = algo_defaults(algo)
    for entry in shipped.values():
        assert entry["n_envs"] == ours["n_envs"] and entry["n_timesteps"] == ours["n_timesteps"]
        assert {k: v for k, v in entry.items() if k in ours["model"] and k != "policy"} == {
            k: v for k, v in ours["model"].items() if k != "policy"}
        assert entry["policy"].startswith("MultiInput")
        assert "is_success" in entry["monitor_kwargs"]


def test_zoo_files_are_not_stale() -> None:
    pytest.importorskip("yaml")
    assert main(["--check"]) == 0


def test_rl_zoo3_trains_an_office_env_from_the_shipped_file(tmp_path, monkeypatch, capsys) -> None:
    zoo_train = pytest.importorskip("rl_zoo3.train")
    monkeypatch.setattr(sys, "argv", [
        "rl_zoo3.train", "--algo", "ppo", "--env", "DMARMOffice-v0", "--gym-packages", "dmarm_gym",
        "--conf-file", "dmarm_gym.training.zoo.ppo", "-n", "128", "--eval-freq", "-1",
        "--log-folder", str(tmp_path), "--seed", "0", "--num-threads", "1",
        "-params", "n_envs:1", "n_steps:64", "batch_size:32", "n_epochs:1",
        "--env-kwargs", "config:dict(max_episode_time=8.0)",
    ])
    zoo_train.train()
    out = capsys.readouterr().out
    assert "Loading hyperparameters from: dmarm_gym.training.zoo.ppo" in out
    assert "success_rate" in out                          # is_success reached the logger
    run = tmp_path / "ppo" / "DMARMOffice-v0_1"
    assert (run / "DMARMOffice-v0.zip").is_file()
    header = (run / "0.monitor.csv").read_text(encoding="utf-8").splitlines()[1]
    assert header.split(",")[-1] == "is_success"


def test_rl_zoo3_refuses_the_module_prefixed_id_so_the_docs_give_the_plain_one(tmp_path, monkeypatch) -> None:
    """rl-zoo3 checks --env against the registry's keys as given (its train.py), before any
    hyperparameter lookup: ``dmarm_gym:DMARMOffice-v0``, which gym.make accepts, is refused.
    docs/training.md says so; if a zoo release accepts the form, this fails and the docs change."""
    zoo_train = pytest.importorskip("rl_zoo3.train")
    monkeypatch.setattr(sys, "argv", [
        "rl_zoo3.train", "--algo", "ppo", "--env", "dmarm_gym:DMARMOffice-v0",
        "--gym-packages", "dmarm_gym", "--conf-file", "dmarm_gym.training.zoo.ppo",
        "-n", "64", "--log-folder", str(tmp_path)])
    with pytest.raises(ValueError, match="not found in gym registry"):
        zoo_train.train()
    assert not any(tmp_path.iterdir())                    # refused before a run folder is made
    doc = (Path(__file__).resolve().parents[1] / "docs" / "training.md").read_text(encoding="utf-8")
    assert "--env DMARMOffice-v0 --gym-packages dmarm_gym" in doc
    assert "--env dmarm_gym:DMARMOffice-v0" not in doc
