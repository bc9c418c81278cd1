"""Memory benchmark: microseconds per DM-ARM step and per BMU search, bytes per episodic neuron.

Layers are built to size directly (neurons along a smooth random trajectory, with the gamma
contexts that trajectory implies, chained by edges and temporal links), then real learning
steps walk along the trajectory so most steps update and a few insert, as on a route.
Also ``readings(...)``: the eq. 9 / eq. 16 comparison quoted in ``docs/model.md``
(``python -m dmarm_gym.bench.memory --readings``).
"""

from __future__ import annotations

import argparse
import json
import time
from typing import Any

import numpy as np

from dmarm_gym.memory import DMARM, SOARIN
from dmarm_gym.memory.dmarm import matched_a_T
from dmarm_gym.memory.streams import PLACES, route_arrays

SIZES = (100, 1_000, 10_000)
DIM = 64


def _trajectory(n: int, dim: int, rng: np.random.Generator) -> np.ndarray:
    """Smooth walk in [0, 1]^dim whose consecutive points are ~0.06 rms apart."""
    steps = rng.normal(scale=0.06, size=(n, dim))
    x = 0.5 + np.cumsum(steps, axis=0)
    return 0.5 + 0.4 * np.sin(x)  # fold into [0.1, 0.9]


def _fill(layer: SOARIN, traj: np.ndarray, labels: int = 0) -> None:
    """Insert one neuron per trajectory point with its implied gamma contexts; chain edges."""
    K, beta = layer.K, layer.params.beta
    ctx = np.zeros((K, layer.dim))
    prev = -1
    for w in traj:
        nid = layer.add_neuron(np.vstack([w[None, :], ctx]))
        layer._r[layer.row_of(nid)] = 0.5
        if prev >= 0:
            layer.add_edge(prev, nid)
            if layer.temporal:
                layer.link(prev, nid)
        if K:
            v = np.vstack([w[None, :], ctx])
            ctx = beta * w[None, :] + (1.0 - beta) * v[:-1]
        prev = nid
    if labels and "votes" in layer._extras:
        votes = layer.extra("votes")
        votes[np.arange(layer.n), np.arange(layer.n) % labels] = 1.0


def build(n_episodic: int, dim: int = DIM, seed: int = 0) -> tuple[DMARM, np.ndarray]:
    """A DM-ARM with ``n_episodic`` WML and EML neurons and ``n/10`` SML neurons (K = 2)."""
    rng = np.random.default_rng(seed)
    # unbounded layers: the sizes are built directly, beyond SOARIN's default capacity caps
    free = {"max_neurons": None, "max_idle": None, "probation_idle": None}
    mem = DMARM(dim, labels=PLACES, seed=seed, config={k: dict(free) for k in ("working", "episodic", "semantic")})
    traj = _trajectory(n_episodic, dim, rng)
    _fill(mem.wm, traj)
    _fill(mem.em, traj)
    _fill(mem.sm, traj[::10], labels=len(PLACES))
    loc = mem.em.extra("loc")
    loc[:, 0] = np.arange(mem.em.n) * 0.05
    mem.em.extra("loc_n")[:] = 1.0
    return mem, traj


def _median_us(samples: list[int]) -> float:
    return float(np.median(samples)) / 1e3


def run(quick: bool = False) -> dict[str, Any]:
    """Time full learning steps and BMU searches at each size; measure bytes per neuron."""
    rows = []
    for n in SIZES:
        n_steps = (200 if quick else 2000) if n <= 1_000 else (100 if quick else 500)
        mem, traj = build(n)
        rng = np.random.default_rng(1)
        X = np.clip(traj + rng.normal(scale=0.005, size=traj.shape), 0, 1)
        start = n // 4
        idx = [start + (i % (n - start)) for i in range(n_steps)]
        for i in idx[:20]:  # warm-up: contexts and caches
            mem.step(X[i], pose=(0.0, 0.0))
        t_step, c_step = [], []
        pc, tc = time.perf_counter_ns, time.thread_time_ns
        for k, i in enumerate(idx):
            lab = PLACES[i % 3] if k % 20 == 0 else None
            c0, t0 = tc(), pc()
            mem.step(X[i], label=lab, pose=(i * 0.05, 0.0))
            t1, c1 = pc(), tc()
            t_step.append(t1 - t0)
            c_step.append(c1 - c0)
        t_bmu = []
        em = mem.em
        for i in idx[: max(n_steps // 2, 100)]:
            x = X[i]
            t0 = pc()
            em.match(x, exact=False)  # the search DMARM.step runs
            t_bmu.append(pc() - t0)
        # frozen step alone vs frozen step + sequence filter (memory/localize.py), interleaved
        from dmarm_gym.memory.localize import SequenceLocalizer

        loc = SequenceLocalizer(mem)
        fz = idx[: max(n_steps // 2, 100)]
        for i in fz[:10]:  # warm-up: builds the transition model once
            loc.step(X[i], 0.05)
        # the particle filter (memory.localize.Localizer, the env's default) from the first
        # frozen sample's stored location, odometry along the stored locations (0.05 m apart)
        from dmarm_gym.memory.localize import Localizer

        ploc = Localizer(mem, method="particles")
        ploc.reset(pose=(fz[0] * 0.05, 0.0, 0.0))
        for i in fz[:10]:
            ploc.update(mem.step(X[i], learn=False), x=X[i], odometry=(i * 0.05, 0.0, 0.0))
        t_fz, t_fl, t_pf = [], [], []
        for i in fz:
            t0 = pc()
            r = mem.step(X[i], learn=False)
            t1 = pc()
            ploc.update(r, x=X[i], odometry=(i * 0.05, 0.0, 0.0))
            t2 = pc()
            loc.step(X[i], 0.05)
            t_fz.append(t1 - t0)
            t_pf.append(t2 - t0)
            t_fl.append(pc() - t2)
        em_bytes = em.nbytes()
        # float64 rows + float32 search mirror + block norms, row norm, regularity, id, location
        exact = em.n * ((em._S.shape[1] + em._bn.shape[1] + 2) * 8 + em._S.shape[1] * 4) + em.n * 8 + em.n * 3 * 8
        rows.append({
            "n_episodic": em.n, "n_working": mem.wm.n, "n_semantic": mem.sm.n,
            "step_us": _median_us(t_step), "step_p90_us": float(np.percentile(t_step, 90)) / 1e3,
            "step_cpu_us": _median_us(c_step),
            "bmu_us": _median_us(t_bmu),
            "frozen_step_us": _median_us(t_fz), "frozen_filter_step_us": _median_us(t_fl),
            "frozen_particle_step_us": _median_us(t_pf),
            "frozen_particle_step_mean_us": float(np.mean(t_pf)) / 1e3,
            "frozen_step_mean_us": float(np.mean(t_fz)) / 1e3,
            "bytes_per_episodic_neuron": em_bytes / em.n,
            "array_bytes_per_episodic_neuron_exact": exact / em.n,
            "steps": n_steps,
        })
    r1000 = next(r for r in rows if 900 <= r["n_episodic"] <= 1200)
    return {"dim": DIM, "K": 2, "rows": rows, "target_step_us_at_1000": 200.0,
            "meets_target": bool(r1000["step_us"] <= 200.0),
            "filter_ratio_at_1000": r1000["frozen_filter_step_us"] / r1000["frozen_step_us"],
            "filter_meets_target": bool(r1000["frozen_filter_step_us"] <= 2.0 * r1000["frozen_step_us"]),
            "particle_ratio_at_1000": r1000["frozen_particle_step_us"] / r1000["frozen_step_us"],
            "particle_mean_ratio_at_1000": r1000["frozen_particle_step_mean_us"] / r1000["frozen_step_mean_us"],
            "particle_meets_target": bool(r1000["frozen_particle_step_us"] <= 2.0 * r1000["frozen_step_us"])}


def table(results: dict[str, Any]) -> str:
    """Human-readable table of :func:`run` results."""
    lines = [f"DM-ARM memory, {results['dim']}-D input, K = {results['K']} "
             f"(median of timed steps; target <= {results['target_step_us_at_1000']:.0f} us "
             f"per full step at 1,000 episodic neurons: {'met' if results['meets_target'] else 'MISSED'})",
             f"{'episodic':>9} {'working':>8} {'semantic':>9} {'step us':>9} {'cpu us':>8} {'p90 us':>8} "
             f"{'BMU us':>8} {'frozen us':>10} {'+filter us':>11} {'+particles us':>14} {'B/neuron':>9} {'B/neuron arrays':>16}"]
    for r in results["rows"]:
        lines.append(f"{r['n_episodic']:>9,} {r['n_working']:>8,} {r['n_semantic']:>9,} "
                     f"{r['step_us']:>9.1f} {r['step_cpu_us']:>8.1f} {r['step_p90_us']:>8.1f} {r['bmu_us']:>8.1f} "
                     f"{r['frozen_step_us']:>10.1f} {r['frozen_filter_step_us']:>11.1f} "
                     f"{r['frozen_particle_step_us']:>14.1f} "
                     f"{r['bytes_per_episodic_neuron']:>9,.0f} "
                     f"{r['array_bytes_per_episodic_neuron_exact']:>16,.0f}")
    lines.append("step us: wall-clock median (the target); cpu us: thread CPU time median (excludes "
                 "time descheduled on a busy machine). B/neuron: allocated EML arrays (incl. doubling "
                 "slack) + edge/link containers, per live neuron; arrays: exact-size rows only (float64 rows + "
                 "float32 search mirror). BMU us: EML search as DMARM.step runs it (float32 screen). "
                 "frozen us: step(learn=False); +filter us: the same step plus one SequenceLocalizer "
                 f"update with odometry (target <= 2x frozen at 1,000 episodic neurons: "
                 f"{results['filter_ratio_at_1000']:.2f}x, "
                 f"{'met' if results['filter_meets_target'] else 'MISSED'}); +particles us: the same "
                 "step plus one Localizer(method='particles') update on odometry along the stored "
                 "locations (views weighed every 0.4 m, so the median is a step without a weighing: "
                 f"median {results['particle_ratio_at_1000']:.2f}x, "
                 f"{'met' if results['particle_meets_target'] else 'MISSED'}; mean "
                 f"{results['particle_mean_ratio_at_1000']:.2f}x).")
    return "\n".join(lines)


# ---------------------------------------------------------------------- model readings
def _traverses(variant: str, config: dict | None, n_traverses: int, dim: int, seed: int,
               label_rate: float = 0.05) -> dict[str, Any]:
    X, L, P, T = route_arrays(n_traverses + 1, dim, seed=seed)
    mem = DMARM(dim, labels=PLACES, config=config, variant=variant, seed=seed)
    rng = np.random.default_rng(seed + 1)
    counts, tqe = [], []
    for t in range(n_traverses):
        idx = np.flatnonzero(T == t)
        mem.reset_context()
        q = 0.0
        for i in idx:
            lab = L[i] if rng.random() < label_rate else None
            q += mem.step(X[i], label=lab, pose=P[i]).quantisation_error
        mem.replay()
        counts.append(mem.n_neurons["episodic"])
        tqe.append(round(q, 1))
    idx = np.flatnonzero(T == n_traverses)  # unseen traverse, frozen
    mem.reset_context()
    res = [mem.step(X[i], learn=False) for i in idx]
    acc = float(np.mean([r.label == L[i] for r, i in zip(res, idx, strict=True)]))
    from dmarm_gym.memory.metrics import localization_rate
    loc = localization_rate([r.location for r in res], P[idx], 0.5)
    return {"episodic": counts, "tqe": tqe, "final": mem.n_neurons, "label_acc": acc,
            "loc_rate_0.5m": loc}


_OLD_GWR = dict(distance="gamma", context_rule="printed", habituate_inserts=True, edge_rule="bmu",
                epoch_steps=0, context_source="winner", habituate_first=False)
#: the project's gamma-gwr before issue 13 (SOARIN's rules with a fixed threshold)
OLD_GAMMA_GWR = {"working": {**_OLD_GWR, "a_T": 0.999, "use_regularity": False, "max_age": 50},
                 "episodic": {**_OLD_GWR, "a_T": 0.999, "max_age": 50},
                 "semantic": {**_OLD_GWR, "a_T": 0.997, "max_age": 500}}
#: eq. 3 read as the gamma memory of Gamma-GWR (beta acts at k = 1) in every layer
_EQ3_GAMMA = {k: {"context_rule": "gamma"} for k in ("working", "episodic", "semantic")}

READINGS: dict[str, tuple[str, dict | None]] = {
    "gamma-gwr": ("gamma-gwr", None),
    "gamma-gwr (old rules)": ("gamma-gwr", OLD_GAMMA_GWR),
    "gamma-gwr max_age 2000": ("gamma-gwr", {k: {"max_age": 2000} for k in ("working", "episodic", "semantic")}),
    "gamma-gwr max_age 20000": ("gamma-gwr", {k: {"max_age": 20000} for k in ("working", "episodic", "semantic")}),
    **{f"gamma-gwr matched to a_T {a}": ("gamma-gwr", {k: {"a_T": matched_a_T(a, DIM)} for k in ("working", "episodic")})
       for a in (0.9992, 0.9995, 0.9997)},
    "eq3-gamma (soarin)": ("soarin", _EQ3_GAMMA),
    **{f"readout {m} k{k} (soarin)": ("soarin", {"readout": m, "belief_k": k})
       for m, k in (("nearest", 1), ("episodic", 1), ("votes", 3), ("neighbourhood", 1), ("nearest", 3))},
    "readout nearest (gamma-gwr)": ("gamma-gwr", {"readout": "nearest"}),
    "eq3-printed, beta .3 (soarin)": ("soarin", {k: {"beta": 0.3} for k in ("working", "episodic", "semantic")}),
    "eq9-literal": ("soarin", {k: {"threshold_rule": "literal"} for k in ("working", "episodic")}),
    "eq9-R1 (default)": ("soarin", None),
    "eq9-R1 WML reset .997 (old default)": ("soarin", {"working": {"a_reset": 0.997}}),
    "eq9-R1 reset .995": ("soarin", {k: {"a_reset": 0.995} for k in ("working", "episodic")}),
    "soarin + rest pruning": ("soarin", {"rest_pruning": True}),
    "eq9-R2 margin 5e-4": ("soarin", {k: {"threshold_rule": "r2", "margin": 5e-4} for k in ("working", "episodic")}),
    "eq9-R2 margin 5e-5": ("soarin", {k: {"threshold_rule": "r2", "margin": 5e-5} for k in ("working", "episodic")}),
    "eq16-gamma": ("soarin", {"semantic": {"distance": "gamma"}}),
    "eq16-printed": ("soarin", {"semantic": {"distance": "cosine-printed"}}),
    "sml-insert-and": ("soarin", {"label_insertion": "and"}),
    "sml-insert-and-gamma": ("soarin", {"label_insertion": "and", "semantic": {"distance": "gamma"}}),
    "sml-insert-mismatch": ("soarin", {"label_insertion": "mismatch"}),
    "sml-max-age-50": ("soarin", {"semantic": {"max_age": 50}}),
    "sml-and-max-age-50": ("soarin", {"label_insertion": "and", "semantic": {"max_age": 50}}),
}


def readings(n_traverses: int = 10, dim: int = 64, seed: int = 0,
             names: list[str] | None = None) -> dict[str, Any]:
    """Run the candidate readings of eqs. 9 and 16 on the same route stream."""
    out = {}
    for name in names or list(READINGS):
        variant, cfg = READINGS[name]
        t0 = time.perf_counter()
        out[name] = _traverses(variant, cfg, n_traverses, dim, seed)
        out[name]["seconds"] = round(time.perf_counter() - t0, 1)
    return out


# ---------------------------------------------------------------------- world stream
#: variants fed the recorded office stream by ``--world`` (see docs/model.md, "World stream")
WORLD_READINGS: dict[str, tuple[str, dict | None]] = {
    "gamma-gwr": ("gamma-gwr", None),
    "soarin (default)": ("soarin", None),
    "gamma-gwr (old rules)": ("gamma-gwr", OLD_GAMMA_GWR),
    "soarin, eq. 3 gamma memory": ("soarin", _EQ3_GAMMA),
    "soarin, readout nearest (old default)": ("soarin", {"readout": "nearest"}),
    **{f"gamma-gwr matched to a_T {a}": ("gamma-gwr", {k: {"a_T": matched_a_T(a, DIM)} for k in ("working", "episodic")})
       for a in (0.9995, 0.9997, 0.9999)},
    "soarin, readout episodic": ("soarin", {"readout": "episodic"}),
    "gamma-gwr, readout nearest": ("gamma-gwr", {"readout": "nearest"}),
    "soarin, WML reset .997 (old default)": ("soarin", {"working": {"a_reset": 0.997}}),
    "soarin + rest pruning": ("soarin", {"rest_pruning": True}),
    "gamma-gwr + rest pruning": ("gamma-gwr", {"rest_pruning": True}),
    "gamma-gwr, EML a_T .997": ("gamma-gwr", {"episodic": {"a_T": matched_a_T(0.997, DIM)}}),
    "soarin, EML a_T .997": ("soarin", {"episodic": {"a_T": 0.997, "a_reset": 0.995}}),
    "gamma-gwr, EML a_T .995": ("gamma-gwr", {"episodic": {"a_T": matched_a_T(0.995, DIM)}}),
    "soarin, EML max_age 5": ("soarin", {"episodic": {"max_age": 5}}),
    # bounded growth (docs/model.md, "Bounded growth"; measured with --traverses 15)
    "soarin, unbounded": ("soarin", {**{k: {"max_neurons": None, "max_idle": None, "probation_idle": None}
                                        for k in ("working", "episodic", "semantic")},
                                     "replay_budget": None}),
    "soarin, no caps": ("soarin", {"working": {"max_neurons": None}, "semantic": {"max_neurons": None},
                                   "episodic": {"max_neurons": None, "probation_idle": None}}),
    "soarin, no probation (previous default)": ("soarin", {"episodic": {"probation_idle": None}}),
    "soarin, multi-floor (WML/EML max_idle 30000, EML irregular-first)": ("soarin", {
        "working": {"max_idle": 30_000}, "episodic": {"max_idle": 30_000, "eviction": "irregular-first"}}),
    "soarin, replay budget 64": ("soarin", {"replay_budget": 64}),
    "soarin, WML/EML max_idle 30000 (lru)": ("soarin", {
        "working": {"max_idle": 30_000}, "episodic": {"max_idle": 30_000}}),
    "soarin, WML/EML max_idle 20000, EML irregular-first": ("soarin", {
        "working": {"max_idle": 20_000}, "episodic": {"max_idle": 20_000, "eviction": "irregular-first"}}),
    "soarin, WML/EML max_idle 5000, no caps": ("soarin", {
        "working": {"max_idle": 5000, "max_neurons": None},
        "episodic": {"max_idle": 5000, "max_neurons": None, "probation_idle": None},
        "semantic": {"max_idle": None, "max_neurons": None}, "replay_budget": None}),
}


def world_readings(traverses: int = 10, seed: int = 0, names: list[str] | None = None,
                   cache: str | None = None) -> dict[str, Any]:
    """Feed the recorded office stream (``runner.record``) to the named ``WORLD_READINGS``.

    :param cache: ``.npz`` path: the stream is loaded from it if present, else recorded and saved.
    :return: name -> episodic neurons and TQE per traverse, final counts, mean place accuracy
        and localization (0.5 m) over the last five traverses, seconds.
    """
    import os

    from dmarm_gym.experiments import runner

    unknown = sorted(set(names or ()) - set(WORLD_READINGS))
    if unknown:
        raise ValueError(f"unknown world reading(s) {unknown}; known: {sorted(WORLD_READINGS)}")
    if cache and os.path.exists(cache):
        with np.load(cache, allow_pickle=False) as z:
            info = json.loads(str(z["info"]))
            stream = runner.Stream("office", seed, z["features"], z["poses"],
                                   [r or None for r in z["regions"].tolist()],
                                   [lab or None for lab in z["labels"].tolist()], z["traverse"], info)
        if stream.n_traverses != traverses:
            raise ValueError(f"cache {cache!r} holds {stream.n_traverses} traverses, not {traverses}")
    else:
        stream = runner.record("office", traverses, seed=seed)
        if cache:
            np.savez(cache, features=stream.features, poses=stream.poses, traverse=stream.traverse,
                     regions=np.array([r or "" for r in stream.regions]),
                     labels=np.array([lab or "" for lab in stream.labels]), info=json.dumps(stream.info))
    places = sorted({r for r in stream.regions if r})
    out: dict[str, Any] = {}
    for name in names or list(WORLD_READINGS):
        variant, cfg = WORLD_READINGS[name]
        t0 = time.perf_counter()
        mem = runner.make_memory(places, stream.features.shape[1], variant, seed, cfg)
        ms = runner.feed(stream, mem).metrics
        out[name] = {"episodic": [m.neurons_episodic for m in ms], "tqe": [round(m.tqe) for m in ms],
                     "final": dict(mem.n_neurons), "working": ms[-1].neurons_working,
                     "semantic": ms[-1].neurons_semantic,
                     "place_acc": round(float(np.mean([m.place_accuracy for m in ms[-5:]])), 3),
                     "loc_0.5": round(float(np.mean([m.localization[0.5] for m in ms[-5:]])), 3),
                     "seconds": round(time.perf_counter() - t0, 1)}
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m dmarm_gym.bench.memory")
    ap.add_argument("--readings", action="store_true", help="compare eq. 9 / eq. 16 readings")
    ap.add_argument("--traverses", type=int, default=10)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--only", nargs="*", default=None, help="names of readings to run")
    ap.add_argument("--world", action="store_true",
                    help="feed the recorded office stream to WORLD_READINGS instead of the synthetic one")
    ap.add_argument("--cache", default=None, help="--world: .npz cache of the recorded stream")
    args = ap.parse_args(argv)
    if args.world:
        res = world_readings(args.traverses, args.seed, args.only, args.cache)
        for name, r in res.items():
            print(f"{name:<38} EML per traverse {r['episodic']}")
            print(f"{'':<38} TQE per traverse {r['tqe']}")
            print(f"{'':<38} WML {r['working']} SML {r['semantic']} place acc (tr. 6-10) {r['place_acc']:.3f} "
                  f"loc@0.5m (tr. 6-10) {r['loc_0.5']:.3f} ({r['seconds']} s)")
        print(json.dumps(res))
        return 0
    if not args.readings:
        print(table(run(quick=False)))
        return 0
    res = readings(args.traverses, seed=args.seed, names=args.only)
    for name, r in res.items():
        print(f"{name:<20} EML per traverse {r['episodic']}")
        print(f"{'':<20} TQE per traverse {r['tqe']}")
        print(f"{'':<20} final {r['final']} label acc {r['label_acc']:.3f} "
              f"loc@0.5m {r['loc_rate_0.5m']:.3f} ({r['seconds']} s)")
    print(json.dumps(res))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
