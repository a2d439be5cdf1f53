"""The package's shape: data flows one way through the layers of DESIGN §8, no import circle, no private
name crosses a module, modules and functions stay small, and the light commands import neither torch
nor gymnasium."""

import ast
import subprocess
import sys
from pathlib import Path

import pytest

PACKAGES = ("surrogate", "trajopt", "datagen", "training", "bench")
LAYERS = (
    ("surrogate",),
    ("trajopt",),
    ("datagen",),
    ("training.learning", "training.rl_environment"),
    ("training.rl_agents",),
    ("bench",),
    ("training.cli", "training"),
)
"""DESIGN §8, lowest first: a module imports only from its own layer or the ones below."""
MODULE_LINES_MAX = 300
FUNCTION_LINES_MAX = 60
ROOT = Path(__file__).resolve().parents[1]


def _module(path: Path) -> str:
    parts = path.relative_to(ROOT).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _imports(path: Path, top_level_only: bool):
    tree = ast.parse(path.read_text())
    nodes = tree.body if top_level_only else ast.walk(tree)
    for node in nodes:
        if isinstance(node, ast.Import):
            for a in node.names:
                yield a.name, ()
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            yield node.module, tuple(a.name for a in node.names)


def _files(package: str) -> list[Path]:
    return sorted((ROOT / package).rglob("*.py"))


@pytest.mark.parametrize(
    "package, forbidden",
    [("surrogate", {"trajopt", "datagen", "training", "bench"}),
     ("trajopt", {"datagen", "training", "bench"}),
     ("datagen", {"training", "bench"})],
)  # fmt: skip
def test_data_flows_one_way(package, forbidden):
    for path in _files(package):
        imported = {m.split(".")[0] for m, _ in _imports(path, top_level_only=False)}
        assert not imported & forbidden, f"{path} imports {imported & forbidden}"


def _layer(module: str) -> int:
    for i, prefixes in enumerate(LAYERS):
        if any(module == p or module.startswith(p + ".") for p in prefixes):
            return i
    raise AssertionError(f"{module} is in no layer of DESIGN §8")


def test_every_import_points_down_the_layers():
    for package in PACKAGES:
        for path in _files(package):
            own = _layer(_module(path))
            for module, _ in _imports(path, top_level_only=False):
                if module.split(".")[0] in PACKAGES:
                    up = _layer(module)
                    assert up <= own, f"{path} (layer {own}) imports {module} (layer {up})"


def test_modules_and_functions_stay_small():
    too_long = []
    for package in PACKAGES:
        for path in _files(package):
            text = path.read_text()
            if text.count("\n") > MODULE_LINES_MAX:
                too_long.append(f"{path.relative_to(ROOT)}: {text.count(chr(10))} lines")
            for node in ast.walk(ast.parse(text)):
                if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                    n = node.end_lineno - node.lineno + 1
                    if n > FUNCTION_LINES_MAX:
                        too_long.append(f"{path.relative_to(ROOT)}:{node.lineno} {node.name}: {n} lines")
    assert not too_long, "over the size limits:\n" + "\n".join(too_long)


def test_no_private_name_is_imported_across_modules():
    for package in PACKAGES:
        for path in _files(package):
            for module, names in _imports(path, top_level_only=False):
                private = [n for n in names if n.startswith("_") and n != "__version__"]
                if module.split(".")[0] in PACKAGES:
                    assert not private, f"{path} imports {private} from {module}"


def test_no_import_circle():
    graph = {}
    for package in PACKAGES:
        for path in _files(package):
            deps = set()
            for module, names in _imports(path, top_level_only=True):
                if module.split(".")[0] in PACKAGES:
                    deps.add(module)
                    deps |= {f"{module}.{n}" for n in names}
            graph[_module(path)] = deps
    known = set(graph)
    edges = {m: {d for d in deps if d in known and d != m} for m, deps in graph.items()}
    for m in list(edges):  # a package's __init__ re-exporting its own modules is not a circle
        edges[m] = {d for d in edges[m] if not m.startswith(d + ".")}
    state: dict[str, int] = {}

    def visit(m, stack):
        state[m] = 1
        for d in edges[m]:
            if state.get(d) == 1:
                raise AssertionError("import circle: " + " -> ".join([*stack, m, d]))
            if d not in state:
                visit(d, [*stack, m])
        state[m] = 2

    for m in edges:
        if m not in state:
            visit(m, [])


@pytest.mark.parametrize(
    "argv",
    [["--help"], ["robots"], ["suf"], ["plan", "--task", "arm-line", "--objective", "torque", "--knots", "4",
                                        "--no-html", "--out", "{tmp}"]],
)  # fmt: skip
def test_light_commands_import_no_torch_and_no_gymnasium(argv, tmp_path):
    argv = [a.replace("{tmp}", str(tmp_path)) for a in argv]
    code = (
        "import sys\nfrom training.cli.main import main\n"
        f"try:\n    main({argv!r})\nexcept SystemExit:\n    pass\n"
        "heavy = sorted(m for m in ('torch', 'gymnasium', 'stable_baselines3') if m in sys.modules)\n"
        "print('HEAVY', heavy)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT, check=True)
    assert "HEAVY []" in out.stdout, out.stdout[-500:] + out.stderr[-2000:]
