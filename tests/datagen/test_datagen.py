import json
import os
import signal
import subprocess
import sys
import time

import pandas as pd
import pyarrow.dataset as pads
import pyarrow.parquet as pq
import pytest
from accuracy import TWO_SUF_RTOL

from datagen.run import DatagenConfig, generate
from datagen.schema import COLUMNS
from datagen.storage import CorruptDataset, read_dataset, shard_path
from surrogate.errors import InvalidConfig
from training.cli.main import main


def tiny(robot="panda", samples=6, shard=3, **kw):
    return DatagenConfig(
        robot=robot, source=kw.pop("source", "stances"), samples=samples, shard_size=shard, **kw
    )


def test_stances_dataset_reads_with_pandas_pyarrow_and_hf(tmp_path, anymal):
    manifest = generate(tiny("anymal_kinova"), tmp_path, workers=1, progress=False)
    assert manifest["complete"] and manifest["robot"] == "anymal_kinova"
    assert manifest["urdf_sha256"] == anymal.urdf_sha256
    assert manifest["counts"]["rows"] == 6 == sum(manifest["counts"]["suf_status"].values())
    assert manifest["config"]["samples"] == 6 and manifest["versions"]["pin"]
    assert [e["rows"] for e in manifest["shards"]] == [3, 3]
    df = pd.read_parquet(tmp_path / "data")
    assert list(df.columns) == list(COLUMNS) and len(df) == 6
    assert df.instance_id.is_unique and (df.source == "stances").all()
    assert df.q.map(len).eq(anymal.model.nq).all() and df.lam.map(len).eq(12).all()
    assert pads.dataset(tmp_path / "data").count_rows() == 6
    datasets = pytest.importorskip("datasets")
    hf = datasets.load_dataset("parquet", data_dir=str(tmp_path / "data"), split="train")
    assert hf.num_rows == 6 and hf.column_names == list(COLUMNS)
    table, _ = read_dataset(tmp_path)
    assert table.num_rows == 6


def _stored_state(robot, row):
    """The state of a dataset row, rebuilt here from the documented layout (not with datagen's reader)."""
    from trajopt.model.state import make_state

    frames = robot.spec.contact_frames
    contacts = tuple(f for f, m in zip(frames, row.contact_mask) if m)
    rows = [3 * frames.index(c) + r for c in contacts for r in range(3)]
    normals = row.normals.reshape(-1, 3)[[frames.index(c) for c in contacts]]
    return make_state(robot, row.q, row.tau, row.lam[rows], contacts, row.mu, normals)


def test_rows_are_exact_sufs_of_the_stored_states(tmp_path, anymal):
    from reference import cvxpy_suf

    generate(tiny("anymal_kinova", samples=4, shard=4), tmp_path, progress=False)
    df = pd.read_parquet(tmp_path / "data")
    assert df.status.isin(["solved", "almost_solved"]).all()
    compared = 0
    for row in df.itertuples():  # the label against the literal cvxpy program of tests/reference.py
        try:
            reference = cvxpy_suf(anymal, _stored_state(anymal, row))
        except AssertionError:  # cvxpy reports optimal_inaccurate on some states
            continue
        assert row.rho == pytest.approx(reference, rel=TWO_SUF_RTOL)  # two conic solves
        compared += 1
    assert compared >= 3


def test_killed_and_resumed_run_loses_and_duplicates_nothing(tmp_path):
    out = tmp_path / "ds"
    argv = [sys.executable, "-m", "training.cli.main", "datagen", "--robot", "anymal_kinova",
            "--samples", "40",
            "--shard-size", "5", "--workers", "1", "--quiet", "--out", str(out)]  # fmt: skip
    proc = subprocess.Popen(
        argv, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True
    )
    deadline = time.time() + 120
    while not shard_path(out, 0).exists() and time.time() < deadline:
        time.sleep(0.05)
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()
    finished = sorted(p.name for p in (out / "data").glob("shard-*.parquet"))
    assert 1 <= len(finished) < 8, "the run must be killed mid-way for this test to mean anything"
    assert not json.loads((out / "manifest.json").read_text())["complete"]
    with pytest.raises(CorruptDataset, match="incomplete"):
        read_dataset(out)
    before = {n: (out / "data" / n).read_bytes() for n in finished}
    assert subprocess.run(argv, capture_output=True).returncode == 0
    for name, data in before.items():  # finished shards were kept, not rebuilt
        assert (out / "data" / name).read_bytes() == data
    table, manifest = read_dataset(out)
    ids = table.column("instance_id").to_pylist()
    assert len(ids) == 40 == len(set(ids)) and manifest["complete"]
    reference = tmp_path / "ref"
    generate(DatagenConfig("anymal_kinova", "stances", 40, shard_size=5), reference, progress=False)
    ref_ids = read_dataset(reference)[0].column("instance_id").to_pylist()
    assert sorted(ids) == sorted(ref_ids)
    assert not list((out / "data").glob(".*"))


def test_corrupt_shard_is_reported_on_read_resume_and_train(tmp_path, tmp_path_factory, capsys):
    generate(tiny(), tmp_path, progress=False)
    path = shard_path(tmp_path, 1)
    raw = bytearray(path.read_bytes())
    raw[len(raw) // 2] ^= 0xFF
    path.write_bytes(bytes(raw))
    with pytest.raises(CorruptDataset, match="shard-00001"):
        read_dataset(tmp_path)
    out = tmp_path_factory.mktemp("ck") / "ck"  # not inside the dataset: that is refused first
    assert main(["train", "--data", str(tmp_path), "--out", str(out), "--quiet"]) == 2
    assert "shard-00001" in capsys.readouterr().err
    with pytest.raises(CorruptDataset, match="shard-00001.*(SHA-256 mismatch|not a readable)"):
        generate(tiny(), tmp_path, progress=False)
    path.write_bytes(bytes(raw[: len(raw) // 2]))  # truncated: not even a Parquet file
    with pytest.raises(CorruptDataset, match="not a readable Parquet"):
        generate(tiny(), tmp_path, progress=False)


def test_resume_with_another_config_is_refused(tmp_path):
    generate(tiny(), tmp_path, progress=False)
    with pytest.raises(CorruptDataset, match="another configuration"):
        generate(tiny(seed=5), tmp_path, progress=False)


def test_plans_source_labels_every_knot_and_keeps_failures(tmp_path):
    from datagen.instances import InstanceSamplerConfig

    inst = InstanceSamplerConfig(knots=(6,))
    cfg = DatagenConfig("panda", "plans", 1, shard_size=1, instances=inst)
    generate(cfg, tmp_path / "ok", progress=False)
    df = pd.read_parquet(tmp_path / "ok" / "data")
    assert sorted(df.objective.unique()) == ["suf-exact", "torque"]
    assert len(df) == 2 * 5 and (df.plan_status == "Solve_Succeeded").all()
    assert df.groupby("objective").knot.apply(sorted).map(list).eq([list(range(5))] * 2).all()
    assert df[df.objective == "suf-exact"].rho.mean() >= df[df.objective == "torque"].rho.mean() - 1e-6
    failing = DatagenConfig("panda", "plans", 1, shard_size=1, max_iter=1, instances=inst)
    manifest = generate(failing, tmp_path / "fail", progress=False)
    df = pd.read_parquet(tmp_path / "fail" / "data")
    assert len(df) == 5 and (df.plan_status == "Maximum_Iterations_Exceeded").all()
    assert manifest["counts"]["plan_status"] == {"feasible: Maximum_Iterations_Exceeded": 1}


def test_a_last_shorter_shard_plans_instances_of_its_own(tmp_path):
    from datagen.instances import InstanceSamplerConfig

    inst = InstanceSamplerConfig(knots=(6,))
    cfg = DatagenConfig("panda", "plans", 3, shard_size=2, max_iter=1, instances=inst)
    generate(cfg, tmp_path, progress=False)
    df = pd.read_parquet(tmp_path / "data")
    assert sorted(df.instance_id.unique()) == ["plans/0/0", "plans/0/1", "plans/0/2"]
    assert (df.groupby("instance_id").size() == 5).all()  # each instance planned once (a failed feasible)


def test_an_unknown_backend_or_an_address_without_ray_is_refused_before_anything_is_written(tmp_path):
    with pytest.raises(InvalidConfig, match="needs --backend ray"):
        generate(tiny(), tmp_path / "a", address="auto", progress=False)
    with pytest.raises(InvalidConfig, match="backend must be one of process, ray"):
        generate(tiny(), tmp_path / "b", backend="dask", progress=False)
    assert not (tmp_path / "a").exists() and not (tmp_path / "b").exists()


@pytest.mark.slow
def test_ray_backend_in_local_mode(tmp_path):
    pytest.importorskip("ray")
    manifest = generate(tiny(samples=4, shard=2), tmp_path / "ray", workers=1, backend="ray", progress=False)
    generate(tiny(samples=4, shard=2), tmp_path / "pool", workers=2, progress=False)
    ray_rows = pq.read_table(tmp_path / "ray" / "data").sort_by("instance_id").column("rho")
    pool_rows = pq.read_table(tmp_path / "pool" / "data").sort_by("instance_id").column("rho")
    assert manifest["complete"] and ray_rows.equals(pool_rows)


def test_true_labels_bound_the_affine_suf_and_match_brute_force(tmp_path, anymal):
    from reference import sampled_rho_star

    manifest = generate(tiny("anymal_kinova", samples=4, shard=2, label="both"), tmp_path, progress=False)
    assert manifest["counts"]["true_suf_status"] == {"converged": 4}
    assert manifest["true_suf_solver"]["tol"] == 0.05
    df = pd.read_parquet(tmp_path / "data")
    assert (df.rho <= df.rho_true_lower + 1e-6).all()
    assert (df.rho_true_upper - df.rho_true_lower <= 0.05).all() and (df.true_lps > 0).all()
    assert df.affine_binding.isin(["friction", "torque", "friction+torque"]).all()
    assert df.true_binding.isin(["friction", "torque", "friction+torque"]).all()
    for row in df.itertuples():  # scipy's LPs of tests/reference.py over 200 directions
        sampled = sampled_rho_star(anymal, _stored_state(anymal, row))
        assert row.rho_true_lower <= sampled + 1e-6  # a certified lower bound is below every h_F(u)
        assert sampled <= 1.05 * row.rho_true_upper  # and 200 directions come within 5 % of ρ*


def test_label_true_alone_leaves_the_affine_columns_not_labelled(tmp_path):
    generate(tiny(samples=2, shard=2, label="true"), tmp_path, progress=False)
    df = pd.read_parquet(tmp_path / "data")
    assert (df.status == "not_labelled").all() and df.rho.isna().all()
    assert (df.true_status == "converged").all() and df.rho_true_lower.notna().all()


def test_relabelling_a_dataset_keeps_its_states_and_affine_labels(tmp_path):
    parent = tmp_path / "parent"
    generate(tiny("anymal_kinova", samples=4, shard=2), parent, progress=False)
    child = tmp_path / "child"
    cfg = DatagenConfig(robot="anymal_kinova", source="dataset", samples=0, parent=str(parent), label="true")
    manifest = generate(cfg, child, progress=False)
    assert manifest["parent"]["manifest_sha256"] and [e["rows"] for e in manifest["shards"]] == [2, 2]
    old, new = pd.read_parquet(parent / "data"), pd.read_parquet(child / "data")
    assert old.instance_id.tolist() == new.instance_id.tolist()
    assert (old.rho == new.rho).all() and (old.status == new.status).all()
    assert (old.true_status == "not_labelled").all() and (new.true_status == "converged").all()
    assert (new.rho <= new.rho_true_lower + 1e-6).all()
    with pytest.raises(CorruptDataset, match="another robot"):
        generate(DatagenConfig(robot="panda", source="dataset", samples=0, parent=str(parent)),
                 tmp_path / "x", progress=False)  # fmt: skip


def test_a_dataset_of_the_first_format_reads_with_rho_true_not_labelled(tmp_path):
    generate(tiny(samples=3, shard=3), tmp_path, progress=False)
    path = shard_path(tmp_path, 0)
    old = pq.read_table(path)
    v1 = old.drop_columns(["affine_binding", "rho_true_lower", "rho_true_upper", "true_status", "true_lps",
                           "true_time", "true_binding"])  # fmt: skip
    pq.write_table(v1, path)
    manifest = json.loads((tmp_path / "manifest.json").read_text())
    from surrogate.manifest import sha256_file

    manifest["shards"][0]["sha256"] = sha256_file(path)
    (tmp_path / "manifest.json").write_text(json.dumps(manifest))
    table, _ = read_dataset(tmp_path)
    assert table.column("true_status").to_pylist() == ["not_labelled"] * 3
    assert table.column("rho").to_pylist() == old.column("rho").to_pylist()


def test_bench_gap_reports_quantiles_attribution_and_a_histogram(tmp_path):
    data = tmp_path / "both"
    generate(tiny("anymal_kinova", samples=6, shard=3, label="both"), data, progress=False)
    out = tmp_path / "gap.md"
    assert main(["bench", "gap", "--data", str(data), "--out", str(out)]) == 0
    report = json.loads(out.with_suffix(".json").read_text())
    (row,) = report["distribution"]
    assert row["states"] == 6 and row["q10"] <= row["q50"] <= row["q90"] and row["q10"] >= -1
    assert sum(r["share %"] for r in report["attribution"]) == pytest.approx(100, abs=0.05)
    assert out.with_suffix(".png").stat().st_size > 5000 and "friction" in out.read_text()
    affine_only = tmp_path / "affine"
    generate(tiny("anymal_kinova", samples=2, shard=2), affine_only, progress=False)
    assert main(["bench", "gap", "--data", str(affine_only), "--out", str(tmp_path / "x.md")]) == 2


def test_datagen_cli_refuses_missing_samples_or_parent(tmp_path, capsys):
    assert main(["datagen", "--out", str(tmp_path / "a")]) == 2
    assert main(["datagen", "--source", "dataset", "--out", str(tmp_path / "b")]) == 2
    assert "needs --from" in capsys.readouterr().err
