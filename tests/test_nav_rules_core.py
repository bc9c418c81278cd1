"""envs/rules.py at its edges: the speaker's rate and naming, the parser's signals and
negations, each check of ``check_rules``, ``PlaceRules`` and its map-meta form, and the default
rules of generated floors, with values worked out by hand."""

from __future__ import annotations

import math
import types

import numpy as np
import pytest

from dmarm_gym.envs.rules import (
    RULES,
    PlaceRules,
    RuleSpeaker,
    check_rules,
    default_rules,
    parse_rule,
)

PLACES = ("lobby", "kitchen", "meeting room 1", "south corridor")


class _Rng:
    """A stand-in generator: ``random()`` and ``integers(n)`` return scripted values."""

    def __init__(self, randoms: list[float], ints: list[int] | None = None) -> None:
        self.randoms, self.ints, self.asked = list(randoms), list(ints or []), []

    def random(self) -> float:
        return self.randoms.pop(0)

    def integers(self, n: int) -> int:
        self.asked.append(n)
        return self.ints.pop(0)


def test_speaker_probability_and_checks() -> None:
    s = RuleSpeaker({"kitchen": ("busy",), "lobby": ()}, rate=2.0, dt=0.25, name_prob=0.4)
    assert s.p_speak == pytest.approx(1.0 - math.exp(-0.5))
    assert s.rules == {"kitchen": ("busy",)}            # places without rules are dropped
    assert s.name_prob == 0.4
    assert RuleSpeaker({}, rate=0.0).p_speak == 0.0
    for kw in ({"rate": -0.1}, {"dt": 0.0}, {"dt": -1.0}, {"name_prob": -0.01}, {"name_prob": 1.01},
               {"rate": math.nan}):
        with pytest.raises(ValueError, match=r"rate must be >= 0, dt > 0 and name_prob in \[0, 1\]"):
            RuleSpeaker({}, **kw)
    RuleSpeaker({}, name_prob=0.0)
    RuleSpeaker({}, name_prob=1.0)


def test_speaker_draws_one_number_per_call_and_names_the_place_below_name_prob() -> None:
    s = RuleSpeaker({"kitchen": ("busy",), "lab": ("slow", "no-go")}, rate=1.0, dt=0.1, name_prob=0.3)
    p = s.p_speak
    rng = _Rng([p, 0.0, p - 1e-9])
    assert s.maybe_utter("kitchen", rng) is None            # u = p_speak: silent
    assert s.maybe_utter(None, rng) is None and s.maybe_utter("hall", _Rng([0.0])) is None
    assert rng.randoms == [p - 1e-9] and rng.asked == []    # one draw each, no more
    # speaks: rule index 1 of lab ("no-go"), then u = 0.29 < 0.3: a named phrase, the second one
    rng = _Rng([0.0, 0.29], [1, 1])
    text = s.maybe_utter("lab", rng)
    assert text == "the lab is off limits" and rng.asked == [2, 2]
    assert parse_rule(text, ("lab",)) == ("no-go", "lab")
    # u = 0.3 is not below name_prob: a plain phrase, the third of the three busy ones
    rng = _Rng([0.0, 0.3], [0, 2])
    assert s.maybe_utter("kitchen", rng) == "lots of people here right now" and rng.asked == [1, 3]


@pytest.mark.parametrize("text, expected", [
    ("Don't enter, please", ("no-go", None)),            # apostrophes are dropped: "dont enter"
    ("Don\u2019t enter", ("no-go", None)),
    ("entry forbidden", ("no-go", None)),
    ("no entry", ("no-go", None)),
    ("stay out of the kitchen", ("no-go", "kitchen")),
    ("it's off limits", ("no-go", None)),
    ("many people in here", ("busy", None)),
    ("a crowd gathers", ("busy", None)),
    ("go slower", ("slow", None)),
    ("QUIET", ("slow", None)),
    ("keep it out", (None, None)),                        # "keep", "out" not adjacent
    ("it isnt quiet", (None, None)),
    ("the kitchen arent crowded", (None, None)),
    ("never slow", (None, None)),
    ("nope, busy", (None, None)),
    ("slow anymore", (None, None)),
    ("quiet please, no longer", (None, None)),
    ("busy busy", ("busy", None)),                       # the same rule twice is one rule
])
def test_parse_rule_signals_and_negations(text: str, expected: tuple) -> None:
    assert parse_rule(text, PLACES) == expected


def test_parse_rule_without_places_names_none() -> None:
    assert parse_rule("the kitchen is busy now") == ("busy", None)
    assert parse_rule("the kitchen is busy now", ()) == ("busy", None)


def test_check_rules_each_check() -> None:
    with pytest.raises(TypeError, match=r"config\['place_rules'\] must be a dict \{place: \[rule, ...\]\}, got list"):
        check_rules([("kitchen", ["busy"])], PLACES)
    with pytest.raises(TypeError, match=r"config\['rules'\] keys must be place names \(str\), got 3"):
        check_rules({3: ["busy"]}, PLACES, key="rules")
    for bad in ("busy", 3, None):
        with pytest.raises(TypeError, match=r"config\['place_rules'\]\['kitchen'\] must be a list of rules"):
            check_rules({"kitchen": bad}, PLACES)
    with pytest.raises(ValueError, match=r"\['kitchen'\] has unknown rule\(s\) \['loud'\]; known rules: "
                                         r"\['slow', 'no-go', 'busy'\]"):
        check_rules({"kitchen": ["busy", "loud"]}, PLACES)
    with pytest.raises(ValueError, match=r"names unknown place 'attic'; known places: \['lobby'"):
        check_rules({"attic": []}, PLACES)
    assert check_rules({"kitchen": ("busy", "slow"), "lobby": []}, PLACES) == {"kitchen": ("busy", "slow"), "lobby": ()}
    assert check_rules({}, PLACES) == {}


def test_place_rules_rate_exposure_and_thresholds() -> None:
    for bad in (0, -1.0, math.inf, math.nan, "0.3", None):
        with pytest.raises(ValueError, match="rate must be a finite number > 0"):
            PlaceRules(PLACES, rate=bad)
    k = PlaceRules(PLACES, rate=0.5)
    k.expose("south corridor", 8.0)
    k.expose("south corridor", 4.0)                       # 12 s: 6 votes expected
    k.expose("attic", 100.0)                             # not a place of the map: ignored
    k.expose(None, 100.0)
    np.testing.assert_array_equal(k.exposure, [0.0, 0.0, 0.0, 12.0])
    for _ in range(3):
        k.hear("slow down here", "south corridor")
    assert k.hear("slow down here", None) is None and k.hear("slow down here", "attic") is None
    assert k.hear("slow down in the attic", "lobby") == ("slow", "lobby")       # no place named: the belief
    k.hear("this is a quiet zone", "lobby")
    k.hear("it is busy here now", "lobby")
    s = k.strengths()
    assert s[3, 0] == pytest.approx(0.5)                  # 3 / (0.5 * 12)
    assert s[0, 0] == pytest.approx(2 / 3) and s[0, 2] == pytest.approx(1 / 3)   # MIN_VOTES = 3
    assert k.known() == {"lobby": ("slow",), "south corridor": ("slow",)}        # 0.5 is known
    assert k.known(0.51) == {"lobby": ("slow",)}
    assert k.known(0.3) == {"lobby": ("slow", "busy"), "south corridor": ("slow",)}
    for _ in range(9):
        k.hear("slow down here", "lobby")
    assert k.strengths()[0, 0] == 1.0                     # clipped at 1
    assert PlaceRules.MIN_VOTES == 3.0


def test_place_rules_meta_round_trip_keeps_only_non_zero_entries() -> None:
    k = PlaceRules(PLACES, rate=0.25)
    k.expose("lobby", 2.0)
    k.hear("keep out of here", "lobby")
    k.hear("the kitchen is busy now", "lobby")
    meta = k.to_meta()
    assert meta == {"rate": 0.25, "votes": {"lobby": {"no-go": 1.0}}, "named": {"kitchen": {"busy": 1.0}},
                    "exposure": {"lobby": 2.0}}
    back = PlaceRules.from_meta(PLACES, meta)
    assert back.rate == 0.25 and back.places == PLACES
    for name in ("votes", "named", "exposure"):
        np.testing.assert_array_equal(getattr(back, name), getattr(k, name))
    for empty in (None, {}):
        none = PlaceRules.from_meta(PLACES, empty)
        assert not none.votes.any() and not none.named.any() and none.rate == 0.3
    assert PlaceRules.from_meta(PLACES, {"votes": {"lobby": {"slow": 2}}}).rate == 0.3
    assert PlaceRules.from_meta(PLACES, {"exposure": {"kitchen": 0}}).exposure[1] == 0.0


@pytest.mark.parametrize("meta, match", [
    ("rules", r"map meta 'place_rules' must be an object, got str"),
    ({"rate": -1}, r"map meta 'place_rules': rate must be a finite number > 0"),
    ({"votes": []}, r"map meta 'place_rules'\['votes'\] must be an object"),
    ({"named": 3}, r"map meta 'place_rules'\['named'\] must be an object"),
    ({"named": {"lobby": [1]}}, r"map meta 'place_rules'\['named'\]\['lobby'\] must be an object"),
    ({"named": {"attic": {}}}, r"map meta 'place_rules' \['named'\] names unknown place 'attic'"),
    ({"named": {"lobby": {"loud": 1}}}, r"\['named'\]\['lobby'\] has unknown rule 'loud'"),
    ({"votes": {"lobby": {"slow": True}}}, r"\['votes'\]\['lobby'\]\['slow'\] must be a number >= 0, got True"),
    ({"votes": {"lobby": {"slow": "2"}}}, r"must be a number >= 0, got '2'"),
    ({"votes": {"lobby": {"slow": math.inf}}}, r"must be a number >= 0, got inf"),
    ({"exposure": [1]}, r"map meta 'place_rules'\['exposure'\] must be an object"),
    ({"exposure": {"attic": 1}}, r"\['exposure'\] names unknown place 'attic'"),
    ({"exposure": {"lobby": -0.5}}, r"\['exposure'\]\['lobby'\] must be a number >= 0, got -0.5"),
    ({"rate": 0.3, "votes": {}, "extra": 1, "more": 2}, r"unknown key\(s\) \['extra', 'more'\]"),
])
def test_place_rules_from_bad_meta_names_the_entry(meta: object, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        PlaceRules.from_meta(PLACES, meta)


def test_default_rules_of_generated_and_other_floors() -> None:
    def floor(name: str, places: tuple[str, ...]) -> types.SimpleNamespace:
        return types.SimpleNamespace(name=name, place_names=places)

    assert default_rules(floor("gen", ("lobby", "south corridor", "north corridor"))) == {"south corridor": ("slow",)}
    assert default_rules(floor("gen", ("lobby", "south corridor"))) == {}
    assert default_rules(floor("gen", ("north corridor",))) == {}
    wings = default_rules(floor("office_wings", ()))
    assert wings == {"main corridor": ("slow",), "office a": ("slow",), "copy room": ("no-go",),
                     "workshop": ("busy",)}
    wings["copy room"] = ()
    assert default_rules(floor("office_wings", ()))["copy room"] == ("no-go",)   # a copy each time
    assert RULES == ("slow", "no-go", "busy")
