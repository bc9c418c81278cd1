"""The paper's behaviour-switching rule as a small fuzzy rule base over the semantic map.

Inputs (crisp, one per decision): the place-label belief of the semantic memory, the
memory's novelty, and the nearest laser range in front of and beside the robot. Output: the
mode (``AVOID``/``WALL``/``FAST``). The rule base is Mamdani-style with singleton
consequents: each rule fires with the ``min`` of its antecedent memberships times its weight,
each mode collects the ``max`` of its rules, and the mode with the largest strength wins
(ties go to the safer mode, lowest index first). Memberships are trapezoids evaluated in numpy.

Default rules (paper, Sec. 3: "obstacle avoidance in the study area ... wall following and
fast speed in the corridor"):

====  ===========================================================  =========
rule  if                                                           then
====  ===========================================================  =========
1     place is study area                                          AVOID
2     place is rest area                                           AVOID
3     place is unknown (novelty high)                              AVOID
4     an obstacle is very near ahead                               AVOID
5     place is corridor and front is clear and no wall close       FAST
6     place is corridor and a side wall is close                   WALL
7     place is corridor and front is not clear                     WALL
====  ===========================================================  =========
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from dmarm_gym.agents.base import MODE_NAMES, Policy, mode_index

#: Variables of the rule base, in the order of :meth:`FuzzyRuleBase.evaluate`'s input vector.
VARIABLES: tuple[str, ...] = ("study", "corridor", "rest", "novelty", "front", "side")

#: Trapezoid (a, b, c, d) per (variable, term): 0 below a, rising to 1 at b, 1 until c, 0 after d.
DEFAULT_TERMS: dict[str, dict[str, tuple[float, float, float, float]]] = {
    "study": {"high": (0.35, 0.55, 1.0, 1.0)},
    "corridor": {"high": (0.35, 0.55, 1.0, 1.0)},
    "rest": {"high": (0.35, 0.55, 1.0, 1.0)},
    "novelty": {"high": (0.6, 0.85, 1.0, 1.0)},
    # metres
    "front": {
        "very_near": (0.0, 0.0, 0.25, 0.45),
        "clear": (0.8, 1.5, np.inf, np.inf),
    },
    "side": {"close": (0.0, 0.0, 0.35, 0.6)},
}

#: Rules as data: ((variable, term, negated), ...), mode name, weight.
DEFAULT_RULES: tuple[tuple[tuple[tuple[str, str, bool], ...], str, float], ...] = (
    ((("study", "high", False),), "avoid", 1.0),
    ((("rest", "high", False),), "avoid", 1.0),
    ((("novelty", "high", False),), "avoid", 1.0),
    ((("front", "very_near", False),), "avoid", 1.0),
    ((("corridor", "high", False), ("front", "clear", False), ("side", "close", True)), "fast", 1.0),
    ((("corridor", "high", False), ("side", "close", False)), "wall", 1.0),
    ((("corridor", "high", False), ("front", "clear", True)), "wall", 0.9),
)


def _trapezoids(v: np.ndarray, params: np.ndarray) -> np.ndarray:
    """Memberships of ``v[i]`` in trapezoid ``params[i] = (a, b, c, d)`` (infinite d allowed)."""
    a, b, c, d = params.T
    with np.errstate(invalid="ignore", divide="ignore"):
        rise = np.where(b > a, (v - a) / np.where(b > a, b - a, 1.0), (v >= a).astype(float))
        fall = np.where(d > c, (d - v) / np.where(d > c, d - c, 1.0), (v <= d).astype(float))
    fall = np.where(np.isinf(d), 1.0, fall)
    return np.clip(np.minimum(rise, fall), 0.0, 1.0)


def trapezoid(x: np.ndarray | float, a: float, b: float, c: float, d: float) -> np.ndarray:
    """Trapezoidal membership of ``x``: 0 below ``a``, 1 on ``[b, c]``, 0 above ``d``.

    :raises ValueError: if not ``a <= b <= c <= d``.
    """
    if not a <= b <= c <= d:
        raise ValueError(f"trapezoid needs a <= b <= c <= d, got {(a, b, c, d)}")
    x = np.asarray(x, dtype=np.float64)
    flat = x.reshape(-1)
    params = np.tile(np.array([a, b, c, d], dtype=np.float64), (flat.size, 1))
    return _trapezoids(flat, params).reshape(x.shape)


@dataclass(frozen=True)
class SwitchInputs:
    """Crisp inputs of the switcher for one decision.

    :param belief: place label -> belief in [0, 1] (from the semantic memory).
    :param novelty: 0 (familiar) .. 1 (nothing in the map matches).
    :param front: nearest range ahead (metres).
    :param side: nearest range to either side (metres).
    """

    belief: Mapping[str, float]
    novelty: float
    front: float
    side: float


class FuzzyRuleBase:
    """A Mamdani rule base with singleton (mode) consequents.

    :param terms: variable -> term -> trapezoid ``(a, b, c, d)``.
    :param rules: ``(antecedents, mode, weight)``; antecedents are ``(variable, term, negated)``.
    :param n_modes: number of output modes.
    :raises ValueError: on unknown variables, terms or modes, or bad weights.
    """

    def __init__(
        self,
        terms: Mapping[str, Mapping[str, Sequence[float]]] = DEFAULT_TERMS,
        rules: Sequence[tuple[Sequence[tuple[str, str, bool]], str | int, float]] = DEFAULT_RULES,
        n_modes: int = len(MODE_NAMES),
    ) -> None:
        self.variables = VARIABLES
        self.n_modes = int(n_modes)
        self._term_index: dict[tuple[str, str], int] = {}
        params = []
        owners = []
        for var, var_terms in terms.items():
            if var not in VARIABLES:
                raise ValueError(f"unknown fuzzy variable {var!r}; known: {', '.join(VARIABLES)}")
            for term, abcd in var_terms.items():
                abcd = tuple(float(v) for v in abcd)
                if len(abcd) != 4 or not abcd[0] <= abcd[1] <= abcd[2] <= abcd[3]:
                    raise ValueError(f"term {var}.{term} needs a <= b <= c <= d, got {abcd}")
                self._term_index[(var, term)] = len(params)
                params.append(abcd)
                owners.append(VARIABLES.index(var))
        self._params = np.array(params, dtype=np.float64).reshape(-1, 4)
        self._owner = np.array(owners, dtype=np.int64)
        if not rules:
            raise ValueError("rules must not be empty")
        # Rule matrices: rule r uses term t positively (pos[r, t]) or negated (neg[r, t]).
        n_t = len(params)
        self._pos = np.zeros((len(rules), n_t), dtype=bool)
        self._neg = np.zeros((len(rules), n_t), dtype=bool)
        self._rule_mode = np.zeros(len(rules), dtype=np.int64)
        self._weight = np.zeros(len(rules), dtype=np.float64)
        for r, (antecedents, mode, weight) in enumerate(rules):
            if not antecedents:
                raise ValueError(f"rule {r} has no antecedent")
            for var, term, negated in antecedents:
                if (var, term) not in self._term_index:
                    raise ValueError(f"rule {r} uses unknown term {var}.{term}")
                (self._neg if negated else self._pos)[r, self._term_index[(var, term)]] = True
            m = mode_index(mode)
            if m >= self.n_modes:
                raise ValueError(f"rule {r} mode {m} out of range for {self.n_modes} modes")
            if not 0.0 <= float(weight) <= 1.0:
                raise ValueError(f"rule {r} weight must be in [0, 1], got {weight}")
            self._rule_mode[r] = m
            self._weight[r] = float(weight)
        self.rules = tuple(rules)

    def memberships(self, x: np.ndarray) -> np.ndarray:
        """Membership of every term for the input vector ``x`` (ordered as :data:`VARIABLES`)."""
        return _trapezoids(x[self._owner], self._params)

    def strengths(self, x: np.ndarray) -> np.ndarray:
        """Aggregated firing strength of each mode, shape ``(n_modes,)``.

        :param x: ``(len(VARIABLES),)`` finite-or-+inf crisp inputs.
        :raises ValueError: on a wrong shape or NaN.
        """
        x = np.asarray(x, dtype=np.float64)
        if x.shape != (len(VARIABLES),):
            raise ValueError(f"fuzzy input must have shape ({len(VARIABLES)},), got {x.shape}")
        if np.isnan(x).any():
            bad = [VARIABLES[i] for i in np.flatnonzero(np.isnan(x))]
            raise ValueError(f"fuzzy input is NaN for {', '.join(bad)}")
        mu = self.memberships(x)
        # min over antecedents: unused terms contribute 1.
        used = np.where(self._pos, mu, 1.0)
        used = np.minimum(used, np.where(self._neg, 1.0 - mu, 1.0))
        fire = used.min(axis=1) * self._weight
        out = np.zeros(self.n_modes, dtype=np.float64)
        np.maximum.at(out, self._rule_mode, fire)
        return out

    def evaluate(self, x: np.ndarray) -> int:
        """The winning mode for the input vector ``x`` (ties: lowest mode index)."""
        return int(np.argmax(self.strengths(x)))


@dataclass(frozen=True)
class ObsLayout:
    """Where the switcher finds its inputs in a ``DMARMOffice-v0`` observation.

    :param labels: place labels, in the order of ``place_belief``.
    :param sector_angles: centre angle (rad, robot frame, 0 ahead) of each ``laser`` sector.
    :param max_range: laser range (m) that ``laser`` entries are divided by.
    :param unflatten: turns a ``"flat"`` observation back into the dict form (None: dict obs).
    :param front_deg: sectors centred within this angle of the heading count as "front".
    :param side_deg: sectors centred within this band of angles count as "side".
    """

    labels: tuple[str, ...] = ("study area", "corridor", "rest area")
    sector_angles: tuple[float, ...] = tuple(np.deg2rad(np.linspace(-105.0, 105.0, 8)))
    max_range: float = 5.6
    unflatten: Callable[[np.ndarray], Mapping[str, np.ndarray]] | None = None
    front_deg: float = 30.0
    side_deg: tuple[float, float] = (60.0, 120.0)

    def __post_init__(self) -> None:
        deg = np.rad2deg(np.abs(np.asarray(self.sector_angles, dtype=np.float64)))
        if deg.ndim != 1 or deg.size == 0 or not np.isfinite(deg).all():
            raise ValueError("sector_angles must be a non-empty sequence of finite angles")
        if not (np.isfinite(self.max_range) and self.max_range > 0):
            raise ValueError(f"max_range must be finite and > 0, got {self.max_range}")
        front = deg <= self.front_deg
        side = (deg >= self.side_deg[0]) & (deg <= self.side_deg[1])
        if not front.any() or not side.any():
            raise ValueError(f"no laser sector is centred in front or to the side: {np.round(deg, 1)}")
        object.__setattr__(self, "_front", np.flatnonzero(front))
        object.__setattr__(self, "_side", np.flatnonzero(side))

    @classmethod
    def from_env(cls, env: Any) -> ObsLayout:
        """The layout of a (possibly wrapped) ``DMARMEnv``, or of the first copy of a vector env:
        labels, sectors, laser range."""
        base = getattr(_first_env(env), "unwrapped", env)
        try:
            labels = tuple(base.memory.labels)
            angles = np.asarray(base.world.laser.angles, dtype=np.float64)
            max_range = float(base.world.laser.max_range)
            n_sectors = int(base.observation_space["laser"].shape[0]) if base.config["observation"] == "dict" \
                else int(base.spec_obs.dict_space["laser"].shape[0])
            flat = base.config["observation"] == "flat"
        except (AttributeError, KeyError, TypeError) as exc:
            raise TypeError(f"env is not a DM-ARM office env ({type(base).__name__}): {exc}") from None
        # sectors are equal runs of consecutive beams (as in DMARMEnv._observe)
        starts = np.linspace(0, angles.size, n_sectors + 1).round().astype(np.int64)
        centres = tuple(float(angles[a:b].mean()) for a, b in zip(starts[:-1], starts[1:], strict=True))
        return cls(labels=labels, sector_angles=centres, max_range=max_range,
                   unflatten=base.spec_obs.unflatten if flat else None)

    def inputs(self, obs: Any) -> SwitchInputs:
        """Read the switcher's inputs from one observation.

        ``belief`` is ``place_belief``; ``novelty`` the largest layer insertion rate of the
        last decision (``novelty``); ``front``/``side`` the nearest sector ranges in metres.

        :raises ValueError: if an entry is missing, has the wrong length or is not finite.
        """
        if isinstance(obs, np.ndarray) and self.unflatten is not None:
            obs = self.unflatten(obs)
        if not isinstance(obs, Mapping):
            raise TypeError(f"observation must be a dict (or flat with unflatten), got {type(obs).__name__}")
        parts = {}
        for key, size in (("place_belief", len(self.labels)), ("novelty", None), ("laser", len(self.sector_angles))):
            if key not in obs:
                raise ValueError(f"observation has no {key!r} entry (keys: {sorted(obs)})")
            value = np.asarray(obs[key], dtype=np.float64).reshape(-1)
            if size is not None and value.size != size:
                raise ValueError(f"observation entry {key!r} has length {value.size}, expected {size}")
            if not np.isfinite(value).all():
                raise ValueError(f"observation entry {key!r} is not finite")
            parts[key] = value
        laser = parts["laser"] * self.max_range
        return SwitchInputs(
            belief=dict(zip(self.labels, parts["place_belief"].tolist(), strict=True)),
            novelty=float(parts["novelty"].max()) if parts["novelty"].size else 0.0,
            front=float(laser[self._front].min()),
            side=float(laser[self._side].min()),
        )


class FuzzySwitcher(Policy):
    """The paper's region rule as a fuzzy switching policy.

    :param layout: where the inputs are in the observation (default: ``DMARMOffice-v0``
        defaults until :meth:`bind` reads the layout of the env it runs in).
    :param rule_base: a custom :class:`FuzzyRuleBase` (default rules otherwise).
    :param label_map: rule-base variable -> place label, default
        ``{"study": "study area", "corridor": "corridor", "rest": "rest area"}``.
    """

    name = "fuzzy"

    def __init__(
        self,
        layout: ObsLayout | None = None,
        rule_base: FuzzyRuleBase | None = None,
        label_map: Mapping[str, str] | None = None,
    ) -> None:
        self._auto_layout = layout is None
        self.layout = layout if layout is not None else ObsLayout()
        self.rule_base = rule_base if rule_base is not None else FuzzyRuleBase()
        self.label_map = dict(
            label_map or {"study": "study area", "corridor": "corridor", "rest": "rest area"}
        )
        for var in self.label_map:
            if var not in ("study", "corridor", "rest"):
                raise ValueError(f"label_map key {var!r} is not a place variable")

    @classmethod
    def from_env(cls, env: Any, **kwargs: Any) -> FuzzySwitcher:
        """A switcher reading the observation layout of ``env`` (see :meth:`ObsLayout.from_env`)
        and bound to its (single) observation space; ``env`` may be a vector env."""
        policy = cls(layout=ObsLayout.from_env(env), **kwargs)
        Policy.bind(policy, env)
        return policy

    def bind(self, env: Any) -> FuzzySwitcher:
        """Read the observation layout of ``env`` unless a layout was given explicitly.

        ``env`` may be a vector env (gymnasium or SB3): the layout is read from its first copy.
        """
        if self._auto_layout:
            self.layout = ObsLayout.from_env(_first_env(env))
        super().bind(env)
        return self

    def crisp(self, inputs: SwitchInputs) -> np.ndarray:
        """The rule base's input vector for ``inputs`` (ordered as :data:`VARIABLES`)."""
        for key, value in inputs.belief.items():
            if not np.isfinite(value):
                raise ValueError(f"belief for {key!r} is not finite: {value}")
        belief = [float(inputs.belief.get(self.label_map.get(v, ""), 0.0)) for v in ("study", "corridor", "rest")]
        for name, value in (("novelty", inputs.novelty), ("front", inputs.front), ("side", inputs.side)):
            if np.isnan(value) or value == -np.inf:
                raise ValueError(f"{name} must be a number >= 0, got {value}")
        return np.array([*belief, inputs.novelty, inputs.front, inputs.side], dtype=np.float64)

    def decide(self, inputs: SwitchInputs) -> int:
        """The mode for crisp ``inputs``."""
        return self.rule_base.evaluate(self.crisp(inputs))

    def act(self, obs: Any, deterministic: bool = True) -> int:
        return self.decide(self.layout.inputs(obs))


def _first_env(env: Any) -> Any:
    """The first copy of a vector env (SB3 ``DummyVecEnv.envs``, gymnasium ``SyncVectorEnv.envs``,
    the native ``DMARMVectorEnv.envs``, also under gymnasium vector wrappers), or ``env`` itself."""
    envs = getattr(env, "envs", None) or getattr(getattr(env, "unwrapped", None), "envs", None)
    if envs:
        return envs[0]
    return env
