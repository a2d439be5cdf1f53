"""Compiled knot functions: the same numbers as the virtual machine, a cache two processes can fill."""

import subprocess
import sys
import time

import numpy as np
import pytest

from trajopt.transcription.chain import plan
from trajopt.transcription.knots.cache import FunctionCache, find_compiler
from trajopt.transcription.knots.store import KnotFunctions
from trajopt.transcription.tasks import get_task

needs_compiler = pytest.mark.skipif(find_compiler() is None, reason="no C compiler on this machine")


@needs_compiler
@pytest.mark.slow
def test_compiled_plan_equals_the_virtual_machine(panda, tmp_path):
    """The whole chain, compiled and in the VM, to the same iterates: equal to 1e-9 at every solve."""
    results = {}
    for evaluation in ("virtual-machine", "compiled"):
        functions = KnotFunctions.for_robot(panda, evaluation, tmp_path / "cache", compile_mode="wait")
        results[evaluation] = plan(panda, get_task("arm-line"), "suf-exact", mesh=5, functions=functions)
    vm, compiled = results["virtual-machine"], results["compiled"]
    assert compiled.steps[0].timings["compiled"], "the first solve compiled its functions"
    for a, b in zip(vm.steps, compiled.steps, strict=True):
        assert a.iterations == b.iterations
        np.testing.assert_allclose(b.x, a.x, rtol=0, atol=1e-9 * (1 + np.abs(a.x).max()))
    libraries = [p for p in (tmp_path / "cache").iterdir() if p.suffix == ".so"]
    names = sorted(p.name.split("-")[0] for p in libraries)
    assert names == ["ee_height", "ee_orientation", "ee_position", "inverse_defect", "suf"]  # no contacts


@needs_compiler
def test_two_processes_fill_one_entry_once(panda, tmp_path):
    """Two processes compile the same function into one cache: one library, loadable, right values."""
    script = (
        "import sys; from trajopt.model.robots import load_robot; "
        "from trajopt.transcription.knots.store import KnotFunctions; "
        "from trajopt.transcription.constraints.contacts import frame_offsets; "
        "from trajopt.model.symbolic import SymbolicRobot; import numpy as np; "
        "r = load_robot('panda'); s = KnotFunctions.for_robot(r, 'compiled', sys.argv[1], 'wait'); "
        "f = s.get('ee', {'t': 1}, lambda: frame_offsets(SymbolicRobot(r), (r.spec.ee_frame,)), "
        "constants=1); "
        "s.compile(); print(s.current(f).compiled)"
    )
    cache = tmp_path / "cache"
    procs = [
        subprocess.Popen([sys.executable, "-c", script, str(cache)], stdout=subprocess.PIPE, text=True)
        for _ in range(2)
    ]
    outputs = [p.communicate(timeout=300)[0].strip() for p in procs]
    assert [p.returncode for p in procs] == [0, 0] and outputs == ["True", "True"]
    assert len([p for p in cache.iterdir() if p.suffix == ".so"]) == 1
    assert not list(cache.glob(".build-*"))


@needs_compiler
def test_background_compile_loads_once_built(panda, tmp_path):
    from trajopt.model.symbolic import SymbolicRobot
    from trajopt.transcription.constraints.contacts import frame_offsets

    store = KnotFunctions.for_robot(panda, "compiled", tmp_path, compile_mode="background")
    f = store.get(
        "ee", {"t": 2}, lambda: frame_offsets(SymbolicRobot(panda), (panda.spec.ee_frame,)), constants=1
    )
    assert store.compile() == [] and not store.current(f).compiled
    assert any("in the background" in n for n in store.notes)
    deadline = time.time() + 120
    while not store.current(f).compiled and time.time() < deadline:
        time.sleep(0.5)
        store.compile()
    compiled = store.current(f)
    assert compiled.compiled
    z = np.linspace(-1, 1, panda.model.nq)
    np.testing.assert_array_equal(np.array(compiled.value(z, np.ones(3))), np.array(f.value(z, np.ones(3))))
    assert FunctionCache(tmp_path, find_compiler()).clear() == 1
    assert not list(tmp_path.glob("*.so"))


def test_without_a_compiler_the_virtual_machine_is_said(panda, tmp_path, monkeypatch, capsys):
    monkeypatch.setenv("PATH", str(tmp_path))
    monkeypatch.delenv("CC", raising=False)
    store = KnotFunctions.for_robot(panda, "compiled", tmp_path)
    assert store.evaluation == "virtual-machine" and store.cache is None
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "no C compiler found" in err[0]


def test_a_named_compiler_must_exist(panda, monkeypatch):
    from surrogate.errors import InvalidConfig

    monkeypatch.setenv("CC", "no-such-compiler-xyz")
    with pytest.raises(InvalidConfig, match="not an executable"):
        KnotFunctions.for_robot(panda, "compiled")
    with pytest.raises(InvalidConfig, match="knot evaluation must be one of"):
        KnotFunctions.for_robot(panda, "jit")


@needs_compiler
def test_an_unwritable_cache_is_one_clear_error(panda, tmp_path):
    from surrogate.errors import InvalidConfig
    from trajopt.model.symbolic import SymbolicRobot
    from trajopt.transcription.constraints.contacts import frame_offsets

    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    store = KnotFunctions.for_robot(panda, "compiled", blocker / "cache")
    store.get(
        "ee", {"t": 3}, lambda: frame_offsets(SymbolicRobot(panda), (panda.spec.ee_frame,)), constants=1
    )
    with pytest.raises(InvalidConfig, match="cannot write the knot-function cache"):
        store.compile()
