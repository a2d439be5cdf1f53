"""The measures of a stance state, one registry (``docs/DESIGN.md`` §3, §4.1).

Each :class:`Measure` computes itself for one state and for a batch, and knows its dataset
columns, its judge field, the feature version a surrogate of it learns on and its unit.
Datagen labels, training targets, the judge and the reports look measures up here by name
(:func:`get_measure`); a surrogate's ``--target`` is a learnable measure (:func:`get_target`).

- :mod:`~trajopt.measures.suf`: ``affine`` (§3.1), ``true`` (ρ*, §3.2), ``vertex`` (§3.2), ``best`` (§3.5);
- :mod:`~trajopt.measures.metrics`: ``cone`` (g_F), ``torque-expenditure`` (g_A), ``manipulability``
  (g_C), ``force-polytope`` (g_D).

A new measure is one :func:`register` call in a module imported here.
"""

from trajopt.measures import metrics, suf  # noqa: F401 (registers the measures)
from trajopt.measures.measure import (
    PRIMARY,
    Measure,
    get_measure,
    get_target,
    measure_names,
    register,
    target_names,
)

__all__ = ["PRIMARY", "Measure", "get_measure", "get_target", "measure_names", "register", "target_names"]
