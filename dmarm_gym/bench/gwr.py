"""Gamma-GWR baseline benchmark: neurons, quantisation error and label accuracy of the faithful
Gamma-GWR and of SOARIN on Iris, digits and the synthetic route stream, 1 and 5 epochs.

``python -m dmarm_gym.bench gwr [--json] [--quick]``. Needs scikit-learn (``pip install -e
'.[bench]'``) for its bundled Iris and digits data. ``python -m dmarm_gym.bench.gwr`` adds:
``--readouts --seeds ...`` (every label readout against the single layers over seeds, with
95% intervals; ``--score`` picks the readouts; ``--from F`` / ``--markdown MODEL`` summarise a
``--jsonl`` file), ``--propagation`` (working-layer readouts incl. label propagation along
edges), ``--curve
world|route`` (SOARIN's default against Gamma-GWR's neurons-vs-TQE curve over seeds),
``--reference`` (our layer under the reference demo's protocol) and ``--readout-speed``.

Protocol (one row per data set x epochs x model):

* Data: Iris (min-max scaled per feature, seeded shuffle, 100 train / 50 test), digits (/16,
  the first 1000 train / 797 test), the route stream (64-D, traverse 1 train / traverse 2
  test). Labels: ``LABELS_PER_CLASS`` training samples per class (seeded), the rest unlabelled.
* ``gamma-gwr``: one layer, ``LayerParams.gamma_gwr`` with the reference demo's settings
  (K = 2, beta .7, learning rates .2 / .001, max_age 600); an epoch is one pass; between
  epochs edges older than max_age go, neurons without edges are removed at the end of the last
  epoch (gwr-tb's batch procedure).
* ``soarin``: one episodic-type SOARIN layer (R1 threshold, habituation, averaged squared
  distance), the same K, beta and learning rates, thresholds mapped onto its distance
  (``a = exp(-(ln a_gwr)^2 / d)``, the inverse of :func:`~dmarm_gym.memory.dmarm.matched_a_T`).
* ``dmarm-*``: the full memory of that variant, thresholds scaled the same way, label accuracy
  from its semantic readout, neurons = episodic.
* Label accuracy of the single layers: the associative rule of gwr-tb (+1 / -0.1 on the
  winner's label counts), predicted from the BMU's counts, or from the nearest labelled
  neuron when the BMU has none (``label_acc``; ``label_acc_bmu`` counts those as wrong).
* ``neurons``: peak count while learning; ``final``: after the last epoch's pruning; ``qe``:
  mean ``||x - w_b||`` over the last epoch (all models); ``atqe``: mean of the layer's own
  ``T_b`` per epoch (for gamma-gwr the reference's "ATQE").
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from typing import Any

import numpy as np

from dmarm_gym.memory import DMARM, SOARIN, LayerParams
from dmarm_gym.memory.dmarm import add_label_vote, matched_a_T

LABELS_PER_CLASS = 5
EPOCHS = (1, 5)
#: data set -> reference a_T values of the rows (the issue compared digits at .85 and .35)
A_T = {"iris": (0.85,), "digits": (0.85, 0.35), "route": (0.85,)}
LR = (0.2, 0.001)
#: label readouts of the full memory measured besides its default (``DMARM`` config keys)
READOUT_OPTIONS = (("nearest", 1), ("nearest", 3), ("votes", 3), ("neighbourhood", 1), ("episodic", 1),
                   ("episodic-nearest", 1), ("episodic-knn", 3), ("episodic-knn", 5),
                   ("episodic-neighbourhood", 1), ("working", 1), ("working-episodic", 1), ("working-and-episodic", 1),
                   ("layers", 1), ("working-weight", 1), ("working-bmu-weight", 1), ("working-weight-and-episodic", 1))


def load(name: str, seed: int = 0) -> tuple[np.ndarray, list[str], np.ndarray, list[str]]:
    """Train and test arrays with string labels of a benchmark data set."""
    if name == "route":
        from dmarm_gym.memory.streams import route_arrays

        X, L, _, T = route_arrays(2, 64, seed=seed)
        return X[T == 0], [v for v, t in zip(L, T, strict=True) if t == 0], X[T == 1], \
            [v for v, t in zip(L, T, strict=True) if t == 1]
    try:
        from sklearn.datasets import load_digits, load_iris
    except ImportError as exc:  # pragma: no cover - depends on the environment
        raise RuntimeError("bench gwr needs scikit-learn: pip install -e '.[bench]'") from exc
    if name == "iris":
        d = load_iris()
        X = (d.data - d.data.min(0)) / (d.data.max(0) - d.data.min(0))
        y = [str(v) for v in d.target]
        p = np.random.default_rng(seed).permutation(len(X))
        X, y = X[p], [y[i] for i in p]
        return X[:100], y[:100], X[100:], y[100:]
    if name == "digits":
        d = load_digits()
        X, y = d.data / 16.0, [str(v) for v in d.target]
        if seed:  # seed 0: file order (the table's rows); others: a seeded shuffle before the split
            p = np.random.default_rng(seed).permutation(len(X))
            X, y = X[p], [y[i] for i in p]
        return X[:1000], y[:1000], X[1000:], y[1000:]
    raise ValueError(f"unknown data set {name!r}; known: iris, digits, route")


def few_labels(y: list[str], per_class: int, seed: int = 0) -> list[str | None]:
    """Keep ``per_class`` labels per class (seeded choice), the others become ``None``."""
    rng = np.random.default_rng(seed)
    keep: set[int] = set()
    for c in sorted(set(y)):
        idx = [i for i, v in enumerate(y) if v == c]
        keep.update(int(i) for i in rng.choice(idx, min(per_class, len(idx)), replace=False))
    return [v if i in keep else None for i, v in enumerate(y)]


def soarin_a_T(a_gwr: float, dim: int) -> float:
    """SOARIN threshold with the same insertion distance as Gamma-GWR's ``a_gwr``."""
    return math.exp(-(math.log(a_gwr) ** 2) / dim)


def layer_params(model: str, a_gwr: float, dim: int) -> LayerParams:
    """Single-layer parameters of ``model`` ("gamma-gwr" or "soarin") for a reference a_T."""
    common = dict(K=2, beta=0.7, gamma_b=LR[0], gamma_n=LR[1])
    if model == "gamma-gwr":
        return LayerParams.gamma_gwr(a_T=a_gwr, max_age=600, **common)
    a = soarin_a_T(a_gwr, dim)
    return LayerParams(a_T=a, a_reset=a ** 3, threshold_rule="r1", use_regularity=True, **common)


def run_layer(model: str, a_gwr: float, data: tuple, epochs: int, labels: list[str | None],
              params: LayerParams | None = None) -> dict[str, Any]:
    """Train one layer with the associative label rule; peak/final neurons, QE, label accuracy.

    :param params: the layer's parameters (default: :func:`layer_params` of ``model``, ``a_gwr``).
        Test samples whose truth is ``None`` are fed (contexts) but not scored.
    """
    Xtr, _, Xte, yte = data
    classes = sorted({v for v in yte if v is not None} | {v for v in labels if v is not None})
    layer = SOARIN(Xtr.shape[1], params or layer_params(model, a_gwr, Xtr.shape[1]))
    counts: dict[int, np.ndarray] = {}
    peak, atqe = 0, []
    qe = 0.0
    for ep in range(epochs):
        t_sum, qe = 0.0, 0.0
        for x, lab in zip(Xtr, labels, strict=True):
            m = layer.match(x)
            if m.b >= 0:
                t_sum += m.T_b
                d = x - layer.weight(m.b)
                qe += math.sqrt(float(d @ d))
            w, _, removed = layer.adapt(m)
            for r in removed:
                counts.pop(r, None)
            if lab is not None:
                add_label_vote(counts.setdefault(w, np.zeros(len(classes))), classes.index(lab))
            peak = max(peak, layer.n)
        for r in layer.end_epoch(remove_isolated=ep == epochs - 1):
            counts.pop(r, None)
        atqe.append(t_sum / len(Xtr))
        qe /= len(Xtr)
    labelled = [i for i, v in counts.items() if v.sum() > 0]
    right = right_bmu = 0
    layer.reset_context()
    for x, y in zip(Xte, yte, strict=True):
        m = layer.match(x)
        b = layer.observe(m)
        if y is None:
            continue
        v = counts.get(b)
        if v is not None and v.sum() > 0:
            hit = classes[int(np.argmax(v))] == y
            right += hit
            right_bmu += hit
        elif labelled and m.T is not None:
            j = labelled[int(np.argmin(m.T[[layer.row_of(i) for i in labelled]]))]
            right += classes[int(np.argmax(counts[j]))] == y
    n = sum(y is not None for y in yte)
    return {"neurons": peak, "final": layer.n, "qe": qe, "atqe": atqe,
            "label_acc": right / n, "label_acc_bmu": right_bmu / n}


def dmarm_config(variant: str, a_gwr: float, dim: int) -> dict[str, Any]:
    """Memory config whose thresholds are SOARIN's defaults rescaled to the data set's a_T."""
    f = (math.log(a_gwr) ** 2 / dim) / 0.001  # -ln a of the EML relative to the default .999
    cfg = DMARM.default_config(variant, dim)
    out: dict[str, Any] = {}
    for k, base in (("working", 0.999), ("episodic", 0.999), ("semantic", 0.997)):
        c = dict(cfg[k])
        if variant == "soarin":
            c["a_T"] = base ** f
            if c["a_reset"] is not None:
                c["a_reset"] = c["a_reset"] ** f
        else:
            c["a_T"] = matched_a_T(base ** f, dim)
        out[k] = c
    return out


def run_dmarm(variant: str, a_gwr: float, data: tuple, epochs: int, labels: list[str | None],
              seed: int = 0, readouts: Sequence[tuple[str, int]] | None = None) -> dict[str, Any]:
    """Train the full memory; episodic neurons, QE and the semantic readout's accuracy
    (``readouts``: the ``READOUT_OPTIONS`` subset also scored; default all)."""
    Xtr, _, Xte, yte = data
    classes = tuple(sorted(set(yte) | {v for v in labels if v is not None}))
    mem = DMARM(Xtr.shape[1], labels=classes, config=dmarm_config(variant, a_gwr, Xtr.shape[1]),
                variant=variant, seed=seed)
    peak, qe = 0, 0.0
    for _ in range(epochs):
        qe = 0.0
        for x, lab in zip(Xtr, labels, strict=True):
            r = mem.step(x, label=lab)
            qe += r.quantisation_error if math.isfinite(r.quantisation_error) else 0.0
            peak = max(peak, mem.em.n)
        mem.end_epoch()
        qe /= len(Xtr)
    mem.reset_context()
    acc, scores, us = readout_scores(mem, Xte, yte, readouts)
    return {"neurons": peak, "final": mem.em.n, "semantic": mem.sm.n, "qe": qe, "atqe": None,
            "label_acc": acc, "label_acc_bmu": None, "readouts": scores, "readout_us": us}


def readout_scores(mem: DMARM, X: np.ndarray, y: list[str | None],
                   options: Sequence[tuple[str, int]] | None = None) -> tuple[float, dict[str, float], dict[str, float]]:
    """Held-out accuracy of ``mem``'s configured readout and of every ``READOUT_OPTIONS`` entry
    (the same trained memory, frozen, contexts from the current state; ``None`` truths skipped),
    and each readout's wall time per frozen step in microseconds (a ratio within one run)."""
    keep = np.array([v is not None for v in y])

    def acc() -> float:
        pred = mem.predict(X)
        return float(np.mean([p == t for p, t, k in zip(pred, y, keep, strict=True) if k]))

    default = (mem.config["readout"], mem.config["belief_k"])
    out = {"default": acc()}
    us = {}
    try:
        for mode, k in READOUT_OPTIONS if options is None else options:  # the other readouts of the same trained memory
            mem.config["readout"], mem.config["belief_k"] = mode, k
            t0 = time.perf_counter()
            out[f"{mode} k{k}"] = acc()
            us[f"{mode} k{k}"] = round((time.perf_counter() - t0) / len(X) * 1e6, 1)
    finally:
        mem.config["readout"], mem.config["belief_k"] = default
    return out.pop("default"), out, us


MODELS = {"gamma-gwr": run_layer, "soarin": run_layer, "dmarm-gamma-gwr": run_dmarm, "dmarm-soarin": run_dmarm}


def run(quick: bool = False) -> dict[str, Any]:
    """All rows (``quick``: Iris and the route stream, one epoch, single layers only)."""
    rows = []
    sets = ("iris", "route") if quick else ("iris", "digits", "route")
    for name in sets:
        data = load(name)
        labels = few_labels(data[1], LABELS_PER_CLASS)
        for a in A_T[name]:
            for epochs in ((1,) if quick else EPOCHS):
                for model, fn in MODELS.items():
                    if quick and model.startswith("dmarm"):
                        continue
                    t0 = time.perf_counter()
                    variant = model.removeprefix("dmarm-")
                    r = fn(variant, a, data, epochs, labels)
                    rows.append({"data": name, "a_T": a, "epochs": epochs, "model": model, **r,
                                 "seconds": round(time.perf_counter() - t0, 2)})
    return {"labels_per_class": LABELS_PER_CLASS, "rows": rows}


def table(results: dict[str, Any]) -> str:
    """Human-readable table of :func:`run` results."""
    lines = [f"Gamma-GWR vs SOARIN ({results['labels_per_class']} labels per class; a_T in Gamma-GWR units)",
             f"{'data':<7} {'a_T':>5} {'ep':>3} {'model':<16} {'neurons':>8} {'final':>6} {'QE':>7} "
             f"{'ATQE':>7} {'label acc':>9} {'acc BMU':>8} {'s':>6}"]
    for r in results["rows"]:
        atqe = f"{r['atqe'][-1]:>7.4f}" if r["atqe"] else f"{'-':>7}"
        bmu = f"{r['label_acc_bmu']:>8.3f}" if r["label_acc_bmu"] is not None else f"{'-':>8}"
        lines.append(f"{r['data']:<7} {r['a_T']:>5.2f} {r['epochs']:>3} {r['model']:<16} {r['neurons']:>8} "
                     f"{r['final']:>6} {r['qe']:>7.4f} {atqe} {r['label_acc']:>9.3f} {bmu} {r['seconds']:>6.1f}")
    lines.append("neurons: peak while learning (dmarm-*: episodic layer); final: after the last pruning; "
                 "QE: mean ||x - w_BMU|| over the last epoch; ATQE: mean T_b of the layer's own distance, "
                 "last epoch (gamma-gwr: the reference's ATQE; soarin: averaged squared distance); "
                 "label acc: held-out, BMU's label counts or the nearest labelled neuron (dmarm-*: semantic "
                 "readout); acc BMU: unlabelled BMU counts as wrong.")
    return "\n".join(lines)


# ---------------------------------------------------------------------- reference protocol
#: rows of docs/model.md's "Checked against the reference" table: (data, a_T, epochs)
REFERENCE_ROWS = (("iris", 0.85, 1), ("iris", 0.85, 5), ("route", 0.85, 1), ("route", 0.85, 5),
                  ("digits", 0.85, 1), ("digits", 0.85, 5), ("digits", 0.35, 1), ("digits", 0.35, 5))


def reference_protocol(name: str, a_gwr: float, epochs: int) -> dict[str, Any]:
    """Our ``gamma-gwr`` layer as the reference's demo runs it: the whole data set (Iris min-max
    scaled, digits /16, one 64-D route traverse) in file order, ``adapt(match(x))`` per sample,
    ``end_epoch(remove_isolated=<last pass>)`` after each pass; peak / final neurons, ATQE per pass."""
    if name == "route":
        from dmarm_gym.memory.streams import route_arrays

        X = route_arrays(1, 64, seed=0)[0]
    else:
        from sklearn.datasets import load_digits, load_iris

        d = load_iris() if name == "iris" else load_digits()
        X = (d.data - d.data.min(0)) / (d.data.max(0) - d.data.min(0)) if name == "iris" else d.data / 16.0
    layer = SOARIN(X.shape[1], LayerParams.gamma_gwr(K=2, beta=0.7, a_T=a_gwr, gamma_b=LR[0], gamma_n=LR[1]))
    peak, atqe = 0, []
    for ep in range(epochs):
        t = 0.0
        for x in X:
            m = layer.match(x)
            t += m.T_b if m.b >= 0 else 0.0
            layer.adapt(m)
            peak = max(peak, layer.n)
        layer.end_epoch(remove_isolated=ep == epochs - 1)
        atqe.append(t / len(X))
    return {"data": name, "a_T": a_gwr, "epochs": epochs, "peak": peak, "final": layer.n, "atqe": atqe}


# ---------------------------------------------------------------------- readout study (issue 13)
#: data sets of the readout study: (name, reference a_T, epochs)
STUDY_SETS = (("iris", 0.85, 1), ("iris", 0.85, 5), ("digits", 0.35, 1), ("digits", 0.85, 1),
              ("route", 0.85, 1), ("office", None, 1))


def office_stream(seed: int, cache: str | None = None, traverses: int = 10) -> Any:
    """The recorded office stream of ``runner.record`` (``cache``: an ``.npz`` written by
    ``bench.memory --world --cache`` is read if present, else the stream is recorded)."""
    import json
    import os

    from dmarm_gym.experiments import runner

    if cache and os.path.exists(cache):
        with np.load(cache, allow_pickle=False) as z:
            info = json.loads(str(z["info"]))
            return runner.Stream("office", seed, z["features"], z["poses"],
                                 [r or None for r in z["regions"].tolist()],
                                 [lab or None for lab in z["labels"].tolist()], z["traverse"], info)
    return runner.record("office", traverses, seed=seed)


def run_office(seed: int, cache: str | None = None, traverses: int | None = None,
               variants: Sequence[str] = ("gamma-gwr", "soarin"), singles: Sequence[str] = ("gamma-gwr", "soarin"),
               readouts: Sequence[tuple[str, int]] | None = None) -> list[dict[str, Any]]:
    """Office stream: learn traverses 1..n-1 (labels as spoken, poses, a replay after each),
    predict traverse n frozen; rows for the single layers and DM-ARM of each variant.
    The single layers have the settings of DM-ARM's episodic layer of that variant.

    :param traverses: n (default: every recorded traverse); ``variants`` / ``singles``: the
        DM-ARM variants and single layers run; ``readouts``: a subset of ``READOUT_OPTIONS`` to
        score (default: all).
    """
    stream = office_stream(seed, cache)
    n = stream.n_traverses if traverses is None else int(traverses)
    if not 2 <= n <= stream.n_traverses:
        raise ValueError(f"traverses must be in [2, {stream.n_traverses}], got {traverses!r}")
    train = stream.traverse < n - 1
    test = stream.traverse == n - 1
    Xtr, Xte = stream.features[train], stream.features[test]
    ltr = [v for v, k in zip(stream.labels, train, strict=True) if k]
    yte = [v for v, k in zip(stream.regions, test, strict=True) if k]
    places = tuple(sorted({r for r in stream.regions if r}))
    rows = []
    for variant in singles:
        t0 = time.perf_counter()
        params = LayerParams.from_dict(DMARM.default_config(variant, Xtr.shape[1])["episodic"])
        r = run_layer(variant, 0.0, (Xtr, None, Xte, yte), 1, ltr, params=params)
        rows.append({"model": variant, **r, "seconds": round(time.perf_counter() - t0, 1)})
    for variant in variants:
        t0 = time.perf_counter()
        mem = DMARM(Xtr.shape[1], labels=places, variant=variant, seed=seed)
        for t in range(n - 1):
            mem.reset_context()
            for i in np.flatnonzero(stream.traverse == t):
                mem.step(stream.features[i], label=stream.labels[i], pose=stream.poses[i])
            mem.replay()
        mem.reset_context()
        acc, scores, us = readout_scores(mem, Xte, yte, readouts)
        rows.append({"model": f"dmarm-{variant}", "neurons": mem.em.n, "final": mem.em.n,
                     "working": mem.wm.n, "semantic": mem.sm.n, "label_acc": acc, "readouts": scores,
                     "readout_us": us, "traverses": n, "seconds": round(time.perf_counter() - t0, 1)})
    return rows


def readout_study(seeds: Sequence[int], sets: Sequence[str] | None = None, jsonl: str | None = None,
                  cache: str | None = None, readouts: Sequence[tuple[str, int]] | None = None) -> list[dict[str, Any]]:
    """Label accuracy of every readout of both DM-ARM variants beside the single layers'
    associative rule, per data set and seed (``jsonl``: append each row as it is measured;
    ``cache``: office stream cache pattern with ``{seed}``; ``readouts``: the
    ``READOUT_OPTIONS`` subset scored, default all)."""
    import json

    out = []
    for seed in seeds:
        for name, a, epochs in STUDY_SETS:
            if sets is not None and name not in sets:
                continue
            if name == "office":
                rows = run_office(seed, cache.format(seed=seed) if cache else None, readouts=readouts)
            else:
                data = load(name, seed)
                labels = few_labels(data[1], LABELS_PER_CLASS, seed)
                rows = []
                for model in MODELS:
                    t0 = time.perf_counter()
                    if model.startswith("dmarm"):
                        r = run_dmarm(model.removeprefix("dmarm-"), a, data, epochs, labels, seed=seed,
                                      readouts=readouts)
                    else:
                        r = run_layer(model, a, data, epochs, labels)
                    rows.append({"model": model, **r, "seconds": round(time.perf_counter() - t0, 1)})
            for r in rows:
                row = {"data": name, "a_T": a, "epochs": epochs, "seed": seed, **r}
                out.append(row)
                if jsonl:
                    with open(jsonl, "a") as f:
                        f.write(json.dumps(row) + "\n")
    return out


def readout_speed(seed: int = 0, cache: str | None = None, learned: int = 2, steps: int = 800,
                  modes: Sequence[str] = ("nearest", "working-and-episodic", "working-weight-and-episodic")
                  ) -> dict[str, Any]:
    """Median wall time of a frozen step per readout: one DM-ARM SOARIN learns ``learned``
    office traverses, a copy per readout then steps through the next traverse, the readouts
    alternating step by step (so load changes hit them alike; quote ratios only)."""
    stream = office_stream(seed, cache)
    places = tuple(sorted({r for r in stream.regions if r}))
    mem = DMARM(stream.features.shape[1], labels=places, seed=seed)
    for t in range(learned):
        mem.reset_context()
        for i in np.flatnonzero(stream.traverse == t):
            mem.step(stream.features[i], label=stream.labels[i], pose=stream.poses[i])
        mem.replay()
    mems = {}
    for m in modes:
        mems[m] = mem.copy()
        mems[m].config["readout"] = m
        mems[m].reset_context()
    X = stream.features[stream.traverse == learned][:steps]
    ns: dict[str, list[int]] = {m: [] for m in modes}
    for x in X:
        for m in modes:
            t0 = time.perf_counter_ns()
            mems[m].step(x, learn=False)
            ns[m].append(time.perf_counter_ns() - t0)
    return {"median_us": {m: float(np.median(v)) / 1e3 for m, v in ns.items()}, "neurons": mem.n_neurons,
            "labelled": {k: int((layer.extra("votes").sum(1) > 0).sum()) for k, layer in
                         (("working", mem.wm), ("episodic", mem.em), ("semantic", mem.sm))}, "steps": len(X)}


def _t95(n: int) -> float:
    """Two-sided 95% Student t quantile for ``n`` samples (n - 1 degrees of freedom)."""
    table = {2: 12.706, 3: 4.303, 4: 3.182, 5: 2.776, 6: 2.571, 7: 2.447, 8: 2.365, 9: 2.306, 10: 2.262}
    return table.get(n, 1.96 + 2.5 / max(n - 1, 1))


def mean_ci(values: Sequence[float]) -> tuple[float, float]:
    """Mean and half-width of the 95% t-interval over seeds (0 for a single value)."""
    v = np.asarray(values, dtype=float)
    if v.size < 2:
        return float(v.mean()), 0.0
    return float(v.mean()), float(_t95(v.size) * v.std(ddof=1) / math.sqrt(v.size))


def study_summary(rows: Sequence[dict[str, Any]], baseline: str = "gamma-gwr") -> list[dict[str, Any]]:
    """Per data set and readout of each DM-ARM variant: accuracy over seeds and the paired
    difference to the single ``baseline`` layer (mean, 95% half-width, worst seed, seeds)."""
    out = []
    order = [(s, a or 0.0, e) for s, a, e in STUDY_SETS]
    keys = sorted({(r["data"], r["a_T"] or 0.0, r["epochs"]) for r in rows},
                  key=lambda k: order.index(k) if k in order else len(order))
    for data, a, ep in keys:
        sel = [r for r in rows if (r["data"], r["a_T"] or 0.0, r["epochs"]) == (data, a, ep)]
        base = {r["seed"]: r["label_acc"] for r in sel if r["model"] == baseline}
        for r0 in sel:
            if r0["model"].startswith("dmarm"):
                continue
            accs = [r["label_acc"] for r in sel if r["model"] == r0["model"]]
            if r0["seed"] == min(base):
                out.append({"data": data, "a_T": a, "epochs": ep, "model": r0["model"], "readout": "-",
                            "acc": mean_ci(accs), "diff": None, "worst": None, "seeds": len(accs)})
        for model in ("dmarm-soarin", "dmarm-gamma-gwr"):
            mr = [r for r in sel if r["model"] == model and r["seed"] in base]
            if not mr:
                continue
            for name in mr[0]["readouts"]:
                acc = [r["readouts"][name] for r in mr]
                d = [r["readouts"][name] - base[r["seed"]] for r in mr]
                out.append({"data": data, "a_T": a, "epochs": ep, "model": model, "readout": name,
                            "acc": mean_ci(acc), "diff": mean_ci(d), "worst": min(d), "seeds": len(d)})
    return out


def study_table(summary: Sequence[dict[str, Any]], only: Sequence[str] | None = None) -> str:
    """Readable table of :func:`study_summary` (``only``: readout names to show)."""
    lines = [f"{'data':<7} {'a_T':>4} {'ep':>2} {'model':<16} {'readout':<26} {'acc (95% CI)':>16} "
             f"{'vs single gamma-gwr':>20} {'worst':>7} {'n':>2}"]
    for s in summary:
        if only is not None and s["readout"] != "-" and s["readout"] not in only:
            continue
        m, h = s["acc"]
        diff = f"{s['diff'][0]:+.3f} +- {s['diff'][1]:.3f}" if s["diff"] else "-"
        worst = f"{s['worst']:+.3f}" if s["worst"] is not None else "-"
        lines.append(f"{s['data']:<7} {s['a_T']:>4.2f} {s['epochs']:>2} {s['model']:<16} {s['readout']:<26} "
                     f"{m:>8.3f} +- {h:.3f} {diff:>20} {worst:>7} {s['seeds']:>2}")
    return "\n".join(lines)


# ---------------------------------------------------------------------- read-time propagation
#: working-layer readouts of :func:`propagation_scores` (measured against ``working-weight``)
PROPAGATION = ("weight-nearest", "weight-knn3", "context-nearest", "hop-nearest", "harmonic")


def _hop_nearest(layer: SOARIN, row: int, nv: np.ndarray, labelled: np.ndarray) -> np.ndarray | None:
    """Summed normalised counts of the labelled neurons fewest edges away from ``row``."""
    if labelled[row]:
        return nv[row]
    seen, frontier = {row}, [row]
    while frontier:
        nxt = [r for f in frontier for r in (layer.row_of(b) for b in layer.adj[layer.id_of(f)])
               if not (r in seen or seen.add(r))]
        hit = [r for r in nxt if labelled[r]]
        if hit:
            return nv[hit].sum(axis=0)
        frontier = nxt
    return None


def _harmonic(layer: SOARIN, nv: np.ndarray, labelled: np.ndarray, iters: int = 200) -> np.ndarray:
    """Label propagation along the layer's edges: unlabelled neurons take the mean belief of
    their neighbours (``iters`` sweeps), labelled ones keep their counts (harmonic solution)."""
    pairs = [(layer.row_of(a), layer.row_of(b)) for a, nb in layer.adj.items() for b in nb]
    F = nv.copy()
    if not pairs:
        return F
    i, j = np.array(pairs).T
    deg = np.bincount(i, minlength=layer.n).astype(float)
    for _ in range(iters):
        S = np.zeros_like(F)
        np.add.at(S, i, F[j])
        F = np.where(labelled[:, None], nv, np.where(deg[:, None] > 0, S / np.maximum(deg, 1.0)[:, None], F))
    return F


def propagation_scores(mem: DMARM, X: np.ndarray, y: list[str | None]) -> dict[str, float]:
    """Held-out accuracy of :data:`PROPAGATION` readouts of the working layer of a trained
    ``mem`` (frozen steps; BMU rows recorded): the labelled neuron nearest by weight (=
    ``readout="working-weight"``), the 3 nearest by weight (summed normalised counts), the
    nearest by the layer's context distance (= ``"working"`` without the BMU's own counts),
    the labelled neurons fewest edges from the BMU, and harmonic label propagation along edges
    read at the BMU. Fallback when a graph readout finds nothing: ``weight-nearest``."""
    wm, L = mem.wm, len(mem.labels)
    v = wm.extra("votes")[: wm.n, :L]
    tot = v.sum(axis=1)
    labelled = tot > 0
    lab = np.flatnonzero(labelled)
    nv = np.zeros_like(v)
    nv[lab] = v[lab] / tot[lab, None]
    H = _harmonic(wm, nv, labelled)
    W = wm.weights[lab]
    seen: list[tuple[int, np.ndarray]] = []
    orig = mem._belief

    def spy(T, b=-1, e_row=-1, e_q=None, w_row=-1, w_q=None):  # type: ignore[no-untyped-def]
        seen.append((w_row, None if w_q is None else w_q.copy()))
        return orig(T, b, e_row, e_q, w_row, w_q)

    mem._belief = spy  # type: ignore[method-assign]
    try:
        mem.predict(X)
    finally:
        del mem._belief
    hits = {k: 0 for k in PROPAGATION}
    n = 0
    for x, t, (row, q) in zip(X, y, seen, strict=True):
        if t is None or lab.size == 0:
            continue
        n += 1
        dx = ((W - x) ** 2).sum(axis=1)
        near = nv[lab[int(np.argmin(dx))]]
        hop = _hop_nearest(wm, row, nv, labelled)
        out = {"weight-nearest": near, "weight-knn3": nv[lab[np.argsort(dx)[:3]]].sum(axis=0),
               "context-nearest": nv[lab[int(np.argmin(wm.distances(q, lab)))]],
               "hop-nearest": near if hop is None else hop,
               "harmonic": H[row] if H[row].sum() > 0 else near}
        for k, bel in out.items():
            hits[k] += mem.labels[int(np.argmax(bel))] == t
    return {k: h / max(n, 1) for k, h in hits.items()}


def propagation_study(seeds: Sequence[int], sets: Sequence[str] | None = None,
                      jsonl: str | None = None) -> list[dict[str, Any]]:
    """:func:`propagation_scores` of DM-ARM SOARIN beside the single Gamma-GWR layer, per
    data set of ``STUDY_SETS`` (not the office) and seed; rows in the ``readout_study`` format."""
    import json

    out = []
    for seed in seeds:
        for name, a, epochs in STUDY_SETS:
            if name == "office" or (sets is not None and name not in sets):
                continue
            data = load(name, seed)
            labels = few_labels(data[1], LABELS_PER_CLASS, seed)
            base = run_layer("gamma-gwr", a, data, epochs, labels)
            classes = tuple(sorted(set(data[3]) | {v for v in labels if v is not None}))
            mem = DMARM(data[0].shape[1], labels=classes, config=dmarm_config("soarin", a, data[0].shape[1]),
                        variant="soarin", seed=seed)
            for _ in range(epochs):
                for x, lab in zip(data[0], labels, strict=True):
                    mem.step(x, label=lab)
                mem.end_epoch()
            mem.reset_context()
            scores = propagation_scores(mem, data[2], data[3])
            for row in ({"model": "gamma-gwr", **base},
                        {"model": "dmarm-soarin", "label_acc": readout_scores(mem, data[2], data[3], ())[0],
                         "readouts": scores}):
                row = {"data": name, "a_T": a, "epochs": epochs, "seed": seed, **row}
                out.append(row)
                if jsonl:
                    with open(jsonl, "a") as f:
                        f.write(json.dumps(row) + "\n")
    return out


# ---------------------------------------------------------------------- SOARIN against the curve
#: Gamma-GWR operating points of the curve (``bench.memory.WORLD_READINGS`` / ``READINGS`` names)
CURVE_WORLD = ("gamma-gwr", "gamma-gwr matched to a_T 0.9995", "gamma-gwr matched to a_T 0.9997",
               "gamma-gwr matched to a_T 0.9999")
CURVE_ROUTE = ("gamma-gwr", "gamma-gwr matched to a_T 0.9992", "gamma-gwr matched to a_T 0.9995",
               "gamma-gwr matched to a_T 0.9997")


def _interp(x: float, xs: Sequence[float], ys: Sequence[float]) -> float:
    """Piecewise-linear ``y(x)`` through the points sorted by ``xs`` (linear extrapolation)."""
    o = np.argsort(xs)
    xs, ys = np.asarray(xs, dtype=float)[o], np.asarray(ys, dtype=float)[o]
    i = int(np.clip(np.searchsorted(xs, x) - 1, 0, len(xs) - 2))
    return float(ys[i] + (ys[i + 1] - ys[i]) * (x - xs[i]) / (xs[i + 1] - xs[i]))


def curve_point(res: dict[str, Any], soarin: str, curve: Sequence[str], late: int = 5) -> dict[str, Any]:
    """SOARIN's (episodic neurons at the last traverse, TQE summed over the last ``late``
    traverses) against Gamma-GWR's neurons-vs-TQE curve through the ``curve`` readings.

    :return: both points, Gamma-GWR's TQE at SOARIN's neurons (``tqe_gwr_at_n``, interpolated),
        the neurons Gamma-GWR needs for SOARIN's TQE (``n_gwr_at_tqe``), and the default pair.
    """
    pts = [(res[c]["episodic"][-1], sum(res[c]["tqe"][-late:])) for c in curve]
    n_s, q_s = res[soarin]["episodic"][-1], sum(res[soarin]["tqe"][-late:])
    q_at = _interp(n_s, [p[0] for p in pts], [p[1] for p in pts])
    n_at = _interp(q_s, [p[1] for p in pts], [p[0] for p in pts])
    n_d, q_d = pts[0]
    return {"soarin": (n_s, q_s), "curve": pts, "tqe_gwr_at_n": q_at, "n_gwr_at_tqe": n_at,
            "tqe_vs_curve": q_s / q_at - 1.0, "neurons_vs_curve": n_s / n_at - 1.0,
            "neurons_vs_default": n_s / n_d - 1.0, "tqe_last_vs_default":
                res[soarin]["tqe"][-1] / res[curve[0]]["tqe"][-1] - 1.0,
            "below_curve": bool(q_s <= q_at),
            # outside the curve's span: the interpolant is a linear extrapolation
            "n_extrapolated": not min(p[0] for p in pts) <= n_s <= max(p[0] for p in pts),
            "tqe_extrapolated": not min(p[1] for p in pts) <= q_s <= max(p[1] for p in pts)}


def study_markdown(summary: Sequence[dict[str, Any]], model: str, only: Sequence[str] | None = None) -> str:
    """Markdown pivot of :func:`study_summary` for one DM-ARM ``model``: a row per readout, a
    column per data set; cells ``accuracy (difference to the single Gamma-GWR layer +- 95%)``."""
    cols = []
    for s in summary:
        c = (s["data"], s["a_T"], s["epochs"])
        if c not in cols:
            cols.append(c)
    name = {c: f"{c[0]}{' ' + format(c[1], '.2f') if c[1] else ''}{', ' + str(c[2]) + ' ep' if c[0] == 'iris' else ''}"
            for c in cols}
    n = {c: max(s["seeds"] for s in summary if (s["data"], s["a_T"], s["epochs"]) == c) for c in cols}
    lines = ["| readout | " + " | ".join(f"{name[c]} (n={n[c]})" for c in cols) + " |",
             "|---|" + "---|" * len(cols)]
    for single in ("gamma-gwr", "soarin"):
        cells = []
        for c in cols:
            s = next((s for s in summary if (s["data"], s["a_T"], s["epochs"]) == c and s["model"] == single), None)
            cells.append(f"{s['acc'][0]:.3f}" if s else "-")
        lines.append(f"| single {single} layer | " + " | ".join(cells) + " |")
    readouts = [s["readout"] for s in summary if s["model"] == model]
    for r in dict.fromkeys(readouts):
        if only is not None and r not in only:
            continue
        cells = []
        for c in cols:
            s = next((s for s in summary if (s["data"], s["a_T"], s["epochs"]) == c and s["model"] == model
                      and s["readout"] == r), None)
            cells.append(f"{s['acc'][0]:.3f} ({s['diff'][0]:+.3f} +- {s['diff'][1]:.3f})" if s else "-")
        lines.append(f"| {r} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    """``python -m dmarm_gym.bench.gwr --readouts --seeds 0 1 2 3 4 [--sets ...] [--jsonl F]``:
    the readout study (``--from F``: summarise rows already in a JSON-lines file)."""
    import argparse
    import json

    ap = argparse.ArgumentParser(prog="python -m dmarm_gym.bench.gwr")
    ap.add_argument("--readouts", action="store_true", help="run the readout study over --seeds")
    ap.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2, 3, 4])
    ap.add_argument("--sets", nargs="+", default=None, choices=sorted({s for s, *_ in STUDY_SETS}))
    ap.add_argument("--jsonl", default=None, help="append each measured row to this file")
    ap.add_argument("--cache", default=None, help="office stream cache, '{seed}' in the name")
    ap.add_argument("--from", dest="src", default=None, help="summarise this JSON-lines file instead")
    ap.add_argument("--only", nargs="+", default=None, help="readouts shown in the table")
    ap.add_argument("--score", nargs="+", default=None, metavar="READOUT[:K]",
                    help="--readouts: score only these readouts (belief_k K, default 1); "
                         "--readout-speed: time these")
    ap.add_argument("--json", action="store_true", help="print the summary as JSON")
    ap.add_argument("--markdown", default=None, metavar="MODEL",
                    help="print a markdown pivot for this DM-ARM model (dmarm-soarin, dmarm-gamma-gwr)")
    ap.add_argument("--propagation", action="store_true",
                    help="working-layer readouts incl. label propagation along edges over --seeds")
    ap.add_argument("--readout-speed", action="store_true",
                    help="median frozen-step time per readout on one office map (--cache, --seeds: first)")
    ap.add_argument("--reference", action="store_true",
                    help="our gamma-gwr layer under the reference demo's protocol (docs/model.md table)")
    ap.add_argument("--curve", choices=("world", "route"), default=None,
                    help="SOARIN's default against Gamma-GWR's neurons-vs-TQE curve over --seeds")
    ap.add_argument("--logs", default=None,
                    help="--curve: read bench.memory outputs (last line JSON), '{seed}' in the name")
    args = ap.parse_args(argv)
    import os

    from dmarm_gym.memory.dmarm import READOUTS

    score = None
    if args.score:
        score = []
        for item in args.score:
            mode, _, k = item.partition(":")
            if mode not in READOUTS or (k and not (k.isdigit() and int(k) >= 1)):
                ap.error(f"--score: {item!r} is not READOUT[:K] with READOUT one of {READOUTS} and K >= 1")
            score.append((mode, int(k) if k else 1))

    if args.src and not os.path.isfile(args.src):
        ap.error(f"--from: no such file {args.src!r}")
    if args.logs:
        missing = [args.logs.format(seed=s) for s in args.seeds if not os.path.isfile(args.logs.format(seed=s))]
        if missing:
            ap.error(f"--logs: no such file(s) {missing}")
    if args.readout_speed:
        seed = args.seeds[0]
        kw = {"modes": tuple(m for m, _ in score)} if score else {}
        r = readout_speed(seed, args.cache.format(seed=seed) if args.cache else None, **kw)
        print(json.dumps(r))
        return 0
    if args.reference:
        for row in REFERENCE_ROWS:
            r = reference_protocol(*row)
            print(json.dumps(r) if args.json else
                  f"{r['data']:<7} a_T {r['a_T']:.2f} epochs {r['epochs']}: peak {r['peak']:>5} final "
                  f"{r['final']:>5} ATQE first {r['atqe'][0]:.4f} last {r['atqe'][-1]:.4f}", flush=True)
        return 0
    if args.curve:
        from dmarm_gym.bench import memory as bm

        world = args.curve == "world"
        curve, soarin = (CURVE_WORLD, "soarin (default)") if world else (CURVE_ROUTE, "eq9-R1 (default)")
        pts = []
        for seed in args.seeds:
            if args.logs:
                with open(args.logs.format(seed=seed)) as f:
                    res = json.loads(f.read().strip().splitlines()[-1])
            elif world:
                res = bm.world_readings(10, seed, [*curve, soarin],
                                        args.cache.format(seed=seed) if args.cache else None)
            else:
                res = bm.readings(10, seed=seed, names=[*curve, soarin])
            pts.append({"seed": seed, **curve_point(res, soarin, curve)})
        if args.json:
            print(json.dumps(pts))
            return 0
        print(f"SOARIN default vs Gamma-GWR's curve ({args.curve} stream, 10 traverses; TQE summed "
              f"over traverses 6-10; neurons: episodic, traverse 10)")
        print(f"{'seed':>4} {'SOARIN n':>8} {'TQE':>8} {'GWR curve (n, TQE)':<44} {'GWR TQE at n':>12} "
              f"{'GWR n at TQE':>12} {'below':>5}")
        for p in pts:
            c = " ".join(f"({n},{q:.0f})" for n, q in p["curve"])
            print(f"{p['seed']:>4} {p['soarin'][0]:>8} {p['soarin'][1]:>8.0f} {c:<44} "
                  f"{p['tqe_gwr_at_n']:>11.0f}{'*' if p['n_extrapolated'] else ' '} "
                  f"{p['n_gwr_at_tqe']:>11.0f}{'*' if p['tqe_extrapolated'] else ' '} {str(p['below_curve']):>5}")
        print("*: outside the measured curve, linear extrapolation")
        for key, what in (("tqe_vs_curve", "SOARIN TQE vs GWR at equal neurons"),
                          ("neurons_vs_curve", "SOARIN neurons vs GWR at equal TQE"),
                          ("neurons_vs_default", "SOARIN neurons vs GWR default"),
                          ("tqe_last_vs_default", "SOARIN TQE tr. 10 vs GWR default")):
            m, h = mean_ci([100 * p[key] for p in pts])
            print(f"{what:<38} {m:+6.1f}% +- {h:.1f} (95% t, {len(pts)} seeds; "
                  f"range {min(100 * p[key] for p in pts):+.1f} .. {max(100 * p[key] for p in pts):+.1f})")
        return 0
    if args.src:
        with open(args.src) as f:
            rows = [json.loads(line) for line in f if line.strip()]
    elif args.propagation:
        rows = propagation_study(args.seeds, args.sets, args.jsonl)
    elif args.readouts:
        rows = readout_study(args.seeds, args.sets, args.jsonl, args.cache, score)
    else:
        print(table(run()))
        return 0
    summ = study_summary(rows)
    if args.markdown:
        print(study_markdown(summ, args.markdown, args.only))
    else:
        print(json.dumps(summ) if args.json else study_table(summ, args.only))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
