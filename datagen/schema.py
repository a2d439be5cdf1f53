"""The row schema of a SUF dataset (documented in ``docs/DATASET.md``).

One row is one labelled state: the state itself (DESIGN §1–2), its affine SUF (DESIGN §3.1)
with the solver's status and residuals, the certified bounds of its true SUF ρ* (DESIGN
§3.2), the kinds of constraints binding in each, and where it came from.
"""

from __future__ import annotations

import pyarrow as pa

from trajopt.measures import get_measure

SCHEMA_VERSION = "suf-dataset/5"
"""5 added the best-force SUF labels ``rho_best``, ``best_status``, ``best_time``;
4 added the cone-volume labels ``cone_volume``, ``cone_root``, ``cone_status``; 3 the gradient
labels ``grad_dirs``, ``grad_rho``; 2 the ρ* columns."""

_F64 = pa.float64()
_LIST = pa.list_(_F64)

SCHEMA = pa.schema(
    [
        ("robot", pa.string()),
        ("source", pa.string()),
        ("instance_id", pa.string()),
        ("task", pa.string()),
        ("objective", pa.string()),
        ("seed", pa.int64()),
        ("shard", pa.int32()),
        ("knot", pa.int32()),
        ("q", _LIST),
        ("v", _LIST),
        ("tau", _LIST),
        ("lam", _LIST),
        ("contact_mask", pa.list_(pa.bool_())),
        ("normals", _LIST),
        ("mu", _F64),
        ("slope_deg", _F64),
        ("rho", _F64),
        ("status", pa.string()),
        ("iterations", pa.int32()),
        ("primal_residual", _F64),
        ("dual_residual", _F64),
        ("solve_time", _F64),
        ("suf_attempts", pa.int32()),
        ("plan_status", pa.string()),
        ("rho_pred", _F64),
        ("affine_binding", pa.string()),
        ("rho_true_lower", _F64),
        ("rho_true_upper", _F64),
        ("true_status", pa.string()),
        ("true_lps", pa.int32()),
        ("true_time", _F64),
        ("true_binding", pa.string()),
        ("grad_dirs", _LIST),
        ("grad_rho", _LIST),
        ("cone_volume", _F64),
        ("cone_root", _F64),
        ("cone_status", pa.string()),
        ("rho_best", _F64),
        ("best_status", pa.string()),
        ("best_time", _F64),
    ]
)

COLUMNS = tuple(SCHEMA.names)
LABELLED = get_measure("affine").kept
"""SUF statuses whose ``rho`` is a converged value; training uses only these rows."""
TRUE_LABELLED = get_measure("true").kept
"""ρ* statuses whose bounds are certified within the tolerance."""
CONE_LABELLED = get_measure("cone").kept
"""Cone-volume statuses whose volume is a computed value."""
BEST_LABELLED = get_measure("best").kept
"""Best-force SUF statuses whose ``rho_best`` is a solved value."""


def table_from_rows(rows: list[dict]) -> pa.Table:
    """A table with exactly :data:`SCHEMA`; a missing or extra key raises ``KeyError``/``ValueError``."""
    for row in rows:
        if set(row) != set(COLUMNS):
            missing, extra = set(COLUMNS) - set(row), set(row) - set(COLUMNS)
            raise ValueError(
                f"row keys differ from the schema: missing {sorted(missing)}, extra {sorted(extra)}"
            )
    return pa.Table.from_pydict({c: [r[c] for r in rows] for c in COLUMNS}, schema=SCHEMA)
