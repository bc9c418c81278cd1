"""docs/results_rl.md's figures and tables from a dmarm eval folder and its training runs."""

from __future__ import annotations

import json
from dataclasses import asdict

import numpy as np
import pytest

from dmarm_gym.experiments import rl_figures
from dmarm_gym.training.evaluate import Episode, summarise
from dmarm_gym.training.plots import plot_learning_curves


def _episode(policy: str, seed: int, time_s: float, people: int, ret: float) -> Episode:
    return Episode(policy=policy, seed=seed, success=True, time_s=time_s, collisions_person=people,
                   collisions_furniture=0, collisions_wall=0, fault_person=people, fault_furniture=0,
                   fault_wall=0, path_length_m=70.0, mode_steps=[2, 1, 1], decisions=4, ret=ret)


def _write_eval(folder, episodes) -> None:
    folder.mkdir()
    names = list(dict.fromkeys(e.policy for e in episodes))
    rows = [summarise([e for e in episodes if e.policy == n]) for n in names]
    (folder / "eval.json").write_text(json.dumps({"config": {}, "rows": rows,
                                                  "episodes": [asdict(e) for e in episodes]}))


def _write_monitor(run, lengths, returns) -> None:
    (run / "monitor").mkdir(parents=True)
    lines = ["#{}", "r,l,t,is_success"]
    lines += [f"{r},{n},{i + 1.0},True" for i, (n, r) in enumerate(zip(lengths, returns, strict=True))]
    (run / "monitor" / "vector.monitor.csv").write_text("\n".join(lines) + "\n")


def test_learning_curve_stops_at_the_evaluated_checkpoint(tmp_path, monkeypatch) -> None:
    _write_monitor(tmp_path / "r", [100] * 6, [1, 2, 3, 4, 5, 6])      # episodes end at 100..600
    drawn: list[np.ndarray] = []
    import matplotlib.axes

    real = matplotlib.axes.Axes.plot
    monkeypatch.setattr(matplotlib.axes.Axes, "plot",
                        lambda self, x, *a, **k: (drawn.append(np.asarray(x)), real(self, x, *a, **k))[1])
    plot_learning_curves({"r": tmp_path / "r"}, tmp_path / "a.png", window=2, max_steps={"r": 400})
    plot_learning_curves({"r": tmp_path / "r"}, tmp_path / "b.png", window=2)
    assert drawn[0].tolist() == [200, 300, 400] and drawn[1].tolist() == [200, 300, 400, 500, 600]
    with pytest.raises(ValueError, match="no finished episode"):
        plot_learning_curves({"r": tmp_path / "r"}, tmp_path / "c.png", max_steps={"r": 50})


def test_tables_and_figures_from_an_eval_folder(tmp_path, capsys) -> None:
    eps = [_episode("fuzzy", s, 220.0 + s, 1, 30.0) for s in range(3)]
    eps += [_episode("ppo-map", s, 210.0 + 2 * s, 2, 29.0 + s) for s in range(3)]
    eps += [_episode("ppo-nomap", s, 205.0, 2 + s, 28.0) for s in range(3)]
    _write_eval(tmp_path / "eval", eps)
    _write_monitor(tmp_path / "run", [100] * 4, [10, 20, 30, 40])
    code = rl_figures.main(["--eval", str(tmp_path / "eval"), "--run", f"ppo=" f"{tmp_path / 'run'}@300",
                            "--pair", "ppo-map:ppo-nomap", "--out", str(tmp_path / "fig"), "--window", "2"])
    out = capsys.readouterr().out
    assert code == 0
    assert (tmp_path / "fig" / "rl_eval.png").read_bytes()[:4] == b"\x89PNG"
    assert (tmp_path / "fig" / "rl_learning_curves.png").is_file()
    lines = {ln.split(" | ")[0].lstrip("| "): ln for ln in out.splitlines() if ln.startswith("| ")}
    assert "| 221.0 (0.8) |" in lines["fuzzy"]                          # mean and std of 220..222
    # time: ppo-map - fuzzy = (210 + 2s) - (220 + s) = -10 + s over s = 0, 1, 2 -> mean -9.00
    assert "| -9.00 [" in lines["ppo-map - fuzzy"]
    # people: ppo-map - ppo-nomap = 2 - (2 + s) -> mean -1.00; return: (29 + s) - 28 -> +2.00
    pair = lines["ppo-map - ppo-nomap"]
    assert "| -1.00 [" in pair and pair.rstrip(" |").endswith("]") and "+2.00 [" in pair


@pytest.mark.parametrize("argv, needle", [
    (["--run", "no-equals-sign"], "LABEL=DIR"),
    (["--run", "a=dir@x"], "STEPS must be a positive integer"),
    (["--pair", "nocolon"], "POLICY:REFERENCE"),
    ([], "no eval.json"),
])
def test_bad_arguments_exit_2_in_one_line(tmp_path, capsys, argv, needle) -> None:
    with pytest.raises(SystemExit) as exc:
        rl_figures.main(["--eval", str(tmp_path / "missing"), "--out", str(tmp_path / "fig"), *argv])
    err = capsys.readouterr().err
    assert exc.value.code == 2 and needle in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "fig").exists()


def test_reference_label_sits_inside_the_axes_even_above_every_curve(tmp_path, monkeypatch) -> None:
    """The fuzzy rule's line above all curves: its label was drawn above the axes' top edge."""
    import matplotlib.figure

    _write_monitor(tmp_path / "r", [100] * 40, np.linspace(18.0, 29.8, 40).round(2).tolist())
    saved: list = []
    real = matplotlib.figure.Figure.savefig
    monkeypatch.setattr(matplotlib.figure.Figure, "savefig",
                        lambda self, *a, **k: (saved.append(self), real(self, *a, **k))[1])
    plot_learning_curves({"r": tmp_path / "r"}, tmp_path / "a.png", window=2, reference={"fuzzy": 30.2})
    fig = saved[0]
    ax = fig.axes[0]
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    renderer = FigureCanvasAgg(fig).get_renderer()
    fig.draw(renderer)
    box = ax.get_window_extent(renderer)
    label = next(t for t in ax.texts if t.get_text() == "fuzzy")
    ext = label.get_window_extent(renderer)
    assert box.y0 <= ext.y0 and ext.y1 <= box.y1 and box.x0 <= ext.x0 and ext.x1 <= box.x1
    legend = ax.get_legend().get_window_extent(renderer)
    assert not legend.overlaps(ext)
