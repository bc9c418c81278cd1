"""``envs/nav.py`` values found unpinned by the fifth mutation pass (``tools/mutation.py``)."""

from __future__ import annotations

from dmarm_gym.envs.nav import nav_default_config


def test_reward_defaults_are_the_ones_docs_nav_md_states() -> None:
    # docs/nav.md, "Reward": +1 per m of progress, -0.1 per s, at-fault wall / furniture / person
    # contacts -0.5, -0.5, -2 (busy places x2), serious collision -10, speeding -2 per m/s per s,
    # violation -10, arrival +10
    cfg = nav_default_config()
    assert {k: cfg[k] for k in ("reward_progress", "reward_time", "reward_wall", "reward_furniture",
                                "reward_person", "busy_contact_factor", "reward_serious", "reward_speeding",
                                "reward_violation", "reward_arrive")} == {
        "reward_progress": 1.0, "reward_time": -0.1, "reward_wall": -0.5, "reward_furniture": -0.5,
        "reward_person": -2.0, "busy_contact_factor": 2.0, "reward_serious": -10.0, "reward_speeding": -2.0,
        "reward_violation": -10.0, "reward_arrive": 10.0}
