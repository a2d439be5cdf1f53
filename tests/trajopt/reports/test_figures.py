"""The shared figure helpers: formats, the run's format, benchmark figures redrawn from their JSON."""

import json

import numpy as np
import pytest

from bench.files import outputs_of
from bench.redraw import main as redraw_main
from trajopt.reports.figures import figure_format_of_run, figure_path, knot_axis, pyplot, save_figure
from trajopt.reports.plan_files import band_label


def test_the_run_format_names_every_figure_and_its_overwrite_check(tmp_path):
    assert figure_path(tmp_path / "a.png").suffix == ".png"
    with figure_format_of_run("svg"):
        assert figure_path(tmp_path / "a.png").name == "a.svg"
        names = [p.name for p in outputs_of(tmp_path / "t.md", (".json", ".png"))]
        assert names == ["t.md", "t.json", "t.svg"]
        plt = pyplot()
        fig, ax = plt.subplots()
        save_figure(fig, tmp_path / "f.png")
        plt.close(fig)
    assert (tmp_path / "f.svg").exists() and not (tmp_path / "f.png").exists()
    with pytest.raises(ValueError, match="png, pdf, svg"):
        with figure_format_of_run("jpg"):
            pass


def test_knot_axis_labels_the_knot_counts_plainly():
    plt = pyplot()
    fig, ax = plt.subplots()
    ax.plot([11, 21, 41, 81], [1, 2, 3, 4])
    knot_axis(ax, [11, 21, 41, 81])
    fig.canvas.draw()
    assert [t.get_text() for t in ax.get_xticklabels()] == ["11", "21", "41", "81"]
    assert not any(t.get_text() for t in ax.get_xminorticklabels())
    plt.close(fig)


def test_band_label_states_the_band_width():
    assert "lower = upper" in band_label(np.array([[50.0, 50.0 + 1e-12]]))
    assert "widest 0.04 N" in band_label(np.array([[50.0, 50.04], [40.0, 40.01]]))
    assert "not computed" in band_label(np.full((3, 2), np.nan))


def test_bench_figures_redraw_from_their_json(tmp_path, capsys):
    row = {"knots": 11, "objective": "torque", "dynamics": "inverse", "status": "Solve_Succeeded",
           "wall_time": 1.0, "iterations": 40, "time_per_iteration": 0.02, "setup_time": 2.0,
           "suf_mean": 47.0, "task": "pick-place", "mode": "chain", "chain_time": 1.2}  # fmt: skip
    rows = [row, {**row, "knots": 21, "chain_time": 2.5}]
    payload = {"tasks": ["pick-place"], "knots": [11, 21], "rows": rows}
    (tmp_path / "trajopt.json").write_text(json.dumps(payload))
    assert redraw_main([str(tmp_path / "trajopt.json"), "--format", "pdf"]) == 0
    assert (tmp_path / "trajopt.pdf").read_bytes().startswith(b"%PDF")
    with pytest.raises(ValueError, match="redrawable"):
        redraw_main([str(tmp_path / "gap.json")])


def test_bench_gap_writes_its_figure_in_the_format_asked(tmp_path, capsys):
    from datagen.run import DatagenConfig, generate
    from training.cli.main import main

    data = tmp_path / "both"
    generate(DatagenConfig("anymal_kinova", "stances", 4, shard_size=4, label="both"), data, progress=False)
    out = tmp_path / "gap.md"
    assert main(["bench", "gap", "--data", str(data), "--format", "svg", "--out", str(out)]) == 0
    assert "<svg" in out.with_suffix(".svg").read_text() and not out.with_suffix(".png").exists()
    assert "(gap.svg)" in out.read_text() and "gap.svg" in capsys.readouterr().out
    out.unlink()
    out.with_suffix(".json").unlink()
    assert main(["bench", "gap", "--data", str(data), "--format", "svg", "--out", str(out)]) == 2  # svg there
    assert main(["bench", "gap", "--data", str(data), "--format", "pdf", "--out", str(out)]) == 0
