"""The knot functions of one plan: built once, shared by every solve of its chain (``docs/DESIGN.md`` §4.3).

``evaluation`` says how IPOPT evaluates them:

- ``compiled`` (default): C from CasADi's code generator, built by the C compiler and cached
  on disk (:mod:`trajopt.transcription.knots.cache`); without a compiler, the virtual
  machine, said in one line on stderr;
- ``virtual-machine``: CasADi's SX virtual machine, the same functions uncompiled;
- ``expanded``: the whole NLP expanded to SX and differentiated by ``nlpsol`` (no per-knot
  derivatives; the formulation before per-knot functions, kept as the reference).

``$SUF_KNOT_EVALUATION`` sets the default. ``compile`` says when a compiled function that is
not in the cache yet is built: ``background`` (default) starts the compiler in a detached
process and runs the function in the virtual machine until the library is there (the same
numbers, ``tests/trajopt/transcription/test_knot_cache.py``); ``wait`` compiles before the
solve, every missing function in parallel. ``$SUF_KNOT_COMPILE`` sets the default.
"""

from __future__ import annotations

import functools
import hashlib
import os
import sys
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path

import casadi as ca
import numpy as np

from surrogate.errors import InvalidConfig
from surrogate.manifest import sha256_json
from trajopt.transcription.knots.cache import CACHE_ENV, FunctionCache, default_cache_dir, find_compiler
from trajopt.transcription.knots.function import KnotFunction, knot_function

EVALUATIONS = ("compiled", "virtual-machine", "expanded")
EVALUATION_ENV = "SUF_KNOT_EVALUATION"
COMPILE_MODES = ("background", "wait")
COMPILE_ENV = "SUF_KNOT_COMPILE"
SOURCES = ("trajopt/model", "trajopt/transcription/constraints", "trajopt/transcription/knots",
           "trajopt/transcription/objectives", "surrogate/quaternion.py",
           "surrogate/features.py")  # fmt: skip
"""The code a knot function is built from: its hash is part of every cache key."""


def default_evaluation() -> str:
    """``$SUF_KNOT_EVALUATION`` if set, else ``compiled``."""
    return os.environ.get(EVALUATION_ENV) or "compiled"


def default_compile_mode() -> str:
    """``$SUF_KNOT_COMPILE`` if set, else ``background``."""
    return os.environ.get(COMPILE_ENV) or "background"


@functools.cache
def source_hash() -> str:
    """sha256 of the package sources listed in :data:`SOURCES`."""
    root = Path(__file__).resolve().parents[3]
    digest = hashlib.sha256()
    for entry in SOURCES:
        path = root / entry
        for file in sorted(path.rglob("*.py")) if path.is_dir() else [path]:
            digest.update(str(file.relative_to(root)).encode() + b"\0" + file.read_bytes())
    return digest.hexdigest()


def _jsonable(value):
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, (tuple, list)):
        return [_jsonable(v) for v in value]
    if isinstance(value, dict):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, (np.floating, np.integer)):
        return value.item()
    return value


@dataclass
class KnotFunctions:
    """Knot functions by key, for one robot; see the module docstring."""

    robot_identity: str
    evaluation: str = field(default_factory=default_evaluation)
    cache_dir: Path | None = None
    """Where compiled functions live (default: ``default_cache_dir()`` of the cache module)."""
    compile_mode: str = field(default_factory=default_compile_mode)
    _functions: dict[str, KnotFunction] = field(default_factory=dict, repr=False)
    _cache: FunctionCache | None = field(default=None, repr=False)
    notes: list[str] = field(default_factory=list)
    """What was said on stderr (a missing compiler)."""

    def __post_init__(self) -> None:
        if self.evaluation not in EVALUATIONS:
            raise InvalidConfig(f"knot evaluation must be one of {EVALUATIONS}, got {self.evaluation!r}")
        if self.compile_mode not in COMPILE_MODES:
            raise InvalidConfig(
                f"knot compile mode must be one of {COMPILE_MODES}, got {self.compile_mode!r}"
            )
        if self.evaluation == "compiled":
            compiler = find_compiler()
            if compiler is None:
                self._say("no C compiler found (set $CC): the knot functions run in CasADi's virtual machine")
                self.evaluation = "virtual-machine"
            else:
                folder = Path(self.cache_dir) if self.cache_dir is not None else default_cache_dir()
                self._cache = FunctionCache(folder, compiler)

    @classmethod
    def for_robot(cls, robot, evaluation: str | None = None, cache_dir: Path | None = None,
                  compile_mode: str | None = None) -> KnotFunctions:  # fmt: skip
        """The store of ``robot`` (its spec and URDF identify it in every key)."""
        return cls(robot.identity, evaluation or default_evaluation(), cache_dir,
                   compile_mode or default_compile_mode())  # fmt: skip

    def _say(self, line: str) -> None:
        self.notes.append(line)
        print(f"suf: {line}", file=sys.stderr)

    @property
    def cache(self) -> FunctionCache | None:
        """The on-disk cache (None unless ``compiled``)."""
        return self._cache

    def key(self, name: str, parts: dict) -> str:
        """The cache key of knot function ``name`` built with ``parts``."""
        flags = list(self._cache.flags) if self._cache is not None else []
        payload = {"name": name, "parts": _jsonable(parts), "robot": self.robot_identity,
                   "casadi": ca.__version__, "flags": flags, "source": source_hash()}  # fmt: skip
        return f"{name}-{sha256_json(payload)[:24]}"

    def get(self, name: str, parts: dict, build: Callable[[], ca.Function],
            constants: int = 0) -> KnotFunction:  # fmt: skip
        """Knot function ``name`` of ``parts``: from this plan, from the disk cache, or ``build()`` (SX).

        ``constants``: how many of the built function's last inputs are per-knot constants.
        """
        key = self.key(name, {**parts, "constants": constants})
        if key not in self._functions:
            loaded = self._cache.load(key) if self._cache is not None else None
            self._functions[key] = loaded or knot_function(name, key, build(), constants)
        return self._functions[key]

    def current(self, function: KnotFunction) -> KnotFunction:
        """The best version of ``function`` this store has (compiled once :meth:`compile` built it)."""
        return self._functions.get(function.key, function)

    def compile(self) -> list[str]:
        """Bring the compiled functions up to date (see the module docstring); the names compiled now."""
        if self._cache is None:
            return []
        todo = [f for f in self._functions.values() if not f.compiled]
        for f in todo:
            loaded = self._cache.load(f.key)
            if loaded is not None:
                self._functions[f.key] = loaded
        todo = [f for f in todo if not self._functions[f.key].compiled]
        if not todo:
            return []
        try:
            self._cache.folder.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise InvalidConfig(f"cannot write the knot-function cache {self._cache.folder} ({exc}); pass "
                                f"--cache DIR or set ${CACHE_ENV}") from None  # fmt: skip
        if self.compile_mode == "background":
            started = self._cache.start_builds(todo)
            if started:
                self._say(f"compiling {', '.join(started)} in the background into {self._cache.folder}; "
                          "until then they run in CasADi's virtual machine")  # fmt: skip
            return []
        with ThreadPoolExecutor(max_workers=max(os.cpu_count() or 1, 1)) as pool:
            list(pool.map(self._cache.build, todo))
        for f in todo:
            loaded = self._cache.load(f.key)
            if loaded is None:
                raise RuntimeError(f"compiled knot function {f.key} is missing from {self._cache.folder}")
            self._functions[f.key] = loaded
        return [f.name for f in todo]
