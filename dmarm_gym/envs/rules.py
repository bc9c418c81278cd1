"""Place rules the simulated user speaks ("this is a quiet zone", "keep out of here",
"the kitchen is busy now") and the map learns through its semantic layer.

A rule is one of :data:`RULES`:

* ``"slow"``: a speed limit (quiet zones, "slow down here"); driving faster than the limit for
  more than a tolerance is a rule violation;
* ``"no-go"``: the place must not be entered; the planner avoids it, entering it is a violation;
* ``"busy"``: the place is crowded (more people in it); contacts there cost more.

:func:`parse_rule` reads a rule (and, optionally, the place it names) from free text.
:class:`RuleSpeaker` utters the true rules of the place the robot is in, like the place-label
speaker of :mod:`dmarm_gym.envs.labels`. :class:`PlaceRules` is what the robot knows: votes of
heard rules attached to places, either the place the utterance names or, when it names none,
the place the semantic map believes the robot is in. It is stored in the map file
(``DMARM.meta["place_rules"]``), so a policy sees a rule only through the map.
"""

from __future__ import annotations

import re
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

__all__ = [
    "FLOOR_RULES",
    "RULES",
    "PlaceRules",
    "RuleSpeaker",
    "check_rules",
    "default_rules",
    "parse_rule",
]

#: the rule kinds, in the order of the observation's rule vectors
RULES: tuple[str, ...] = ("slow", "no-go", "busy")

#: bundled floor -> {place: rules}: the ground truth the simulated user knows. The look-alike
#: rooms and corridors differ in their rules (meeting room 1 is quiet, meeting room 2 is not;
#: the south corridor is slow, the north one is not), so the laser cannot tell them apart.
FLOOR_RULES: dict[str, dict[str, tuple[str, ...]]] = {
    "office_loop": {
        "meeting room 1": ("slow",),
        "south corridor": ("slow",),
        "server room": ("no-go",),
        "kitchen": ("busy",),
    },
    "office_wings": {
        "main corridor": ("slow",),
        "office a": ("slow",),
        "copy room": ("no-go",),
        "workshop": ("busy",),
    },
}

def default_rules(floor: Any) -> dict[str, tuple[str, ...]]:
    """The ground-truth rules of a floor (a :class:`~dmarm_gym.world.Floor`): its entry in
    :data:`FLOOR_RULES`, else, on a generated floor, a slow south corridor (its north corridor
    is the look-alike without the rule); none on other floors."""
    if floor.name in FLOOR_RULES:
        return dict(FLOOR_RULES[floor.name])
    if "south corridor" in floor.place_names and "north corridor" in floor.place_names:
        return {"south corridor": ("slow",)}
    return {}


_PHRASES: dict[str, tuple[str, ...]] = {
    "slow": (
        "this is a quiet zone",
        "slow down here",
        "please drive slowly here",
        "quiet please, people are working here",
        "go slow in here",
        "the {} is a quiet zone",
        "slow down in the {}",
    ),
    "no-go": (
        "do not enter here",
        "keep out of here",
        "no robots allowed in here",
        "this room is off limits",
        "stay out of the {}",
        "the {} is off limits",
    ),
    "busy": (
        "it is busy here now",
        "this place is crowded",
        "lots of people here right now",
        "the {} is busy now",
        "careful, the {} is crowded",
    ),
}

# words that signal each rule (checked in this order; a text signalling two rules is ambiguous)
_SIGNALS: dict[str, tuple[tuple[str, ...], ...]] = {
    "slow": (("quiet",), ("slow",), ("slowly",), ("slower",)),
    "no-go": (("keep", "out"), ("stay", "out"), ("off", "limits"), ("do", "not", "enter"),
              ("dont", "enter"), ("no", "robots"), ("forbidden",), ("no", "entry")),
    "busy": (("busy",), ("crowded",), ("crowd",), ("lots", "of", "people"), ("many", "people")),
}
_NEGATIONS = frozenset({"not", "no", "isnt", "arent", "never", "nope", "dont", "anymore", "longer"})


def _tokens(text: str) -> list[str]:
    text = text.lower().replace("'", "").replace("\u2019", "")
    return re.findall(r"[a-z0-9]+", text)


def _has(words: list[str], phrase: tuple[str, ...]) -> tuple[bool, set[int]]:
    n = len(phrase)
    for i in range(len(words) - n + 1):
        if tuple(words[i:i + n]) == phrase:
            return True, set(range(i, i + n))
    return False, set()


def parse_rule(text: str, places: Sequence[str] = ()) -> tuple[str | None, str | None]:
    """The rule a free-text utterance states, and the place it names (if any).

    "slow down here" -> ``("slow", None)``; "the kitchen is busy now" with the kitchen among
    ``places`` -> ``("busy", "kitchen")``. A negated statement ("this is no longer a quiet
    zone"), text that states two different rules or none gives ``(None, None)``.

    :param text: the utterance.
    :param places: the known place names (for a named place; one typo per word tolerated).
    :raises TypeError: if ``text`` is not a str.
    """
    if not isinstance(text, str):
        raise TypeError(f"text must be a str, got {type(text).__name__}")
    words = _tokens(text)
    found: list[str] = []
    used: set[int] = set()
    for rule, phrases in _SIGNALS.items():
        for phrase in phrases:
            ok, idx = _has(words, phrase)
            if ok:
                found.append(rule)
                used |= idx
                break
    if len(found) != 1:
        return None, None
    # a negation outside the rule's own words ("no robots", "do not enter") negates the rule
    if any(w in _NEGATIONS for i, w in enumerate(words) if i not in used):
        return None, None
    place = None
    if places:
        from dmarm_gym.envs.labels import parse_utterance

        place = parse_utterance(text, places, warn=False)
    return found[0], place


def check_rules(rules: Mapping[str, Any], places: Sequence[str], key: str = "place_rules") -> dict[str, tuple[str, ...]]:
    """Validate a ``{place: [rule, ...]}`` mapping against the floor's places and :data:`RULES`.

    :raises TypeError: if it is not a mapping of str to lists of str.
    :raises ValueError: on an unknown place or rule (the message names it and lists the known ones).
    """
    if not isinstance(rules, Mapping):
        raise TypeError(f"config[{key!r}] must be a dict {{place: [rule, ...]}}, got {type(rules).__name__}")
    out: dict[str, tuple[str, ...]] = {}
    for place, kinds in rules.items():
        if not isinstance(place, str):
            raise TypeError(f"config[{key!r}] keys must be place names (str), got {place!r}")
        if place not in places:
            raise ValueError(f"config[{key!r}] names unknown place {place!r}; known places: {list(places)}")
        if isinstance(kinds, str) or not hasattr(kinds, "__iter__"):
            raise TypeError(f"config[{key!r}][{place!r}] must be a list of rules, got {kinds!r}")
        kinds = tuple(kinds)
        bad = [k for k in kinds if k not in RULES]
        if bad:
            raise ValueError(f"config[{key!r}][{place!r}] has unknown rule(s) {bad}; known rules: {list(RULES)}")
        out[place] = kinds
    return out


class RuleSpeaker:
    """Utter the true rules of the robot's region at random times.

    :param rules: ground truth ``{place: (rule, ...)}``.
    :param rate: mean rule utterances per second while the robot is in a place with rules.
    :param dt: seconds per control step.
    :param name_prob: probability that an utterance names the place ("the kitchen is busy now").
    """

    def __init__(self, rules: Mapping[str, Sequence[str]], rate: float = 0.3, dt: float = 0.1,
                 name_prob: float = 0.3) -> None:
        if not (rate >= 0.0 and dt > 0.0 and 0.0 <= name_prob <= 1.0):
            raise ValueError(f"rate must be >= 0, dt > 0 and name_prob in [0, 1], got {rate}, {dt}, {name_prob}")
        self.rules = {p: tuple(r) for p, r in rules.items() if r}
        self.p_speak = float(1.0 - np.exp(-rate * dt))
        self.name_prob = float(name_prob)

    def maybe_utter(self, region: str | None, rng: np.random.Generator) -> str | None:
        """A rule utterance about ``region`` with probability ``1 - exp(-rate * dt)`` if it has
        rules, else None (one draw per call, so the stream does not depend on the region)."""
        u = rng.random()
        kinds = self.rules.get(region) if region is not None else None
        if u >= self.p_speak or not kinds:
            return None
        rule = kinds[int(rng.integers(len(kinds)))]
        named = [p for p in _PHRASES[rule] if "{}" in p]
        plain = [p for p in _PHRASES[rule] if "{}" not in p]
        if rng.random() < self.name_prob:
            return named[int(rng.integers(len(named)))].format(region)
        return plain[int(rng.integers(len(plain)))]


class PlaceRules:
    """What the robot knows of the place rules, from what it heard where.

    A rule utterance that names a place ("the kitchen is busy now") is firm evidence for that
    place. One that does not ("slow down here") is a vote for the place the map believes the
    robot is in. Votes are weighed against exposure, the seconds the map believed the robot was
    in each place while the user was speaking rules, at the user's ``rate``: a place whose
    rule was heard about as often as the user speaks it has strength 1, and a place that got a
    few stray votes while the map confused it with a ruled look-alike gets the share of its
    time that the confusion lasted.

    :param places: the map's place labels.
    :param rate: the speaker's rule utterances per second (:class:`RuleSpeaker`'s ``rate``).
    """

    #: votes a place must get before its strength can reach 1 (stray votes in a place seen
    #: only briefly stay weak)
    MIN_VOTES = 3.0

    def __init__(self, places: Sequence[str], rate: float = 0.3) -> None:
        if not (isinstance(rate, (int, float)) and np.isfinite(rate) and rate > 0):
            raise ValueError(f"rate must be a finite number > 0, got {rate!r}")
        self.places = tuple(places)
        self.rate = float(rate)
        self._index = {p: i for i, p in enumerate(self.places)}
        self.votes = np.zeros((len(self.places), len(RULES)), dtype=np.float64)
        self.named = np.zeros((len(self.places), len(RULES)), dtype=np.float64)
        self.exposure = np.zeros(len(self.places), dtype=np.float64)

    def expose(self, believed_place: str | None, seconds: float) -> None:
        """Count ``seconds`` of listening while the map believed the robot was in ``believed_place``."""
        i = self._index.get(believed_place) if believed_place is not None else None
        if i is not None:
            self.exposure[i] += float(seconds)

    def hear(self, text: str, believed_place: str | None) -> tuple[str, str] | None:
        """Attach the rule of ``text`` to the place it names, else to ``believed_place`` (the
        map's belief where the robot is). Return ``(rule, place)`` or None if nothing attached."""
        rule, named = parse_rule(text, self.places)
        place = named if named is not None else believed_place
        if rule is None or place is None or place not in self._index:
            return None
        target = self.named if named is not None else self.votes
        target[self._index[place], RULES.index(rule)] += 1.0
        return rule, place

    def strengths(self) -> np.ndarray:
        """``(n_places, n_rules)`` in [0, 1]: 1 where a rule was named for the place, else the
        place's votes over the votes expected at ``rate`` in its exposure (at least
        :attr:`MIN_VOTES`)."""
        expected = np.maximum(self.rate * self.exposure[:, None], self.MIN_VOTES)
        s = self.votes / expected
        s = np.where(self.named > 0, 1.0, s)
        return np.clip(s, 0.0, 1.0)

    def known(self, threshold: float = 0.5) -> dict[str, tuple[str, ...]]:
        """``{place: rules}`` whose strength is at least ``threshold``."""
        s = self.strengths()
        out = {}
        for i, p in enumerate(self.places):
            kinds = tuple(r for j, r in enumerate(RULES) if s[i, j] >= threshold)
            if kinds:
                out[p] = kinds
        return out

    def to_meta(self) -> dict[str, Any]:
        """JSON-friendly state (``DMARM.meta["place_rules"]``)."""
        def table(a: np.ndarray) -> dict[str, dict[str, float]]:
            return {p: {r: float(a[i, j]) for j, r in enumerate(RULES) if a[i, j]}
                    for i, p in enumerate(self.places) if a[i].any()}

        return {"rate": self.rate, "votes": table(self.votes), "named": table(self.named),
                "exposure": {p: float(self.exposure[i]) for i, p in enumerate(self.places) if self.exposure[i]}}

    @classmethod
    def from_meta(cls, places: Sequence[str], meta: Any) -> PlaceRules:
        """Rebuild from :meth:`to_meta` (None or {} gives no rules).

        :raises ValueError: on a malformed entry (unknown place or rule, negative counts).
        """
        if meta is None or meta == {}:
            return cls(places)
        if not isinstance(meta, Mapping):
            raise ValueError(f"map meta 'place_rules' must be an object, got {type(meta).__name__}")
        unknown = set(meta) - {"rate", "votes", "named", "exposure"}
        if unknown:
            raise ValueError(f"map meta 'place_rules' has unknown key(s) {sorted(unknown)}")
        rate = meta.get("rate", 0.3)
        try:
            out = cls(places, rate=rate)
        except ValueError as exc:
            raise ValueError(f"map meta 'place_rules': {exc}") from None

        def count(where: str, n: Any) -> float:
            if isinstance(n, bool) or not isinstance(n, (int, float)) or not np.isfinite(n) or n < 0:
                raise ValueError(f"map meta 'place_rules' {where} must be a number >= 0, got {n!r}")
            return float(n)

        def place_index(where: str, place: Any) -> int:
            if place not in out._index:
                raise ValueError(f"map meta 'place_rules' {where} names unknown place {place!r}")
            return out._index[place]

        for name, array in (("votes", out.votes), ("named", out.named)):
            table = meta.get(name, {})
            if not isinstance(table, Mapping):
                raise ValueError(f"map meta 'place_rules'[{name!r}] must be an object")
            for place, votes in table.items():
                i = place_index(f"[{name!r}]", place)
                if not isinstance(votes, Mapping):
                    raise ValueError(f"map meta 'place_rules'[{name!r}][{place!r}] must be an object")
                for rule, n in votes.items():
                    if rule not in RULES:
                        raise ValueError(f"map meta 'place_rules'[{name!r}][{place!r}] has unknown rule {rule!r}")
                    array[i, RULES.index(rule)] = count(f"[{name!r}][{place!r}][{rule!r}]", n)
        exposure = meta.get("exposure", {})
        if not isinstance(exposure, Mapping):
            raise ValueError("map meta 'place_rules'['exposure'] must be an object")
        for place, n in exposure.items():
            out.exposure[place_index("['exposure']", place)] = count(f"['exposure'][{place!r}]", n)
        return out
