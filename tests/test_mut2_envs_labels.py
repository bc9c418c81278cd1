"""``envs/labels.py`` behaviour found unpinned by the fifth mutation pass (``tools/mutation.py``)."""

from __future__ import annotations

import warnings

import pytest

import dmarm_gym.envs.labels as labels
from dmarm_gym.envs.labels import UnrecognisedUtteranceWarning, parse_utterance

PLACES = ("kitchen", "rest area")


def _warnings(text: str) -> int:
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        assert parse_utterance(text, PLACES, warn=True) is None
    return sum(issubclass(w.category, UnrecognisedUtteranceWarning) for w in caught)


def test_skipped_texts_warn_once_each_for_the_first_10000_texts(monkeypatch) -> None:
    monkeypatch.setattr(labels, "_warned", {f"seen {i}" for i in range(9_999)})
    assert _warnings("the moon") == 1           # the 10,000th distinct text: remembered
    assert _warnings("the moon") == 0
    assert _warnings("the sun") == 1            # past the cap: not remembered, warns every time
    assert _warnings("the sun") == 1
    assert len(labels._warned) == 10_000


def test_the_speaking_probability_per_step_defaults_to_a_tenth_of_a_second() -> None:
    import math

    from dmarm_gym.envs.labels import UtteranceGenerator

    # rate 2 per s: 1 - exp(-2 * 0.1) per control step of the default 0.1 s
    assert UtteranceGenerator(PLACES, 2.0).p_speak == pytest.approx(1.0 - math.exp(-0.2), rel=1e-12)
    assert UtteranceGenerator(PLACES, 2.0, dt=0.5).p_speak == pytest.approx(1.0 - math.exp(-1.0), rel=1e-12)
    assert UtteranceGenerator(PLACES, 0.0).p_speak == 0.0
