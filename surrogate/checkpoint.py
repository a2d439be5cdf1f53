"""Self-describing surrogate checkpoints: the model rebuilds from the folder alone.

A checkpoint folder holds ``model.pt`` (weights, architecture, feature spec,
normalisation, robot name, spec and URDF hash, dataset manifest hash, metrics) and a
generated ``card.md``. :func:`load_checkpoint` checks what the caller expects and raises
:class:`CheckpointMismatch` naming every difference.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
from dataclasses import dataclass
from pathlib import Path

from surrogate.errors import CheckpointError, CheckpointMismatch
from surrogate.features import FeatureSpec
from surrogate.network.arrays import MLPArrays, MLPConfig

FORMAT = "robust-suf-surrogate/1"


@dataclass(frozen=True)
class CheckpointMeta:
    """Everything but the weights."""

    robot: str
    urdf_sha256: str
    robot_spec: dict
    features: FeatureSpec
    config: MLPConfig
    dataset_sha256: str
    metrics: dict
    """Flat ``name: value`` pairs, or ``part: {name: value}`` (e.g. test, test by source)."""
    training: dict = dataclasses.field(default_factory=dict)
    """How it was trained: datasets, split, optimiser, epochs, the command."""
    format: str = FORMAT
    target: str = "affine"
    """What the model predicts: ``affine`` (ρ, DESIGN §3.1) or ``true`` (ρ* lower bound, DESIGN §3.2)."""


def save_checkpoint(folder: str | Path, model, meta: CheckpointMeta) -> Path:
    """Write ``model.pt`` and ``card.md`` of a :class:`~surrogate.network.torch_module.SufMLP`."""
    import torch

    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    if meta.config != model.config:
        raise CheckpointError("meta.config differs from the model's own config")
    payload = {
        "format": FORMAT,
        "state_dict": model.state_dict(),
        "meta": {**dataclasses.asdict(meta), "features": dataclasses.asdict(meta.features),
                 "config": dataclasses.asdict(meta.config)},
    }  # fmt: skip
    tmp = folder / "model.pt.tmp"
    torch.save(payload, tmp)
    tmp.replace(folder / "model.pt")
    write_manifest(folder)
    (folder / "card.md").write_text(model_card(meta, sha256_file(folder / "model.pt")))
    return folder


MANIFEST = "manifest.json"
MANIFEST_FORMAT = "robust-suf-checkpoint-manifest/1"
HASHED = ("model.pt",)
"""Files of a checkpoint folder whose SHA-256 the manifest holds and loading verifies."""


def write_manifest(folder: str | Path) -> Path:
    """Write ``manifest.json``: the SHA-256 and size of every file in :data:`HASHED`."""
    folder = Path(folder)
    files = {name: {"sha256": sha256_file(folder / name), "bytes": (folder / name).stat().st_size}
             for name in HASHED}  # fmt: skip
    path = folder / MANIFEST
    tmp = path.with_name(MANIFEST + ".tmp")
    tmp.write_text(json.dumps({"format": MANIFEST_FORMAT, "files": files}, indent=2) + "\n")
    tmp.replace(path)
    return path


def verify_manifest(folder: Path) -> None:
    """Raise :class:`CheckpointError` unless every hashed file matches ``manifest.json``."""
    path = folder / MANIFEST
    try:
        manifest = json.loads(path.read_text())
        files = manifest["files"]
    except FileNotFoundError as exc:
        raise CheckpointError(
            f"{folder} has no {MANIFEST} with content hashes: it cannot be verified"
        ) from exc
    except (ValueError, KeyError, TypeError) as exc:
        raise CheckpointError(f"{path} is not a checkpoint manifest: {exc}") from exc
    for name in HASHED:
        entry = files.get(name) if isinstance(files, dict) else None
        if not isinstance(entry, dict) or "sha256" not in entry:
            raise CheckpointError(f"{path} lists no SHA-256 for {name}")
        if sha256_file(folder / name) != entry["sha256"]:
            raise CheckpointError(
                f"{folder / name} differs from {MANIFEST} (SHA-256 mismatch): the checkpoint is corrupt"
            )


def sha256_file(path: Path) -> str:
    """Hex SHA-256 of a file."""
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def _metric_rows(metrics: dict, prefix: str = "") -> list[str]:
    rows = []
    for k, v in metrics.items():
        if isinstance(v, dict):
            rows += _metric_rows(v, f"{prefix}{k} · ")
        else:
            rows.append(f"| {prefix}{k} | {v:.4g} |" if isinstance(v, float) else f"| {prefix}{k} | {v} |")
    return rows


TARGETS = {
    "affine": "the affine SUF ρ (DESIGN §3.1)",
    "true": "the true SUF ρ*, its certified lower bound (DESIGN §3.2)",
}


def model_card(meta: CheckpointMeta, weights_sha256: str) -> str:
    """Markdown card of a checkpoint."""
    metrics = "\n".join(_metric_rows(meta.metrics))
    training = "".join(f"- {k}: `{v}`\n" for k, v in meta.training.items()) or "- not recorded\n"
    return (
        f"# SUF surrogate for `{meta.robot}`\n\n"
        f"- target: `{meta.target}`, {TARGETS.get(meta.target, 'unknown')}\n"
        f"- format: {meta.format}; weights sha256 `{weights_sha256}`\n"
        f"- robot URDF sha256 `{meta.urdf_sha256}`\n"
        f"- dataset manifest sha256 `{meta.dataset_sha256}`\n"
        f"- features: `{meta.features.version}`, {meta.features.dim} inputs\n"
        f"- MLP: hidden {list(meta.config.hidden)}, activation {meta.config.activation}\n\n"
        f"## Training\n\n{training}\n"
        f"## Metrics (exact `{meta.target}` label vs prediction, newtons)\n\n"
        f"| metric | value |\n|---|---|\n{metrics}\n"
    )


def load_checkpoint(
    folder: str | Path,
    robot: str | None = None,
    urdf_sha256: str | None = None,
    features: FeatureSpec | None = None,
    target: str | None = None,
    robot_spec: dict | None = None,
) -> tuple:
    """Rebuild the PyTorch model and its meta; :class:`CheckpointMismatch` if made for something else."""
    import torch

    from surrogate.network.torch_module import SufMLP

    path = Path(folder) / "model.pt" if Path(folder).is_dir() else Path(folder)
    if not path.is_file():
        raise CheckpointError(f"no checkpoint at {path} (expected a folder with model.pt)")
    verify_manifest(path.parent)
    try:
        payload = torch.load(path, map_location="cpu", weights_only=True)
        raw = payload["meta"]
        meta = CheckpointMeta(
            **{**raw, "features": FeatureSpec(**raw["features"]),
               "config": MLPConfig(**{**raw["config"], "hidden": tuple(raw["config"]["hidden"])})}
        )  # fmt: skip
    except Exception as exc:  # a corrupt or foreign file: say so, with the cause
        raise CheckpointError(f"cannot read checkpoint {path}: {exc}") from exc
    if payload.get("format") != FORMAT:
        raise CheckpointError(f"{path} has format {payload.get('format')!r}, expected {FORMAT!r}")
    differences = []
    if robot is not None and robot != meta.robot:
        differences.append(f"robot is {meta.robot!r}, expected {robot!r}")
    if urdf_sha256 is not None and urdf_sha256 != meta.urdf_sha256:
        differences.append(f"URDF sha256 is {meta.urdf_sha256[:12]}…, expected {urdf_sha256[:12]}…")
    if features is not None and features != meta.features:
        differences.append(f"features are {meta.features}, expected {features}")
    if robot_spec is not None and robot_spec != meta.robot_spec:
        keys = sorted(
            k for k in set(robot_spec) | set(meta.robot_spec) if robot_spec.get(k) != meta.robot_spec.get(k)
        )
        differences.append(
            "robot spec differs in "
            + ", ".join(f"{k} ({meta.robot_spec.get(k)!r}, expected {robot_spec.get(k)!r})" for k in keys)
        )
    if target is not None and target != meta.target:
        differences.append(f"target is {meta.target!r}, expected {target!r}")
    if differences:
        raise CheckpointMismatch(path, differences)
    model = SufMLP(meta.config).double()
    model.load_state_dict(payload["state_dict"])
    return model.eval(), meta


def load_checkpoint_arrays(
    folder: str | Path,
    robot: str | None = None,
    urdf_sha256: str | None = None,
    features: FeatureSpec | None = None,
    target: str | None = None,
    robot_spec: dict | None = None,
) -> tuple[MLPArrays, CheckpointMeta]:
    """The network's arrays and meta (checked as :func:`load_checkpoint`); torch is needed only to read."""
    from surrogate.network.torch_module import mlp_arrays

    model, meta = load_checkpoint(folder, robot, urdf_sha256, features, target, robot_spec)
    return mlp_arrays(model), meta
