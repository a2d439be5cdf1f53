import json
import os

import numpy as np
import pytest
from accuracy import TWO_SUF_RTOL

from training.cli.main import main


@pytest.fixture(scope="module")
def arm_line_plan(tmp_path_factory):
    out = tmp_path_factory.mktemp("plan")
    assert main(["plan", "--task", "arm-line", "--knots", "6", "--no-html", "--out", str(out)]) == 0
    return out


@pytest.fixture(scope="module")
def anymal_plan(tmp_path_factory):
    out = tmp_path_factory.mktemp("anymal-plan")
    assert main(["plan", "--task", "pick-place", "--knots", "6", "--no-html", "--out", str(out)]) == 0
    return out


def test_plan_stores_the_true_suf_band(arm_line_plan):
    npz = np.load(arm_line_plan / "trajectory.npz")
    lower, upper = npz["suf_true"].T
    assert np.all(upper - lower <= 0.05 + 1e-9)
    assert np.allclose(lower, npz["suf"], atol=0.05)  # fixed base: ρ* = ρ_affine (DESIGN §3.1–3.2)
    summary = json.loads((arm_line_plan / "summary.json").read_text())
    assert str(npz["robot"]) == "panda" and summary["true_suf"]["failed_knots"] == 0


def test_analyze_writes_every_view_and_its_numbers_are_consistent(anymal_plan, tmp_path, capsys):
    out = tmp_path / "an"
    assert main(["analyze", str(anymal_plan), "--knot", "2", "--out", str(out)]) == 0
    for name in ("suf_true.png", "limb_lock.png", "frames.png", "polytope.png", "polytope.html"):
        assert (out / name).stat().st_size > 1000, name
    a = json.loads((out / "analysis.json").read_text())
    affine, lower = np.array(a["affine"]), np.array(a["true_lower"])
    assert np.all(affine <= lower + 1e-6)
    assert np.allclose(a["frame_suf"]["j2s6s200_end_effector"], affine)
    drops = np.array([d for d in a["limb_drop"].values()], dtype=float)
    assert np.all((drops[np.isfinite(drops)] > 0) & (drops[np.isfinite(drops)] < 1))
    p = a["polytope"]
    radii = np.linalg.norm(np.array(p["points"]), axis=1)
    assert p["knot"] == 2 and p["rho_affine"] == pytest.approx(affine[2])
    assert radii.min() >= p["rho_true"] - 1e-6  # every sampled boundary point lies outside the ρ* ball
    assert radii.min() <= p["rho_true"] + 0.15 * p["rho_true"]


def test_analyze_refuses_old_or_foreign_files(tmp_path, capsys):
    old = tmp_path / "trajectory.npz"
    np.savez(old, t=np.zeros(3), q=np.zeros((3, 7)))
    assert main(["analyze", str(old), "--out", str(tmp_path / "x")]) == 2
    assert "trajectory format" in capsys.readouterr().err
    (tmp_path / "junk.npz").write_bytes(b"not a zip")
    assert main(["analyze", str(tmp_path / "junk.npz"), "--out", str(tmp_path / "y")]) == 2


def test_html_views_start_no_server(monkeypatch, tmp_path, panda):
    import meshcat.visualizer

    from trajopt.reports.viewer import write_animation_html

    def refuse(*args, **kwargs):
        raise AssertionError("a meshcat server was started")

    monkeypatch.setattr(meshcat.visualizer, "start_zmq_server_as_subprocess", refuse)
    q = np.tile(panda.q_nominal, (3, 1))
    path = write_animation_html(panda, q, np.array([40.0, 41.0]), 0.1, tmp_path / "a.html")
    html = path.read_text()
    assert "<html" in html.lower() and "set_animation" not in html[:100] and len(html) > 10_000


def test_analyze_rebuilds_the_robot_the_plan_was_made_with(tmp_path, capsys):
    """A .toml panda with the registered name but weaker joints: analyze must judge with it."""
    spec = tmp_path / "panda.toml"
    spec.write_text(
        'name = "panda"\nurdf = "panda_description/urdf/panda.urdf"\nfloating_base = false\n'
        'ee_frame = "panda_hand_tcp"\nsrdf = "panda_description/srdf/panda.srdf"\nsrdf_state = "default"\n'
        'locked_joints = ["panda_finger_joint1", "panda_finger_joint2"]\n'
        "torque_limits = { panda_joint2 = 40.0, panda_joint4 = 40.0 }\n"
    )
    plan = tmp_path / "plan"
    argv = [
        "plan",
        "--task",
        "arm-line",
        "--knots",
        "5",
        "--robot",
        str(spec),
        "--no-html",
        "--out",
        str(plan),
    ]
    assert main(argv) == 0
    planned = np.load(plan / "trajectory.npz")["suf"]
    assert main(["analyze", str(plan), "--knot", "1", "--out", str(tmp_path / "a")]) == 0
    judged = np.array(json.loads((tmp_path / "a" / "analysis.json").read_text())["affine"])
    np.testing.assert_allclose(judged, planned, rtol=TWO_SUF_RTOL)  # two SUF solves of each knot
    assert main(["analyze", str(plan), "--robot", "panda", "--knot", "1", "--out", str(tmp_path / "b")]) == 0
    assert "differs from the panda the trajectory was planned with" in capsys.readouterr().out
    registered = np.array(json.loads((tmp_path / "b" / "analysis.json").read_text())["affine"])
    assert np.all(registered >= judged - 1e-6) and np.any(registered > judged + 1.0)


def _scene_paths(html: str) -> set[str]:
    """The scene paths of meshcat's static export (its commands are base64 msgpack)."""
    import base64
    import re

    import umsgpack

    blobs = re.findall(r'base64,([A-Za-z0-9+/=]+)"', html)
    return {umsgpack.unpackb(base64.b64decode(b)).get("path", "") for b in blobs}


def test_analyze_frames_and_format(arm_line_plan, tmp_path, capsys):
    """--frames: the SUF at each frame over the motion, in the plot, the HTML and the JSON; --format pdf."""
    out = tmp_path / "frames"
    frames = "panda_link4,panda_link6,panda_hand_tcp"
    argv = ["analyze", str(arm_line_plan), "--frames", frames, "--format", "pdf", "--out", str(out)]
    assert main(argv) == 0
    names = set(os.listdir(out))
    assert {"suf_true.pdf", "frames.pdf", "polytope.pdf", "frames.html", "analysis.json"} <= names
    assert not any(n.endswith(".png") for n in names)
    assert (out / "frames.pdf").read_bytes().startswith(b"%PDF")
    a = json.loads((out / "analysis.json").read_text())
    assert list(a["frame_suf"]) == frames.split(",")
    np.testing.assert_allclose(a["frame_suf"]["panda_hand_tcp"], a["affine"], rtol=1e-6)  # the EE: usual SUF
    assert np.nanmin(a["frame_suf"]["panda_link4"]) > np.nanmax(a["affine"])  # nearer the base: stronger
    paths = _scene_paths((out / "frames.html").read_text())
    assert {f"/meshcat/suf/{f}" for f in frames.split(",")} <= paths and "/meshcat/suf" not in paths
    assert "panda_link4" in capsys.readouterr().out


def test_analyze_refuses_unknown_frames_listing_the_valid_ones(arm_line_plan, tmp_path, capsys):
    argv = ["analyze", str(arm_line_plan), "--frames", "panda_link4,nose", "--out", str(tmp_path / "x")]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert "nose" in err and "valid frames" in err and "panda_hand_tcp" in err and "panda_link4," in err
    assert not (tmp_path / "x").exists()
    assert main(["analyze", str(arm_line_plan), "--frames", "a,,b", "--out", str(tmp_path / "y")]) == 2


def test_plan_writes_its_figure_in_the_format_asked(tmp_path):
    out = tmp_path / "plan"
    argv = ["plan", "--task", "arm-line", "--knots", "5", "--no-html", "--format", "svg", "--out", str(out)]
    assert main(argv) == 0
    assert sorted(os.listdir(out)) == ["suf.svg", "summary.json", "trajectory.npz"]
    assert "<svg" in (out / "suf.svg").read_text()
    assert main([*argv, "--overwrite", "--format", "png"]) == 0  # a plan folder with suf.svg is replaceable
    assert sorted(os.listdir(out)) == ["suf.png", "summary.json", "trajectory.npz"]
