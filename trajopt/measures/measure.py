"""What a measure of a state is, and the registry every caller looks measures up in.

A :class:`Measure` is a value: how to compute it for one state and for a batch of states
of one robot, the scalar a result reports, and what the rest of the package needs to know
about it (dataset columns, the judge's field, the features a surrogate of it learns on, its
unit). Registering is :func:`register`; :func:`get_measure` finds one by name.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from surrogate.errors import InvalidConfig

PRIMARY = "affine"
"""The package's SUF: what a checkpoint learns and a comparison plans with unless told otherwise."""


@dataclass(frozen=True)
class Measure:
    """One measure of a stance state: how to compute it, and how the package stores and reports it."""

    name: str
    """Registry key, the ``--target`` of a surrogate where :attr:`feature_version` is set."""
    summary: str
    unit: str
    one: Callable
    """``one(robot, state, **options)`` → the result of one state."""
    many: Callable
    """``many(robot, states, **options)`` → the results of each state, in order."""
    value_of: Callable
    """``value_of(result)`` → the reported scalar (NaN where the result is not a computed value)."""
    report_name: str = ""
    """How a report names the per-plan mean of the exact value (``exact ρ_best mean``)."""
    columns: tuple[str, ...] = ()
    """Dataset columns of its label (``docs/DATASET.md``); empty: not a dataset label."""
    value_column: str | None = None
    """The dataset column a surrogate of it learns."""
    status_column: str | None = None
    kept: tuple[str, ...] = ()
    """Statuses in :attr:`status_column` whose value is a computed one (the rows training keeps)."""
    judge_field: str | None = None
    """The :class:`~trajopt.transcription.judge.Judgement` field holding its result per knot."""
    feature_version: str | None = None
    """Features a surrogate of it learns on (:data:`surrogate.features.TARGET_FEATURE_VERSIONS`)."""
    datagen_label: str | None = None
    """The ``suf datagen --label`` that ``suf learn`` labels its datasets with."""
    options: tuple[str, ...] = ()
    """Keyword options of :attr:`one` and :attr:`many` (``tol``, ``cone``, ``directions``)."""
    options_of_training: Callable[[dict], dict] = lambda training: {}
    """The options of a checkpoint's target from its ``training`` record (its force cone)."""
    fixed_base_only: bool = False
    needs_cone: bool = False
    """Defined for a force cone ``C`` (``cone=`` option; a checkpoint stores it as ``training["cone"]``)."""
    gradient_labels: bool = False
    """Datasets may carry its directional derivatives (Sobolev training, DESIGN §7)."""
    concave_in_forces: bool = False
    """Concave in the torques and forces, so a concave network may learn it (DESIGN §7.2)."""
    of_configuration: bool = False
    """A function of the configuration, contacts, normals and μ alone (it chooses τ and λ itself)."""
    of_rho_star: bool = False
    """ρ* itself or a certified bound of it (DESIGN §3.2)."""
    exact_reference: bool = True
    """The ``suf-exact`` plan is the reference optimum a learned plan of it is scored against."""

    @property
    def primary(self) -> bool:
        """True for :data:`PRIMARY`, the package's SUF."""
        return self.name == PRIMARY

    @property
    def learnable(self) -> bool:
        """A surrogate can learn it (it has a feature version and a dataset column)."""
        return self.feature_version is not None and self.value_column is not None

    @property
    def suffix(self) -> str:
        """``""`` for the primary measure, else ``-NAME``: how checkpoint and row names tell it apart."""
        return "" if self.primary else f"-{self.name}"

    def compute(self, robot, state, **options):
        """The result of one state (options: :attr:`options`)."""
        self._check_options(robot, options)
        return self.one(robot, state, **options)

    def compute_many(self, robot, states: Sequence, **options) -> list:
        """The results of each state, in order: :meth:`compute` of each, to its solver's tolerance."""
        self._check_options(robot, options)
        return list(self.many(robot, tuple(states), **options))

    def value(self, result) -> float:
        """The reported scalar of one result [:attr:`unit`]."""
        return float(self.value_of(result))

    def values(self, results) -> np.ndarray:
        """The reported scalars of results, as a float array."""
        return np.array([self.value(r) for r in results], float)

    def _check_options(self, robot, options: dict) -> None:
        unknown = sorted(set(options) - set(self.options))
        if unknown:
            raise InvalidConfig(f"measure {self.name!r} takes options {list(self.options)}, got {unknown}")
        if self.needs_cone and options.get("cone") is None:
            raise InvalidConfig(f"measure {self.name!r} needs a force cone (cone=ForceCone(...))")
        if self.fixed_base_only and robot.spec.floating_base:
            raise InvalidConfig(f"measure {self.name!r} is defined for fixed-base robots; {robot.name} has a "
                                "floating base")  # fmt: skip


_REGISTRY: dict[str, Measure] = {}


def register(measure: Measure) -> Measure:
    """Add ``measure`` to the registry; a second measure of the same name is refused."""
    if measure.name in _REGISTRY:
        raise InvalidConfig(f"a measure named {measure.name!r} is registered already")
    _REGISTRY[measure.name] = measure
    return measure


def measure_names() -> tuple[str, ...]:
    """Every registered measure's name, in registration order."""
    return tuple(_REGISTRY)


def target_names() -> tuple[str, ...]:
    """The measures a surrogate can learn (``--target``), in registration order."""
    return tuple(n for n, m in _REGISTRY.items() if m.learnable)


def get_measure(name: str) -> Measure:
    """The registered measure ``name``; :class:`InvalidConfig` listing the known ones otherwise."""
    if name not in _REGISTRY:
        raise InvalidConfig(f"unknown measure {name!r}; known: {', '.join(_REGISTRY)}")
    return _REGISTRY[name]


def get_target(name: str) -> Measure:
    """The learnable measure ``name`` (a surrogate's target); :class:`InvalidConfig` listing the targets."""
    if name not in _REGISTRY or not _REGISTRY[name].learnable:
        raise InvalidConfig(f"target must be one of {', '.join(target_names())}, got {name!r}")
    return _REGISTRY[name]
