"""Mamdani rule bases as data, their scikit-fuzzy form and two fast evaluators.

A :class:`RuleBase` is the single source of truth: :meth:`RuleBase.to_skfuzzy` builds the
``skfuzzy.control.ControlSystem`` (min for AND, max accumulation, centroid), and
:meth:`RuleBase.evaluate` runs the same inference vectorised over many inputs. A
:class:`LookupTable` samples :meth:`RuleBase.evaluate` once on a grid aligned with the
membership-function breakpoints and answers single queries by multilinear interpolation.
"""

from __future__ import annotations

import bisect
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from itertools import pairwise
from typing import TYPE_CHECKING

import numpy as np

from dmarm_gym.control import _kernels

if TYPE_CHECKING:
    from skfuzzy.control import ControlSystem, ControlSystemSimulation

_SHAPES = {"tri": 3, "trap": 4}


@dataclass(frozen=True)
class Term:
    """A linguistic term with a triangular (``tri``, 3 points) or trapezoidal (``trap``, 4) MF."""

    name: str
    shape: str
    points: tuple[float, ...]

    def __post_init__(self) -> None:
        if self.shape not in _SHAPES:
            raise ValueError(f"term {self.name!r}: shape must be 'tri' or 'trap', got {self.shape!r}")
        if len(self.points) != _SHAPES[self.shape]:
            raise ValueError(f"term {self.name!r}: {self.shape} needs {_SHAPES[self.shape]} points")
        if any(b < a for a, b in pairwise(self.points)):
            raise ValueError(f"term {self.name!r}: points must be non-decreasing, got {self.points}")

    def membership(self, universe: np.ndarray) -> np.ndarray:
        """Membership sampled on ``universe`` (computed with ``skfuzzy.trimf`` / ``trapmf``)."""
        import skfuzzy as fuzz

        if self.shape == "tri":
            return fuzz.trimf(universe, list(self.points))
        return fuzz.trapmf(universe, list(self.points))


@dataclass(frozen=True)
class Variable:
    """A fuzzy variable: a closed interval ``[low, high]`` sampled with ``n`` points, and terms."""

    name: str
    low: float
    high: float
    n: int
    terms: tuple[Term, ...]

    def __post_init__(self) -> None:
        if not (math.isfinite(self.low) and math.isfinite(self.high) and self.high > self.low):
            raise ValueError(f"variable {self.name!r}: need finite low < high")
        if self.n < 3:
            raise ValueError(f"variable {self.name!r}: n must be >= 3")
        names = [t.name for t in self.terms]
        if len(set(names)) != len(names) or not names:
            raise ValueError(f"variable {self.name!r}: term names must be unique and non-empty")
        for t in self.terms:
            if t.points[0] < self.low - 1e-12 or t.points[-1] > self.high + 1e-12:
                raise ValueError(f"variable {self.name!r}: term {t.name!r} leaves the universe")

    @property
    def universe(self) -> np.ndarray:
        """The sampled universe, ``np.linspace(low, high, n)``."""
        return np.linspace(self.low, self.high, self.n)

    def term_index(self, term: str) -> int:
        """Index of ``term``; raises ``ValueError`` for unknown names."""
        for i, t in enumerate(self.terms):
            if t.name == term:
                return i
        raise ValueError(f"variable {self.name!r} has no term {term!r}")

    def breakpoints(self) -> np.ndarray:
        """Sorted MF corner points inside the universe, including both ends."""
        pts = {self.low, self.high}
        for t in self.terms:
            pts.update(float(p) for p in t.points)
        return np.array(sorted(p for p in pts if self.low <= p <= self.high))


@dataclass(frozen=True)
class Rule:
    """``IF all (input is term) THEN each (output is term)``; AND is the minimum."""

    when: Mapping[str, str]
    then: Mapping[str, str]


@dataclass
class RuleBase:
    """A Mamdani rule base: input variables (in argument order), output variables and rules."""

    name: str
    inputs: tuple[Variable, ...]
    outputs: tuple[Variable, ...]
    rules: tuple[Rule, ...]
    _compiled: tuple | None = field(default=None, init=False, repr=False)

    def __post_init__(self) -> None:
        ins = {v.name: v for v in self.inputs}
        outs = {v.name: v for v in self.outputs}
        if len(ins) != len(self.inputs) or len(outs) != len(self.outputs):
            raise ValueError(f"rule base {self.name!r}: duplicate variable names")
        if not self.rules:
            raise ValueError(f"rule base {self.name!r}: no rules")
        for k, rule in enumerate(self.rules):
            if not rule.when or not rule.then:
                raise ValueError(f"rule base {self.name!r}, rule {k}: empty condition or action")
            for var, term in rule.when.items():
                if var not in ins:
                    raise ValueError(f"rule base {self.name!r}, rule {k}: unknown input {var!r}")
                ins[var].term_index(term)
            for var, term in rule.then.items():
                if var not in outs:
                    raise ValueError(f"rule base {self.name!r}, rule {k}: unknown output {var!r}")
                outs[var].term_index(term)

    # ----------------------------------------------------------------- scikit-fuzzy form
    def to_skfuzzy(self) -> ControlSystem:
        """Build the equivalent ``skfuzzy.control.ControlSystem``."""
        from skfuzzy import control as ctrl

        ants = {}
        for v in self.inputs:
            a = ctrl.Antecedent(v.universe, v.name)
            for t in v.terms:
                a[t.name] = t.membership(a.universe)
            ants[v.name] = a
        cons = {}
        for v in self.outputs:
            c = ctrl.Consequent(v.universe, v.name, defuzzify_method="centroid")
            for t in v.terms:
                c[t.name] = t.membership(c.universe)
            cons[v.name] = c
        sk_rules = []
        for k, rule in enumerate(self.rules):
            items = [ants[var][term] for var, term in rule.when.items()]
            antecedent = items[0]
            for it in items[1:]:
                antecedent = antecedent & it
            consequent = [cons[var][term] for var, term in rule.then.items()]
            sk_rules.append(ctrl.Rule(antecedent, consequent, label=f"{self.name}_{k}"))
        return ctrl.ControlSystem(sk_rules)

    def skfuzzy_compute(self, x: Sequence[float], sim: ControlSystemSimulation | None = None
                        ) -> np.ndarray:
        """One reference evaluation with ``ControlSystemSimulation.compute()`` (slow).

        :param x: ``(n_inputs,)`` crisp inputs.
        :param sim: a simulation of :meth:`to_skfuzzy` to reuse (built if None).
        :return: ``(n_outputs,)`` scikit-fuzzy's centroids.
        """
        from skfuzzy import control as ctrl

        if sim is None:
            sim = ctrl.ControlSystemSimulation(self.to_skfuzzy())
        x = self._check_points(np.asarray(x, dtype=np.float64).reshape(1, -1))[0]
        for v, value in zip(self.inputs, x, strict=True):
            sim.input[v.name] = float(value)
        sim.compute()
        return np.array([sim.output[v.name] for v in self.outputs])

    # ----------------------------------------------------------------- vectorised Mamdani
    def _compile(self) -> tuple:
        """Sampled MFs and rule index lists for :meth:`evaluate` (cached)."""
        if self._compiled is None:
            in_mfs = [(v.universe, np.stack([t.membership(v.universe) for t in v.terms]))
                      for v in self.inputs]
            out = []
            for j, v in enumerate(self.outputs):
                ids = [(k, v.term_index(r.then[v.name])) for k, r in enumerate(self.rules)
                       if v.name in r.then]
                used = sorted({t for _, t in ids})
                if not used:
                    raise ValueError(f"rule base {self.name!r}: no rule sets output {v.name!r}")
                out.append((j, ids, used, v.universe,
                            np.stack([v.terms[t].membership(v.universe) for t in used])))
            conds = []
            for r in self.rules:
                conds.append([(i, v.term_index(r.when[v.name]))
                              for i, v in enumerate(self.inputs) if v.name in r.when])
            self._compiled = (in_mfs, out, conds)
        return self._compiled

    def _check_points(self, x: np.ndarray) -> np.ndarray:
        if x.ndim != 2 or x.shape[1] != len(self.inputs):
            raise ValueError(f"rule base {self.name!r}: inputs must have shape (n, {len(self.inputs)}),"
                             f" got {x.shape}")
        if not np.all(np.isfinite(x)):
            raise ValueError(f"rule base {self.name!r}: inputs must be finite")
        return x

    def evaluate(self, x: np.ndarray, chunk: int = 4096) -> np.ndarray:
        """Mamdani inference for many inputs.

        :param x: ``(n, n_inputs)`` crisp inputs; values are clipped to each universe
            (as scikit-fuzzy does).
        :param chunk: rows processed at once (memory bound).
        :return: ``(n, n_outputs)`` centroids on each output's sampled universe.
        """
        x = self._check_points(np.asarray(x, dtype=np.float64))
        in_mfs, outs, conds = self._compile()
        res = np.empty((x.shape[0], len(self.outputs)))
        for s in range(0, x.shape[0], chunk):
            xc = x[s:s + chunk]
            mu = []
            for i, (uni, mfs) in enumerate(in_mfs):
                xi = np.clip(xc[:, i], uni[0], uni[-1])
                mu.append(np.stack([np.interp(xi, uni, m) for m in mfs], axis=1))
            fire = np.empty((xc.shape[0], len(conds)))
            for k, cond in enumerate(conds):
                f = mu[cond[0][0]][:, cond[0][1]]
                for i, t in cond[1:]:
                    f = np.minimum(f, mu[i][:, t])
                fire[:, k] = f
            for j, ids, used, uni, mfs in outs:
                cut = np.zeros((xc.shape[0], len(used)))
                for k, t in ids:
                    c = used.index(t)
                    np.maximum(cut[:, c], fire[:, k], out=cut[:, c])
                agg = np.max(np.minimum(cut[:, :, None], mfs[None, :, :]), axis=1)
                res[s:s + chunk, j] = _centroid(uni, agg)
        return res


def _centroid(u: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Centroid of piecewise-linear memberships ``y`` (rows) on the sorted abscissae ``u``."""
    h = np.diff(u)
    y1, y2 = y[:, :-1], y[:, 1:]
    area = (0.5 * h * (y1 + y2)).sum(axis=1)
    moment = (h / 6.0 * (u[:-1] * (2 * y1 + y2) + u[1:] * (y1 + 2 * y2))).sum(axis=1)
    # scikit-fuzzy returns ~0 for an empty set; rule bases here always fire somewhere.
    return moment / np.fmax(area, np.finfo(float).eps)


class LookupTable:
    """A rule base sampled on a breakpoint-aligned grid, read by multilinear interpolation.

    :param rulebase: the rule base to sample.
    :param refine: extra points inserted uniformly inside each interval between
        consecutive breakpoints (0 = breakpoints only); an int for all inputs or
        ``{input name: int}`` (missing names get 1).
    :param max_step: optional per-input cap on the grid spacing (``{name: step}``).
    """

    def __init__(self, rulebase: RuleBase, refine: int | Mapping[str, int] = 1,
                 max_step: Mapping[str, float] | None = None) -> None:
        names = {v.name for v in rulebase.inputs}
        if isinstance(refine, Mapping):
            per = {v.name: 1 for v in rulebase.inputs}
            for k, r in refine.items():
                if k not in names:
                    raise ValueError(f"refine: unknown input {k!r}")
                per[k] = r
        else:
            per = {v.name: refine for v in rulebase.inputs}
        for k, r in per.items():
            if isinstance(r, bool) or not isinstance(r, int) or r < 0:
                raise ValueError(f"refine[{k!r}] must be an int >= 0, got {r!r}")
        max_step = dict(max_step or {})
        for k, step in max_step.items():
            if k not in names:
                raise ValueError(f"max_step: unknown input {k!r}")
            if not (isinstance(step, (int, float)) and math.isfinite(step) and step > 0):
                raise ValueError(f"max_step[{k!r}] must be a positive number, got {step!r}")
        self.rulebase = rulebase
        self.axes: list[np.ndarray] = []
        for v in rulebase.inputs:
            bp = v.breakpoints()
            pts = [bp[0]]
            for a, b in pairwise(bp):
                n = per[v.name] + 1
                step = max_step.get(v.name)
                if step is not None:
                    n = max(n, math.ceil((b - a) / step))
                pts.extend(a + (b - a) * np.arange(1, n + 1) / n)
            self.axes.append(np.unique(np.array(pts)))
        grid = np.stack(np.meshgrid(*self.axes, indexing="ij"), axis=-1)
        values = rulebase.evaluate(grid.reshape(-1, len(self.axes)))
        self.values = values.reshape(*grid.shape[:-1], len(rulebase.outputs))
        self._prepare()

    @classmethod
    def from_arrays(cls, rulebase: RuleBase, axes: Sequence[np.ndarray], values: np.ndarray
                    ) -> LookupTable:
        """Rebuild a table from saved ``axes`` and ``values`` (validated, no evaluation)."""
        axes = [np.asarray(a, dtype=np.float64) for a in axes]
        values = np.asarray(values, dtype=np.float64)
        if len(axes) != len(rulebase.inputs):
            raise ValueError(f"axes: expected {len(rulebase.inputs)} arrays, got {len(axes)}")
        for v, a in zip(rulebase.inputs, axes, strict=True):
            if a.ndim != 1 or len(a) < 2 or not np.all(np.diff(a) > 0) or \
                    not np.isclose(a[0], v.low) or not np.isclose(a[-1], v.high):
                raise ValueError(f"axes: bad grid for input {v.name!r}")
        shape = (*[len(a) for a in axes], len(rulebase.outputs))
        if values.shape != shape or not np.all(np.isfinite(values)):
            raise ValueError(f"values: expected finite array of shape {shape}, got {values.shape}")
        self = cls.__new__(cls)
        self.rulebase, self.axes, self.values = rulebase, axes, values
        self._prepare()
        return self

    def _prepare(self) -> None:
        """Lookup structures of the point evaluators (lists for Python, flat arrays for numba)."""
        self._axes_list = [a.tolist() for a in self.axes]
        self._lo = [a[0] for a in self._axes_list]
        self._hi = [a[-1] for a in self._axes_list]
        self._flat_axes = np.ascontiguousarray(np.concatenate(self.axes), dtype=np.float64)
        self._offsets = np.cumsum([0] + [len(a) for a in self.axes]).astype(np.int64)
        self._flat_values = np.ascontiguousarray(self.values, dtype=np.float64).reshape(-1)
        self._strides = np.array([s // self.values.itemsize for s in
                                  np.ascontiguousarray(self.values).strides[:-1]], dtype=np.int64)
        self._n_out = int(self.values.shape[-1])

    @property
    def size(self) -> int:
        """Number of grid points."""
        return int(np.prod([len(a) for a in self.axes]))

    def __call__(self, *x: float) -> np.ndarray:
        """Interpolated outputs at one input point (inputs clipped to the grid)."""
        return np.array(self.interpolate(x))

    def interpolate(self, x: Sequence[float]) -> list[float]:
        """:meth:`__call__` on a sequence of inputs, returning a list of floats (compiled;
        equal bit for bit to :meth:`interpolate_reference`)."""
        if len(x) != len(self._axes_list):
            raise ValueError(f"expected {len(self._axes_list)} inputs, got {len(x)}")
        return _kernels.interpolate(np.array(x, dtype=np.float64), self._flat_axes, self._offsets,
                                    self._flat_values, self._strides, self._n_out).tolist()

    def interpolate_reference(self, x: Sequence[float]) -> list[float]:
        """The interpolation in plain Python (the reference of the compiled version)."""
        if len(x) != len(self._axes_list):
            raise ValueError(f"expected {len(self._axes_list)} inputs, got {len(x)}")
        block = self.values
        idx: list[slice] = []
        ts: list[float] = []
        for xi, ax, lo, hi in zip(x, self._axes_list, self._lo, self._hi, strict=True):
            xi = lo if xi < lo else hi if xi > hi else xi
            i = bisect.bisect_right(ax, xi) - 1
            if i >= len(ax) - 1:
                i = len(ax) - 2
            a0, a1 = ax[i], ax[i + 1]
            idx.append(slice(i, i + 2))
            ts.append((xi - a0) / (a1 - a0))
        # Contract the 2 x ... x 2 x n_out corner block axis by axis (C order: the first
        # axis splits the flat list in halves); plain floats beat numpy at this size.
        vals = block[tuple(idx)].ravel().tolist()
        for t in ts:
            h = len(vals) // 2
            vals = [a + t * (b - a) for a, b in zip(vals[:h], vals[h:], strict=True)]
        return vals

    def batch(self, x: np.ndarray) -> np.ndarray:
        """Interpolated outputs for ``(n, n_inputs)`` points."""
        from scipy.interpolate import RegularGridInterpolator

        x = self.rulebase._check_points(np.asarray(x, dtype=np.float64))
        x = np.clip(x, [a[0] for a in self.axes], [a[-1] for a in self.axes])
        return RegularGridInterpolator(tuple(self.axes), self.values)(x)
