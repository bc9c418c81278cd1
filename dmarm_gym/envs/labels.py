"""Sparse place labels as free-text utterances, like the paper's speech-to-text app.

:class:`UtteranceGenerator` speaks about the ground-truth region at a configurable rate, with
simple variations (phrasing, case, punctuation, one-letter typos) and optionally unintelligible
utterances. :func:`parse_utterance` turns such text back into one of the floor's place names.
"""

from __future__ import annotations

import functools
import re
import warnings
from collections.abc import Sequence

import numpy as np

__all__ = [
    "UnrecognisedUtteranceWarning",
    "UtteranceGenerator",
    "parse_utterance",
]


class UnrecognisedUtteranceWarning(UserWarning):
    """An utterance named no known place (or was ambiguous or negated) and was skipped."""


_NEGATIONS = frozenset({"not", "no", "isnt", "arent", "never", "nope"})
_MAX_WARNED = 10_000
_warned: set[str] = set()


def _tokens(text: str) -> list[str]:
    text = text.lower().replace("'", "").replace("\u2019", "")
    return re.findall(r"[a-z0-9]+", text)


def _edit_distance(a: str, b: str, limit: int) -> int:
    """Optimal-string-alignment distance of ``a`` and ``b`` (insert, delete, substitute, swap).

    Returns ``limit + 1`` as soon as the distance is known to exceed ``limit``.
    """
    if abs(len(a) - len(b)) > limit:
        return limit + 1
    prev2: list[int] = []
    prev = list(range(len(b) + 1))
    for i in range(1, len(a) + 1):
        cur = [i] + [0] * len(b)
        for j in range(1, len(b) + 1):
            cost = 0 if a[i - 1] == b[j - 1] else 1
            cur[j] = min(prev[j] + 1, cur[j - 1] + 1, prev[j - 1] + cost)
            if i > 1 and j > 1 and a[i - 1] == b[j - 2] and a[i - 2] == b[j - 1]:
                cur[j] = min(cur[j], prev2[j - 2] + 1)
        if min(cur) > limit:
            return limit + 1
        prev2, prev = prev, cur
    return prev[-1]


def _typo_distance(word: str, target: str, min_len: int = 4) -> int | None:
    """Edits between ``word`` and ``target`` if it is at most one typo (two for 8+ letters), else None."""
    if word == target:
        return 0
    if len(target) < min_len:
        return None
    limit = 2 if len(target) >= 8 else 1
    d = _edit_distance(word, target, limit)
    return d if d <= limit else None


def _place_score(words: list[str], place: tuple[str, ...], distinctive: frozenset[str]) -> tuple[int, int]:
    """How well ``words`` name ``place`` as ``(level, -edits)``; higher is better.

    Levels: 0 not named, 1 a word only this place has ("study"), 2 the name written as one word
    ("restarea"), 2 + len(name) the name itself (longer names win over names they contain).
    """
    n = len(place)
    best: tuple[int, int] = (0, 0)
    for i in range(len(words) - n + 1):
        ds = [_typo_distance(words[i + k], place[k]) for k in range(n)]
        if all(d is not None for d in ds):
            best = max(best, (2 + n, -sum(ds)))  # type: ignore[arg-type]
    if n > 1:
        joined = "".join(place)
        for w in words:
            d = _typo_distance(w, joined)
            if d is not None and w not in place:
                best = max(best, (2 + n if d == 0 else 2, -d))
    if best[0] == 0:
        for token in distinctive:
            for w in words:
                d = _typo_distance(w, token, min_len=5)
                if d is not None:
                    best = max(best, (1, -d))
    return best


def _contains(longer: tuple[str, ...], shorter: tuple[str, ...]) -> bool:
    n = len(shorter)
    return len(longer) > n and any(longer[i : i + n] == shorter for i in range(len(longer) - n + 1))


@functools.lru_cache(maxsize=4096)
def _parse(text: str, places: tuple[str, ...]) -> tuple[str | None, str]:
    words = _tokens(text)
    if not words:
        return None, "empty utterance"
    if any(w in _NEGATIONS for w in words):
        return None, "negated utterance"
    split = [tuple(_tokens(p)) for p in places]
    scores = []
    for i, tokens in enumerate(split):
        others = {t for j, ts in enumerate(split) if j != i for t in ts}
        distinctive = frozenset(t for t in tokens if t not in others)
        scores.append(_place_score(words, tokens, distinctive))
    best = max(scores)
    if best[0] == 0:
        return None, "no known place named"
    # two different places named in full ("the corridor or the rest area") is ambiguous; a name
    # inside a longer one ("corridor" in "corridor b") is not
    full = [i for i, sc in enumerate(scores) if sc[0] >= 3]
    full = [i for i in full if not any(j != i and _contains(split[j], split[i]) for j in full)]
    if len(full) > 1:
        return None, f"ambiguous between {[places[i] for i in full]}"
    winners = [p for p, sc in zip(places, scores, strict=True) if sc == best]
    if len(winners) > 1:
        return None, f"ambiguous between {winners}"
    return winners[0], ""


def parse_utterance(text: str, places: Sequence[str], *, warn: bool = True) -> str | None:
    """Return the place named by a free-text utterance, or None if it names none.

    Case, punctuation, filler words and one typo per word (two for long words) are tolerated;
    "this is the corridor", "We're in the REST AREA!" and "corridr" all parse. A word that
    appears in only one place name ("study" for "study area") suffices. Negated, ambiguous or
    unrecognised text returns None and, if ``warn``, emits one
    :class:`UnrecognisedUtteranceWarning` per distinct text.

    :param text: the utterance.
    :param places: the known place names (e.g. ``floor.place_names``).
    :param warn: warn (once per distinct text) when the text is skipped.
    :return: one of ``places`` or None.
    :raises TypeError: if ``text`` is not a str or a place is not a str.
    :raises ValueError: if ``places`` is empty or a place name has no letters or digits.
    """
    if not isinstance(text, str):
        raise TypeError(f"text must be a str, got {type(text).__name__}")
    if isinstance(places, str):
        raise TypeError("places must be a sequence of place names, not a single str")
    places = tuple(places)
    if not places:
        raise ValueError("places must not be empty")
    for p in places:
        if not isinstance(p, str):
            raise TypeError(f"places must contain str, got {type(p).__name__}")
        if not _tokens(p):
            raise ValueError(f"place name {p!r} has no letters or digits")
    label, reason = _parse(text, places)
    if label is None and warn and text not in _warned:
        if len(_warned) < _MAX_WARNED:
            _warned.add(text)
        warnings.warn(
            f"skipped utterance {text!r}: {reason} (known places: {list(places)})",
            UnrecognisedUtteranceWarning,
            stacklevel=2,
        )
    return label


_TEMPLATES = (
    "this is the {}",
    "we are in the {}",
    "we're in the {}",
    "now we are in the {}",
    "here is the {}",
    "you are in the {}",
    "entering the {}",
    "welcome to the {}",
    "ok this is {}",
    "{}",
    "the {} here",
)
_GARBLE = (
    "uh hang on",
    "can you hear me",
    "hmm",
    "what was that",
    "wait a second",
    "sorry say again",
)
_LETTERS = "abcdefghijklmnopqrstuvwxyz"


class UtteranceGenerator:
    """Speak about the robot's current region at random times, like a person with a phone app.

    :param places: the floor's place names.
    :param rate: mean utterances per second while the robot is inside a region.
    :param dt: seconds per control step.
    :param typo_prob: probability that an utterance has one typo in the place name.
    :param garble_prob: probability that an utterance is unintelligible (names no place).
    """

    def __init__(
        self,
        places: Sequence[str],
        rate: float,
        dt: float = 0.1,
        typo_prob: float = 0.2,
        garble_prob: float = 0.0,
    ) -> None:
        if not places:
            raise ValueError("places must not be empty")
        if not (rate >= 0.0 and dt > 0.0):
            raise ValueError(f"rate must be >= 0 and dt > 0, got rate={rate}, dt={dt}")
        if not (0.0 <= typo_prob <= 1.0 and 0.0 <= garble_prob <= 1.0):
            raise ValueError("typo_prob and garble_prob must be in [0, 1]")
        self.places = tuple(places)
        self.p_speak = float(1.0 - np.exp(-rate * dt))
        self.typo_prob = float(typo_prob)
        self.garble_prob = float(garble_prob)

    def maybe_utter(self, region: str | None, rng: np.random.Generator) -> str | None:
        """Return an utterance about ``region`` with probability ``1 - exp(-rate * dt)``, else None.

        :param region: the ground-truth place name (None outside every region: silence).
        :param rng: the random generator (one draw when silent).
        """
        if rng.random() >= self.p_speak or region is None:
            return None
        return self.utter(region, rng)

    def utter(self, region: str, rng: np.random.Generator) -> str:
        """Return one utterance naming ``region`` (or an unintelligible one, see ``garble_prob``)."""
        if region not in self.places:
            raise ValueError(f"unknown region {region!r}; known places: {list(self.places)}")
        if rng.random() < self.garble_prob:
            return _GARBLE[int(rng.integers(len(_GARBLE)))]
        name = region
        words = name.split()
        if len(words) > 1 and rng.random() < 0.1:
            name = "".join(words)  # "restarea"
        if rng.random() < self.typo_prob:
            name = self._typo(name, rng)
        text = _TEMPLATES[int(rng.integers(len(_TEMPLATES)))].format(name)
        style = rng.random()
        if style < 0.15:
            text = text.upper()
        elif style < 0.3:
            text = text.capitalize()
        return text + ("", ".", "!", "...")[int(rng.integers(4))]

    @staticmethod
    def _typo(name: str, rng: np.random.Generator) -> str:
        """Apply one typo (drop, double, swap or replace a letter) to a word of 4+ letters."""
        words = name.split()
        candidates = [i for i, w in enumerate(words) if len(w) >= 4]
        if not candidates:
            return name
        i = candidates[int(rng.integers(len(candidates)))]
        w = words[i]
        k = int(rng.integers(1, len(w) - 1))  # keep the first and last letters
        kind = int(rng.integers(4))
        if kind == 0:
            w = w[:k] + w[k + 1 :]
        elif kind == 1:
            w = w[:k] + w[k] + w[k:]
        elif kind == 2:
            w = w[:k] + w[k + 1] + w[k] + w[k + 2 :]
        else:
            w = w[:k] + _LETTERS[int(rng.integers(26))] + w[k + 1 :]
        words[i] = w
        return " ".join(words)
