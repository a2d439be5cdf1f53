"""The objective registry: every module of this package that defines ``OBJECTIVE`` is one.

A new objective is one new module with an :class:`~trajopt.transcription.objectives.base.Objective`
subclass and ``OBJECTIVE = ...``; the CLI choices, the warm-start chains, datagen and the
comparison read this registry.
"""

from __future__ import annotations

import importlib
import pkgutil
from collections.abc import Mapping
from functools import cache
from types import MappingProxyType

from surrogate.errors import InvalidTask
from trajopt.transcription.objectives.base import Objective


@cache
def registry() -> Mapping[str, Objective]:
    """Objectives by name, ordered by the length of their chain, then name."""
    found = []
    for info in pkgutil.iter_modules(__path__):
        module = importlib.import_module(f"{__name__}.{info.name}")
        if isinstance(getattr(module, "OBJECTIVE", None), Objective):
            found.append(module.OBJECTIVE)
    found.sort(key=lambda o: (len(o.chain), o.name))
    return MappingProxyType({o.name: o for o in found})


def objective_names() -> tuple[str, ...]:
    """Every registered objective name (the CLI's choices)."""
    return tuple(registry())


def get_objective(name: str) -> Objective:
    """The registered objective ``name``; :class:`~surrogate.errors.InvalidTask` lists the choices."""
    if name not in registry():
        raise InvalidTask(f"unknown objective {name!r}; choose one of {', '.join(registry())}")
    return registry()[name]
