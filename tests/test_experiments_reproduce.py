"""``dmarm reproduce --quick``: files with sane contents, identical streams, claim checks."""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path

import pytest

from dmarm_gym.cli import main
from dmarm_gym.experiments import reproduce, runner


@pytest.fixture(scope="module")
def quick(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("reproduce")
    assert main(["reproduce", "--quick", "--out", str(out), "--quiet"]) == 0
    return out


def _rows(path: Path) -> list[dict[str, str]]:
    with path.open(newline="") as fh:
        return list(csv.DictReader(fh))


def test_quick_writes_results_with_per_traverse_rows(quick: Path) -> None:
    s = reproduce.Settings.make(quick=True)
    rows = _rows(quick / "mapping.csv")
    assert len(rows) == 2 * s.traverses  # one row per traverse and variant
    for variant in reproduce.VARIANTS:
        sel = [r for r in rows if r["variant"] == variant]
        assert [int(r["traverse"]) for r in sel] == list(range(s.traverses))
    for r in rows:
        for key in ("tqe", "mqe", "place_accuracy", *(f"loc_{x:g}" for x in runner.RADII)):
            assert math.isfinite(float(r[key])), key
        assert 0 < int(r["neurons_episodic"]) <= int(r["steps"])
        assert int(r["steps"]) <= s.max_steps
        rates = [float(r[f"loc_{x:g}"]) for x in runner.RADII]
        assert rates == sorted(rates) and 0 <= rates[0] and rates[-1] <= 1
        assert float(r["tqe"]) == pytest.approx(float(r["mqe"]) * int(r["steps"]))
    summary = json.loads((quick / "results.json").read_text())
    assert summary["settings"]["quick"] is True and summary["settings"]["seeds"] == [0]
    assert [(r["variant"], r["traverse"], r["tqe"]) for r in summary["mapping"]] == [
        (r["variant"], int(r["traverse"]), float(r["tqe"])) for r in rows]
    assert summary["wall_time_s"] > 0


def test_soarin_and_gamma_gwr_saw_the_identical_stream(quick: Path) -> None:
    summary = json.loads((quick / "results.json").read_text())
    s = reproduce.Settings.make(quick=True)
    d = summary["stream_digests"]["0"]
    assert summary["identical_stream"] is True
    assert d["soarin"] == d["gamma-gwr"]
    # and it is the stream the seeded world produces (recorded again independently)
    again = runner.record(s.floor_a, s.traverses, seed=0, label_rate=s.label_rate, max_steps=s.max_steps)
    assert again.digest() == d["soarin"]


def test_forgetting_and_behaviour_tables(quick: Path) -> None:
    f = _rows(quick / "forgetting.csv")
    assert [r["condition"] for r in f] == list(reproduce.FORGETTING_CONDITIONS)
    for r in f:
        for key in ("acc_before", "acc_after", "loc0.5_before", "loc0.5_after"):
            assert 0.0 <= float(r[key]) <= 1.0, key
        assert int(r["neurons_episodic_after"]) >= 1
    b = _rows(quick / "behaviour.csv")
    policies = {r["policy"] for r in b}
    assert {"rules on true place", "fixed AVOID", "fixed WALL", "fixed FAST"} <= policies
    seeds = {p: sorted(r["seed"] for r in b if r["policy"] == p) for p in policies}
    assert len({tuple(v) for v in seeds.values()}) == 1  # every policy on the same seeds
    for r in b:
        assert float(r["sim_time"]) > 0 and int(r["collisions"]) >= 0


def test_forgetting_in_the_worker_process_matches_an_in_process_run(quick: Path) -> None:
    rows = reproduce.forgetting_experiment(reproduce.Settings.make(quick=True), 0, progress=False)
    worker = _rows(quick / "forgetting.csv")
    assert [float(r["acc_after"]) for r in worker] == pytest.approx([r["acc_after"] for r in rows])
    assert [int(r["neurons_episodic_after"]) for r in worker] == [r["neurons_episodic_after"] for r in rows]


def test_every_figure_is_a_nonblank_png(quick: Path) -> None:
    import matplotlib.image as mpimg

    figs = json.loads((quick / "results.json").read_text())["figures"]
    assert {"fig3b_soarin", "fig3b_gamma-gwr", "fig4_neurons", "fig5_tqe", "fig6_localization",
            "forgetting_accuracy", "behaviour"} <= set(figs)
    for name in figs.values():
        img = mpimg.imread(quick / name)
        assert img.ndim == 3 and min(img.shape[:2]) > 100, name
        assert img[..., :3].std() > 0.05, name


def test_saved_maps_reload(quick: Path) -> None:
    from dmarm_gym.memory import DMARM

    rows = _rows(quick / "mapping.csv")
    for variant in reproduce.VARIANTS:
        mem = DMARM.load(quick / f"map_{variant}_seed0.npz")
        assert mem.variant == variant
        last = [r for r in rows if r["variant"] == variant][-1]
        assert mem.n_neurons["episodic"] == int(last["episodic_after_replay"])


def _map_row(variant: str, t: int, n: int, tqe: float, acc: float = 0.9, loc: float = 0.8) -> dict:
    return {"seed": 0, "variant": variant, "traverse": t, "neurons_episodic": n, "tqe": tqe,
            "place_accuracy": acc, "loc_0.5": loc}


def test_claims_follow_the_numbers() -> None:
    rows = [_map_row("soarin", t, 100 + 5 * min(t, 5), 10.0) for t in range(10)]
    rows += [_map_row("gamma-gwr", t, 100 + 40 * t, 10.0) for t in range(10)]
    c = reproduce.claims(rows, [])
    assert c["fewer_neurons"]["holds"] and c["tqe_no_worse"]["holds"] and c["levels_off"]["holds"]
    assert c["accuracy_high"]["holds"] and c["localization_high"]["holds"]
    falling = [dict(r, **{"loc_0.5": 0.9 - 0.05 * r["traverse"]}) for r in rows]
    c = reproduce.claims(falling, [])
    assert c["accuracy_high"]["holds"] and not c["localization_high"]["holds"]
    worse = [dict(r, tqe=10.2) if r["variant"] == "soarin" else r for r in rows]
    assert not reproduce.claims(worse, [])["tqe_no_worse"]["holds"]   # 2% worse is worse
    growing = [dict(r, neurons_episodic=100 + 50 * r["traverse"]) if r["variant"] == "soarin" else r for r in rows]
    c = reproduce.claims(growing, [])
    assert not c["levels_off"]["holds"] and not c["fewer_neurons"]["holds"]
    forget = [{"condition": c, "acc_before": 0.9, "acc_after": a}
              for c, a in zip(reproduce.FORGETTING_CONDITIONS, (0.8, 0.4, 0.3), strict=True)]
    c = reproduce.claims(rows, forget)
    assert c["replay_keeps_a"]["holds"] and c["replay_beats_no_replay"]["holds"]
    forget[1]["acc_after"] = 0.75
    assert not reproduce.claims(rows, forget)["replay_beats_no_replay"]["holds"]


@pytest.mark.parametrize(
    ("change", "match"),
    [({"traverses": 0}, "traverses"), ({"seeds": ()}, "seeds"), ({"seeds": (1, 1)}, "distinct"),
     ({"label_rate": -0.1}, "label_rate")],
)
def test_bad_settings_are_rejected(tmp_path, change: dict, match: str) -> None:
    s = reproduce.Settings.make(quick=True)
    for k, v in change.items():
        setattr(s, k, v)
    with pytest.raises(ValueError, match=match):
        reproduce.reproduce(tmp_path / "o", s, progress=False)
    assert not (tmp_path / "o").exists()


def test_unknown_experiment_and_file_output_are_rejected(tmp_path) -> None:
    s = reproduce.Settings.make(quick=True)
    with pytest.raises(ValueError, match="unknown experiments"):
        reproduce.reproduce(tmp_path / "o", s, experiments=("mapping", "dance"))
    f = tmp_path / "f"
    f.write_text("x")
    with pytest.raises(ValueError, match="folder"):
        reproduce.reproduce(f, s)
    assert f.read_text() == "x"
