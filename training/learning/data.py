"""Training data: dataset folders → feature matrix, targets, and a split by task instance.

Rows whose SUF did not converge are dropped (and counted); the split assigns whole
instances (a stance, or every knot of every solution of one task instance) to one of
train / validation / test, so knots of one trajectory never straddle the split.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from datagen.labels import labels_with
from datagen.storage import CorruptDataset, manifest_sha256, read_dataset
from surrogate.checkpoint import spec_differences
from surrogate.errors import InvalidConfig
from surrogate.features import FeatureSpec, features_numpy
from trajopt.measures import Measure, get_target


@dataclass(frozen=True)
class TrainingData:
    """Features and targets of the labelled rows of one or more datasets of one robot."""

    X: np.ndarray
    y: np.ndarray
    groups: np.ndarray
    """Task-instance id of every row."""
    sources: np.ndarray
    objectives: np.ndarray
    spec: FeatureSpec
    robot: str
    urdf_sha256: str
    robot_spec: dict
    dataset_sha256: str
    """SHA-256 over the manifests' SHA-256 (in the order given)."""
    dropped: dict
    """Rows left out, by the status of the target's label."""
    target: str = "affine"
    grad_v: np.ndarray | None = None
    """(rows, P, features) ``J_φ u``: each gradient label's direction carried into feature space."""
    grad_y: np.ndarray | None = None
    """(rows, P) ``dρ/du`` labels (NaN where a row has fewer or none; affine target only)."""
    cone: dict | None = None
    """Target ``cone``: the force cone of the labels (``ForceCone.as_dict``), one for all datasets."""


def check_dataset_folders(folders: list[str | Path], what: str = "--data") -> None:
    """:class:`CorruptDataset` unless every one of ``folders`` is an existing folder (before any work)."""
    if not folders:
        raise InvalidConfig(f"{what}: give at least one dataset folder")
    seen: dict[Path, Path] = {}
    for f in map(Path, folders):
        if not f.exists():
            raise CorruptDataset(f"{what} {f} does not exist; give a dataset folder written by suf datagen")
        if not f.is_dir():
            raise CorruptDataset(f"{what} {f} is a file, not a dataset folder written by suf datagen")
        if f.resolve() in seen:
            raise InvalidConfig(f"{what}: {seen[f.resolve()]} and {f} are the same folder; give each dataset "
                                "once")  # fmt: skip
        seen[f.resolve()] = f


def check_distinct_datasets(folders: list[str | Path], manifests, what: str = "--data") -> None:
    """:class:`InvalidConfig` if two of ``folders`` hold the same dataset (same configuration or shard)."""
    configs: dict[str, Path] = {}
    shards: dict[str, Path] = {}
    for f, m in zip(map(Path, folders), manifests):
        config = json.dumps(m.get("config"), sort_keys=True)
        hashes = {s.get("sha256") for s in m.get("shards", [])} - {None}
        twin = configs.get(config) or next((shards[h] for h in hashes if h in shards), None)
        if twin is not None:
            raise InvalidConfig(f"{what}: {twin} and {f} hold the same dataset (same configuration or rows); "
                                "give each dataset once")  # fmt: skip
        configs[config] = f
        shards.update(dict.fromkeys(hashes, f))


def load_training_data(folders: list[str | Path], target: str = "affine") -> TrainingData:
    """Read, check and featurise dataset folders; all must be of the same robot and URDF.

    ``target`` is a learnable measure (:func:`trajopt.measures.get_target`): its value column is
    learned on its feature version, from the rows whose status is one it keeps. ``affine``
    learns ``rho`` (DESIGN §3.1); ``true`` learns ``rho_true_lower`` (DESIGN §3.2), from datasets
    labelled ``--label true`` or ``both``; ``best`` learns ``rho_best`` (DESIGN §3.5) on the
    configuration features, from ``--label best``.
    """
    measure = get_target(target)
    check_dataset_folders(folders)
    tables, manifests = zip(*(read_dataset(Path(f)) for f in folders))
    check_distinct_datasets(folders, manifests)
    first = manifests[0]
    _check_one_robot(folders, manifests)
    spec = FeatureSpec(n_joints=_n_joints(tables[0]), n_contacts=len(first["robot_spec"]["contact_frames"]),
                       floating_base=bool(first["robot_spec"]["floating_base"]),
                       version=measure.feature_version)  # fmt: skip
    rows = _labelled_rows(tables, spec, measure)
    if not rows["y"]:
        labels = " or ".join(labels_with(target))
        raise CorruptDataset(f"no rows labelled for target {target!r} in {', '.join(map(str, folders))} "
                             f"(label them with suf datagen --label {labels})")  # fmt: skip
    cones = {json.dumps(m["config"]["cone"], sort_keys=True) for m in manifests if m["config"].get("cone")}
    if measure.needs_cone and len(cones) > 1:
        raise CorruptDataset(f"the datasets are labelled with different force cones: {sorted(cones)}")
    X = np.array(rows["X"])
    bad = ~np.isfinite(X).all(axis=1)
    if bad.any():
        raise CorruptDataset(f"{int(bad.sum())} labelled rows of {', '.join(map(str, folders))} have "
                             "non-finite features (NaN or inf in q, tau, lam, normals or mu)")  # fmt: skip
    digest = hashlib.sha256("".join(manifest_sha256(Path(f)) for f in folders).encode()).hexdigest()
    grad_v, grad_y = _gradient_labels(spec, rows["grads"], len(rows["y"]), X.shape[1])
    return TrainingData(
        X=X, y=np.array(rows["y"]), groups=np.array(rows["groups"]), sources=np.array(rows["sources"]),
        objectives=np.array(rows["objectives"]), spec=spec, robot=first["robot"],
        urdf_sha256=first["urdf_sha256"], robot_spec=first["robot_spec"], dataset_sha256=digest,
        dropped=rows["dropped"], target=target, grad_v=grad_v, grad_y=grad_y,
        cone=json.loads(cones.pop()) if measure.needs_cone else None,
    )  # fmt: skip


def _check_one_robot(folders: list[str | Path], manifests) -> None:
    """:class:`CorruptDataset` unless every dataset is of the first one's robot, URDF and spec."""
    first = manifests[0]
    for f, m in zip(folders, manifests):
        same_spec = not spec_differences(m["robot_spec"], first["robot_spec"])
        if (m["robot"], m["urdf_sha256"]) != (first["robot"], first["urdf_sha256"]) or not same_spec:
            raise CorruptDataset(
                f"{f} is for {m['robot']} (URDF {m['urdf_sha256'][:12]}…), "
                f"{folders[0]} for {first['robot']} (URDF {first['urdf_sha256'][:12]}…): "
                "train one robot at a time"
            )


def _labelled_rows(tables, spec: FeatureSpec, measure: Measure) -> dict:
    """Features, labels and provenance of the rows whose ``measure`` label is kept; the rest counted."""
    out = {"X": [], "y": [], "groups": [], "sources": [], "objectives": [], "grads": [], "dropped": {}}
    label, status_column = measure.value_column, measure.status_column
    for table in tables:
        cols = table.to_pydict()
        for i, status in enumerate(cols[status_column]):
            if status not in measure.kept or not np.isfinite(cols[label][i]):
                out["dropped"][status] = out["dropped"].get(status, 0) + 1
                continue
            state = tuple(cols[c][i] for c in ("q", "tau", "lam", "contact_mask", "normals", "mu"))
            out["X"].append(features_numpy(spec, *state))
            if measure.gradient_labels and cols["grad_rho"][i]:
                out["grads"].append((len(out["y"]), state, cols["grad_dirs"][i], cols["grad_rho"][i]))
            out["y"].append(cols[label][i])
            out["groups"].append(cols["instance_id"][i])
            out["sources"].append(cols["source"][i])
            out["objectives"].append(cols["objective"][i] or "-")
    return out


FEATURE_STEP = 1e-6
"""Central-difference step of the features along a gradient label's direction."""


def _gradient_labels(spec: FeatureSpec, grads: list, n_rows: int, n_features: int):
    """``(J_φ u, dρ/du)`` arrays of the rows with gradient labels; None when no row has one."""
    if not grads:
        return None, None
    P = max(len(g[3]) for g in grads)
    V = np.zeros((n_rows, P, n_features))
    Y = np.full((n_rows, P), np.nan)
    nj = spec.n_joints
    for row, (q, tau, lam, mask, normals, mu), dirs, values in grads:
        q, tau, lam = np.asarray(q, float), np.asarray(tau, float), np.asarray(lam, float)
        dirs = np.asarray(dirs, float).reshape(len(values), -1)
        for p, u in enumerate(dirs):
            step = np.zeros(q.size)
            step[q.size - nj :] = FEATURE_STEP * u[:nj]
            dt, dl = FEATURE_STEP * u[nj : 2 * nj], FEATURE_STEP * u[2 * nj :]
            up = features_numpy(spec, q + step, tau + dt, lam + dl, mask, normals, mu)
            down = features_numpy(spec, q - step, tau - dt, lam - dl, mask, normals, mu)
            V[row, p] = (up - down) / (2 * FEATURE_STEP)
            Y[row, p] = values[p]
    return V, Y


def _n_joints(table) -> int:
    return len(table.column("tau")[0].as_py()) if table.num_rows else 0


@dataclass(frozen=True)
class Split:
    """Row indices of each part."""

    train: np.ndarray
    val: np.ndarray
    test: np.ndarray


def split_by_instance(groups: np.ndarray, seed: int, fractions=(0.8, 0.1, 0.1)) -> Split:
    """Assign whole instances to train / val / test with a seeded shuffle."""
    unique = np.unique(groups)
    order = np.random.default_rng(seed).permutation(unique.size)
    n_train = int(round(fractions[0] * unique.size))
    n_val = int(round(fractions[1] * unique.size))
    part = np.empty(unique.size, int)
    part[order[:n_train]] = 0
    part[order[n_train : n_train + n_val]] = 1
    part[order[n_train + n_val :]] = 2
    of_row = part[np.searchsorted(unique, groups)]
    return Split(*(np.flatnonzero(of_row == p) for p in range(3)))
