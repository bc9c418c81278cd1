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


def test_generator_probabilities_must_be_in_the_unit_interval() -> None:
    from dmarm_gym.envs.labels import UtteranceGenerator

    for kw in ({"typo_prob": 1.5}, {"typo_prob": -0.1}, {"garble_prob": 1.01}, {"garble_prob": -1.0}):
        with pytest.raises(ValueError, match=r"typo_prob and garble_prob must be in \[0, 1\]"):
            UtteranceGenerator(PLACES, 1.0, **kw)


def test_multi_word_names_are_sometimes_written_as_one_word() -> None:
    import numpy as np

    from dmarm_gym.envs.labels import UtteranceGenerator

    gen = UtteranceGenerator(PLACES, 1.0, typo_prob=0.0)
    rng = np.random.default_rng(0)
    texts = [gen.utter("rest area", rng).lower() for _ in range(300)]
    joined = sum("restarea" in t for t in texts)
    assert 10 <= joined <= 60                  # 10 % of 300 is 30 (binomial s.d. 5)
    assert all("rest area" in t or "restarea" in t for t in texts)
    assert not any("kitchen" not in gen.utter("kitchen", rng).lower() for _ in range(100))


def test_a_typo_drops_doubles_swaps_or_replaces_one_inner_letter_of_a_long_word() -> None:
    import numpy as np

    from dmarm_gym.envs.labels import UtteranceGenerator

    rng = np.random.default_rng(1)
    out = [UtteranceGenerator._typo("kitchen", rng) for _ in range(200)]
    assert {len(w) for w in out} == {6, 7, 8}             # drop, swap / replace, double
    assert sum(w != "kitchen" for w in out) >= 180        # a replacement may draw the same letter
    assert all(w[0] == "k" for w in out)                   # the first letter is kept
    assert UtteranceGenerator._typo("lab", rng) == "lab"  # no word of 4+ letters: unchanged
    two = {UtteranceGenerator._typo("rest area", rng) for _ in range(50)}
    assert any(w.startswith("rest ") and w != "rest area" for w in two)   # either word can get it
    assert any(w.endswith(" area") and w != "rest area" for w in two)


def test_a_name_written_as_one_word_ranks_as_the_name_itself() -> None:
    # "restarea" scores as "rest area" named in full (level 2 + 2), below the full name of
    # "rest area b" (2 + 3) that contains it: the longer name wins
    places = ("rest area", "rest area b")
    assert parse_utterance("restarea, I mean rest area b", places, warn=False) == "rest area b"
    assert parse_utterance("restarea", places, warn=False) == "rest area"


def test_each_typo_kind_is_one_edit_of_the_word() -> None:
    import numpy as np

    from dmarm_gym.envs.labels import UtteranceGenerator

    word = "kitchen"
    rng = np.random.default_rng(2)
    for w in (UtteranceGenerator._typo(word, rng) for _ in range(200)):
        if len(w) == 8:        # a doubled letter
            assert any(w[i] == w[i + 1] and w[:i] + w[i + 1:] == word for i in range(7)), w
        elif len(w) == 6:      # a dropped letter
            assert any(w == word[:i] + word[i + 1:] for i in range(7)), w
        else:                  # two neighbours swapped, or one letter replaced
            diff = [i for i in range(7) if w[i] != word[i]]
            assert len(diff) <= 1 or (len(diff) == 2 and diff[1] == diff[0] + 1
                                      and w[diff[0]] == word[diff[1]] and w[diff[1]] == word[diff[0]]), w


def test_among_one_word_spellings_the_fewer_typos_win() -> None:
    # "restaxea" is one typo from "restarea", two from "restarez": "rest area"
    assert parse_utterance("restaxea", ("rest area", "rest arez"), warn=False) == "rest area"
    assert parse_utterance("restaxez", ("rest area", "rest arez"), warn=False) == "rest arez"


def test_two_typos_in_a_short_name_are_too_many() -> None:
    # "kitchen" (7 letters) tolerates one typo; these are two edits away (one of them the first letter)
    for text in ("the zztchen", "the zitchzn"):
        assert parse_utterance(text, ("kitchen", "lab"), warn=False) is None
    assert parse_utterance("the zitchen", ("kitchen", "lab"), warn=False) == "kitchen"


def test_utterances_come_in_upper_capitalised_and_plain_case() -> None:
    import numpy as np

    from dmarm_gym.envs.labels import UtteranceGenerator

    gen = UtteranceGenerator(PLACES, 1.0, typo_prob=0.0)
    rng = np.random.default_rng(3)
    texts = [gen.utter("kitchen", rng) for _ in range(400)]
    upper = sum(t.isupper() for t in texts)
    assert 30 <= upper <= 90                   # 15 % of 400 is 60 (binomial s.d. 7)
    assert sum(t == t.lower() for t in texts) >= 200   # 70 % plain
