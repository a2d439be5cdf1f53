"""``suf learn --backend ray``: a tiny run on a local Ray cluster builds the same datasets, round plans
and rounds as the process backend, on one connection shut down at the end; bad options are one error line."""

import json
import sys
import types

import pytest

import datagen.backends as backends
import datagen.run as datagen_run
from datagen.storage import read_dataset
from surrogate.errors import InvalidConfig
from training.cli.main import main
from training.learning.config import LearnConfig
from training.learning.learn import LearnRun, learn

TINY = LearnConfig(robot="panda", tasks=("arm-line",), stances=60, plans=3, round_plans=2, max_rounds=1,
                   hidden=(8,), members=2, epochs=30, finetune_epochs=10, knots=(6,))  # fmt: skip
DATASETS = ("stances", "plans", "round-1")
LEARN = ["learn", "--robot", "panda", "--tasks", "arm-line", "--stances", "60", "--plans", "3", "--quiet"]


def _rows(work, name):
    """A dataset's rows, in instance and knot order, without the columns that time a solve."""
    df = read_dataset(work / "data" / name)[0].to_pandas()
    df = df[[c for c in df.columns if not c.endswith("time")]]
    keys = [c for c in ("instance_id", "objective", "knot", "stance_id") if c in df.columns]
    return df.sort_values(keys, kind="stable").reset_index(drop=True)


def _steps(work):
    """``learn.json``'s steps without their durations."""
    steps = json.loads((work / "learn.json").read_text())["steps"]
    return {k: {f: v for f, v in s.items() if f != "seconds"} if isinstance(s, dict) else s
            for k, s in steps.items()}  # fmt: skip


@pytest.mark.slow
def test_learn_on_a_local_ray_cluster_matches_the_process_backend(tmp_path, monkeypatch):
    ray = pytest.importorskip("ray")
    connects, streamed = [], []
    real_connect, real_stream = backends.ray_connect, datagen_run.ray_stream

    def connect(workers, address):
        connects.append((workers, address))
        return real_connect(workers, address)

    def stream(ray_, work, jobs):
        streamed.append({j.config.source for j in jobs} | {j.config.checkpoint is not None for j in jobs})
        return real_stream(ray_, work, jobs)

    monkeypatch.setattr(backends, "ray_connect", connect)
    monkeypatch.setattr(datagen_run, "ray_stream", stream)
    on_ray = learn(LearnRun(TINY, tmp_path / "ray", workers=2, progress=False, backend="ray"))
    assert connects == [(2, None)] and not ray.is_initialized()  # joined once, shut down at the end
    assert streamed == [{"stances", False}, {"plans", False}, {"plans", True}]  # the round plans too
    local = learn(LearnRun(TINY, tmp_path / "process", workers=1, progress=False))
    assert len(connects) == 1 and len(streamed) == 3  # the process backend never touches Ray
    assert on_ray == local and on_ray[0]["compared"] >= 1
    assert _steps(tmp_path / "ray") == _steps(tmp_path / "process")
    for name in DATASETS:
        a, b = _rows(tmp_path / "ray", name), _rows(tmp_path / "process", name)
        assert len(a) > 0 and a.equals(b), name


def test_learn_ray_is_shut_down_when_a_round_fails(tmp_path, monkeypatch):
    """A stand-in cluster: an error inside the run still shuts the connection down, once."""
    calls = []
    fake = types.SimpleNamespace(shutdown=lambda: calls.append("shutdown"))
    monkeypatch.setattr(backends, "ray_connect", lambda workers, address: calls.append("connect") or fake)

    def fail(*args, **kwargs):
        assert kwargs["ray"] is fake and args[3] == "ray"  # the run's one cluster, given to each dataset
        raise KeyboardInterrupt

    monkeypatch.setattr("training.learning.learn.generate", fail)
    with pytest.raises(KeyboardInterrupt):
        learn(LearnRun(TINY, tmp_path, progress=False, backend="ray", address="auto"))
    assert calls == ["connect", "shutdown"]


def test_the_cli_joins_ray_once_before_the_run_and_shuts_it_down_after(tmp_path, monkeypatch, capsys):
    calls = []
    fake = types.SimpleNamespace(shutdown=lambda: calls.append("shutdown"))
    monkeypatch.setattr(backends, "ray_connect", lambda workers, address: calls.append(address) or fake)

    def fail(*args, **kwargs):
        calls.append((kwargs["ray"] is fake, args[3], (tmp_path / "w" / "learn.json").exists()))
        raise InvalidConfig("stop here")

    monkeypatch.setattr("training.learning.learn.generate", fail)
    argv = [*LEARN, "--backend", "ray", "--address", "auto", "--work", str(tmp_path / "w")]
    assert main([*argv, "--out", str(tmp_path / "o")]) == 2 and "stop here" in capsys.readouterr().err
    assert calls == ["auto", (True, "ray", True), "shutdown"]


@pytest.mark.parametrize(
    ("extra", "ray_module", "match"),
    [
        (["--address", "1.2.3.4:1"], None, "needs --backend ray"),
        (["--backend", "process", "--address", "auto"], None, "needs --backend ray"),
        (["--backend", "ray"], "missing", "needs Ray: pip install"),
        (["--backend", "ray", "--address", "1.2.3.4:1"], "unreachable", "at --address 1.2.3.4:1"),
    ],
)
def test_learn_backend_options_are_checked_before_any_work(extra, ray_module, match, tmp_path, monkeypatch,
                                                           capsys):  # fmt: skip
    if ray_module == "missing":
        monkeypatch.setitem(sys.modules, "ray", None)  # import ray: ImportError
    elif ray_module == "unreachable":

        def init(**kwargs):
            raise ConnectionError(f"Failed to connect to Ray cluster at {kwargs['address']}\nmore detail")

        monkeypatch.setitem(sys.modules, "ray", types.SimpleNamespace(init=init, shutdown=lambda: None))
    work, out = tmp_path / "w", tmp_path / "o"
    assert main([*LEARN, *extra, "--work", str(work), "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("error:") and len(err.splitlines()) == 1 and match in err, err
    assert not work.exists() and not out.exists()


def test_learn_run_refuses_an_unknown_backend_or_a_stray_address(tmp_path):
    with pytest.raises(Exception, match="backend must be one of process, ray"):
        LearnRun(TINY, tmp_path / "a", backend="dask")
    with pytest.raises(Exception, match="needs --backend ray"):
        LearnRun(TINY, tmp_path / "b", address="auto")
    assert not (tmp_path / "a").exists() and not (tmp_path / "b").exists()
