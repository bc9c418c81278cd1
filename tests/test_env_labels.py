"""Utterance parser and generator (the simulated speech-to-text labels)."""

from __future__ import annotations

import uuid
import warnings

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from dmarm_gym.envs.labels import UnrecognisedUtteranceWarning, UtteranceGenerator, parse_utterance

OFFICE = ("study area", "corridor", "rest area")
OFFICE_B = ("lab", "hallway", "kitchen")


@pytest.mark.parametrize(
    ("text", "expected"),
    [
        ("this is the corridor", "corridor"),
        ("we are in the rest area", "rest area"),
        ("We're in the REST AREA!", "rest area"),
        ("  Now entering the study area...  ", "study area"),
        ("the study", "study area"),  # a word only one place has is enough
        ("restarea", "rest area"),
        ("corridr", "corridor"),  # one typo
        ("this is the coridoor", "corridor"),  # two edits in a long word
        ("stdy area", "study area"),
        ("the rset area here", "rest area"),  # swapped letters
    ],
)
def test_recognised_variations(text: str, expected: str) -> None:
    assert parse_utterance(text, OFFICE, warn=False) == expected


@pytest.mark.parametrize(
    ("text", "expected"),
    [("this is the lab", "lab"), ("Hallway!", "hallway"), ("we are in the kitchn", "kitchen")],
)
def test_other_floor_names(text: str, expected: str) -> None:
    assert parse_utterance(text, OFFICE_B, warn=False) == expected


@pytest.mark.parametrize(
    "text",
    ["", "hmm", "can you hear me", "this area", "this is not the corridor", "this isn't the rest area",
     "the corridor or the rest area"],
)
def test_unrecognised_negated_or_ambiguous(text: str) -> None:
    assert parse_utterance(text, OFFICE, warn=False) is None


def test_unrecognised_warns_once_per_distinct_text() -> None:
    text = f"banana {uuid.uuid4().hex}"
    other = f"pineapple {uuid.uuid4().hex}"
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        assert parse_utterance(text, OFFICE) is None
        assert parse_utterance(text, OFFICE) is None
        assert parse_utterance(other, OFFICE) is None
        assert parse_utterance("this is the corridor", OFFICE) == "corridor"
    msgs = [str(w.message) for w in caught if issubclass(w.category, UnrecognisedUtteranceWarning)]
    assert len(msgs) == 2
    assert text in msgs[0] and "corridor" in msgs[0]  # names the text and the known places
    assert other in msgs[1]


def test_bad_arguments() -> None:
    with pytest.raises(TypeError, match="text"):
        parse_utterance(3, OFFICE)  # type: ignore[arg-type]
    with pytest.raises(TypeError, match="places"):
        parse_utterance("corridor", "corridor")
    with pytest.raises(ValueError, match="places"):
        parse_utterance("corridor", ())
    with pytest.raises(ValueError, match="no letters"):
        parse_utterance("corridor", ("corridor", "!!"))


@settings(max_examples=60, deadline=None)
@given(st.integers(0, 2**32 - 1), st.sampled_from([OFFICE, OFFICE_B]), st.floats(0.0, 1.0))
def test_generated_utterances_parse_back(seed: int, places: tuple[str, ...], typo: float) -> None:
    gen = UtteranceGenerator(places, rate=1.0, typo_prob=typo)
    rng = np.random.default_rng(seed)
    for i in range(30):
        region = places[i % len(places)]
        text = gen.utter(region, rng)
        assert parse_utterance(text, places, warn=False) == region, text


def test_garbled_utterances_are_skipped() -> None:
    gen = UtteranceGenerator(OFFICE, rate=1.0, garble_prob=1.0)
    rng = np.random.default_rng(0)
    texts = {gen.utter("corridor", rng) for _ in range(50)}
    assert all(parse_utterance(t, OFFICE, warn=False) is None for t in texts)


def test_generator_rate_and_silence() -> None:
    gen = UtteranceGenerator(OFFICE, rate=0.5, dt=0.1)
    rng = np.random.default_rng(1)
    n = 40_000
    spoken = sum(gen.maybe_utter("corridor", rng) is not None for _ in range(n))
    expected = 1.0 - np.exp(-0.05)
    assert abs(spoken / n - expected) < 4 * np.sqrt(expected / n)
    assert all(gen.maybe_utter(None, rng) is None for _ in range(2000))
    with pytest.raises(ValueError, match="unknown region"):
        gen.utter("kitchen", rng)
    with pytest.raises(ValueError, match="rate"):
        UtteranceGenerator(OFFICE, rate=-1.0)


def test_generator_is_deterministic_under_a_seed() -> None:
    gen = UtteranceGenerator(OFFICE, rate=2.0, typo_prob=0.5)
    a = [gen.maybe_utter("rest area", np.random.default_rng(7)) for _ in range(1)]
    r1, r2 = np.random.default_rng(7), np.random.default_rng(7)
    s1 = [gen.maybe_utter("rest area", r1) for _ in range(200)]
    s2 = [gen.maybe_utter("rest area", r2) for _ in range(200)]
    assert s1 == s2 and a[0] == s1[0]
    assert len(set(t for t in s1 if t)) > 5  # phrasing actually varies


@pytest.mark.parametrize(
    ("text", "expected"),
    [
        ("this is corridor b", "corridor b"),
        ("this is the corridor", "corridor"),
        ("the corridr", "corridor"),
        ("corridorb", "corridor b"),
        ("coridor b", "corridor b"),
    ],
)
def test_names_inside_longer_names(text: str, expected: str) -> None:
    assert parse_utterance(text, ("corridor", "corridor b"), warn=False) == expected
