"""Self-describing surrogate checkpoints: the model rebuilds from the folder alone.

A checkpoint folder holds ``model.pt`` (weights, architecture, feature spec,
normalisation, robot name, spec and URDF hash, dataset manifest hash, metrics) and a
generated ``card.md``. :func:`load_checkpoint` checks what the caller expects and raises
:class:`CheckpointMismatch` naming every difference.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from pathlib import Path

from surrogate.card import model_card
from surrogate.errors import CheckpointError, CheckpointMismatch, InvalidConfig
from surrogate.features import FeatureSpec
from surrogate.manifest import (
    sha256_file,
    verify_checkpoint_manifest,
    write_checkpoint_manifest,
)
from surrogate.network.arrays import MLPArrays, MLPConfig

FORMAT = "robust-suf-surrogate/2"
"""An ensemble (one state dict per member) and a trust region; the only format read (format 1, a
single network, is retired: ``suf learn`` rebuilds such a checkpoint)."""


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
    """What the model predicts: ``affine`` (ρ, DESIGN §3.1), ``true`` (ρ* lower bound, DESIGN §3.2) or
    ``cone`` (∛ of the cone volume, DESIGN §4.1; its cone is ``training["cone"]``)."""
    members: int = 1
    """Networks in the ensemble (trained from different seeds)."""
    planning: dict = dataclasses.field(default_factory=dict)
    """The planner's defaults: ``kappa`` (weight of the ensemble spread), ``trust_weight`` (β)."""
    rounds: list = dataclasses.field(default_factory=list)
    """``suf learn``: one record per round (data, error on its own plans, realised exact SUF)."""

    def __post_init__(self) -> None:
        if isinstance(self.members, bool) or not isinstance(self.members, int) or self.members < 1:
            raise InvalidConfig(f"members must be an integer >= 1, got {self.members!r}")
        check_planning(self.planning, self.members)


PLANNING_KEYS = ("kappa", "trust_weight")
"""The planner's defaults a checkpoint may hold (:attr:`CheckpointMeta.planning`)."""
PLANNING_MAX = 1e6
"""Largest planning default: beyond it the network's mean no longer counts (and IPOPT overflows)."""


def check_planning(planning: dict, members: int) -> None:
    """:class:`InvalidConfig` unless every planning default is a finite number >= 0 that ``members`` can use.

    A checkpoint every plan then fails on (``kappa`` inf, or ``kappa`` > 0 with one network)
    is refused before it is trained or written, and when it is read.
    """
    if not isinstance(planning, dict):
        raise InvalidConfig(f"planning must be a mapping of {PLANNING_KEYS}, got {planning!r}")
    for key, value in planning.items():
        if key not in PLANNING_KEYS:
            raise InvalidConfig(f"unknown planning default {key!r}; known: {', '.join(PLANNING_KEYS)}")
        number = isinstance(value, (int, float)) and not isinstance(value, bool)
        if not number or not math.isfinite(value) or not 0 <= value <= PLANNING_MAX:
            raise InvalidConfig(f"planning {key} must be a finite number in 0…{PLANNING_MAX:g}, "
                                f"got {value!r}")  # fmt: skip
    if planning.get("kappa", 0) > 0 and members < 2:
        raise InvalidConfig(
            f"planning kappa {planning['kappa']:g} > 0 weighs the ensemble's spread: it needs --members >= 2"
        )


def spec_differences(a: dict, b: dict) -> list[str]:
    """Fields in which two stored robot specs differ; an absent field equals ``None`` (added later)."""
    return sorted(k for k in set(a) | set(b) if a.get(k) != b.get(k))


def save_checkpoint(folder: str | Path, models, meta: CheckpointMeta, trust=None) -> Path:
    """Write ``model.pt`` and ``card.md`` of one :class:`~surrogate.network.torch_module.SufMLP` or a list.

    ``trust``: a :class:`~surrogate.planning.TrustRegion` of the training features, or None.
    """
    import torch

    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    models = list(models) if isinstance(models, (list, tuple)) else [models]
    if any(meta.config != m.config for m in models):
        raise CheckpointError("meta.config differs from a model's own config")
    if meta.members != len(models):
        raise CheckpointError(f"meta.members is {meta.members}, but {len(models)} models were given")
    if meta.planning.get("trust_weight", 0) > 0 and trust is None:
        raise CheckpointError("planning trust_weight > 0 needs a trust region")
    payload = {
        "format": FORMAT,
        "state_dicts": [m.state_dict() for m in models],
        "trust": trust.as_lists() if trust is not None else None,
        "meta": {**dataclasses.asdict(meta), "features": dataclasses.asdict(meta.features),
                 "config": dataclasses.asdict(meta.config)},
    }  # fmt: skip
    tmp = folder / "model.pt.tmp"
    torch.save(payload, tmp)
    tmp.replace(folder / "model.pt")
    write_manifest(folder)
    (folder / "card.md").write_text(model_card(meta, sha256_file(folder / "model.pt")))
    return folder


HASHED = ("model.pt",)
"""Files of a checkpoint folder whose SHA-256 the manifest holds and loading verifies."""


def write_manifest(folder: str | Path) -> Path:
    """Write ``manifest.json``: the SHA-256 and size of every file in :data:`HASHED`."""
    return write_checkpoint_manifest(folder, HASHED)


def verify_manifest(folder: Path) -> None:
    """Raise :class:`CheckpointError` unless every hashed file matches ``manifest.json``."""
    verify_checkpoint_manifest(folder, HASHED)


def load_checkpoint(
    folder: str | Path,
    robot: str | None = None,
    urdf_sha256: str | None = None,
    features: FeatureSpec | None = None,
    target: str | None = None,
    robot_spec: dict | None = None,
) -> tuple:
    """The first member's PyTorch model and the meta; :class:`CheckpointMismatch` if made for another."""
    models, meta, _ = load_ensemble(folder, robot, urdf_sha256, features, target, robot_spec)
    return models[0], meta


def load_ensemble(
    folder: str | Path,
    robot: str | None = None,
    urdf_sha256: str | None = None,
    features: FeatureSpec | None = None,
    target: str | None = None,
    robot_spec: dict | None = None,
) -> tuple[list, CheckpointMeta, object]:
    """Every member's PyTorch model, the meta and the trust region (or None), checked as above."""
    from surrogate.network.torch_module import SufMLP

    path = Path(folder) / "model.pt" if Path(folder).is_dir() else Path(folder)
    if not path.is_file():
        raise CheckpointError(f"no checkpoint at {path} (expected a folder with model.pt)")
    verify_manifest(path.parent)
    meta, states, trust = _read_payload(path)
    differences = _differences(meta, robot, urdf_sha256, features, target, robot_spec)
    if differences:
        raise CheckpointMismatch(path, differences)
    if meta.config.in_dim != meta.features.dim:
        raise CheckpointError(f"{path}: the network takes {meta.config.in_dim} inputs, its features are "
                              f"{meta.features.dim}")  # fmt: skip
    models = []
    for i, state in enumerate(states):
        check_state(state, meta.config, f"{path} member {i}")
        model = SufMLP(meta.config).double()
        model.load_state_dict(state)
        models.append(model.eval())
    return models, meta, trust


def _read_payload(path: Path) -> tuple[CheckpointMeta, list, object]:
    """The meta, the members' state dicts and the trust region of ``model.pt``; :class:`CheckpointError`."""
    import torch

    from surrogate.planning import TrustRegion

    try:
        payload = torch.load(path, map_location="cpu", weights_only=True)
        raw = payload["meta"]
        meta = CheckpointMeta(
            **{**raw, "features": FeatureSpec(**raw["features"]),
               "config": MLPConfig(**{**raw["config"], "hidden": tuple(raw["config"]["hidden"]),
                                      "concave_in": tuple(raw["config"].get("concave_in", ()))})}
        )  # fmt: skip
        if payload.get("format") != FORMAT:
            raise CheckpointError(f"it has format {payload.get('format')!r}, expected {FORMAT!r} (rebuild it "
                                  "with suf learn)")  # fmt: skip
        states = payload["state_dicts"]
        trust = TrustRegion.from_lists(payload["trust"]) if payload.get("trust") else None
    except CheckpointError as exc:
        raise CheckpointError(f"{path}: {exc}") from exc
    except Exception as exc:  # a corrupt or foreign file: say so, with the cause
        raise CheckpointError(f"cannot read checkpoint {path}: {exc}") from exc
    if len(states) != meta.members:
        raise CheckpointError(f"{path} holds {len(states)} networks but its meta says {meta.members}")
    return meta, states, trust


def _differences(meta: CheckpointMeta, robot, urdf_sha256, features, target, robot_spec) -> list[str]:
    """What differs between the checkpoint's meta and what the caller expects (None: not checked)."""
    differences = []
    if robot is not None and robot != meta.robot:
        differences.append(f"robot is {meta.robot!r}, expected {robot!r}")
    if urdf_sha256 is not None and urdf_sha256 != meta.urdf_sha256:
        differences.append(f"URDF sha256 is {meta.urdf_sha256[:12]}…, expected {urdf_sha256[:12]}…")
    if features is not None and dataclasses.replace(features, version=meta.features.version) != meta.features:
        differences.append(f"features are {meta.features}, expected {features}")
    keys = spec_differences(robot_spec, meta.robot_spec) if robot_spec is not None else []
    if keys:
        differences.append(
            "robot spec differs in "
            + ", ".join(f"{k} ({meta.robot_spec.get(k)!r}, expected {robot_spec.get(k)!r})" for k in keys)
        )
    if target is not None and target != meta.target:
        differences.append(f"target is {meta.target!r}, expected {target!r}")
    return differences


def state_shapes(config: MLPConfig) -> dict[str, tuple[int, ...]]:
    """The tensor shapes of a :class:`~surrogate.network.torch_module.SufMLP` state dict of ``config``.

    Computed without building (or allocating) the network.
    """
    widths = (config.in_dim, *config.hidden, 1)
    shapes: dict[str, tuple[int, ...]] = {}
    for i in range(len(widths) - 1):  # nn.Sequential: Linear at 2i, its activation at 2i + 1
        shapes[f"net.{2 * i}.weight"] = (widths[i + 1], widths[i])
        shapes[f"net.{2 * i}.bias"] = (widths[i + 1],)
    return {**shapes, "x_mean": (config.in_dim,), "x_std": (config.in_dim,), "y_mean": (), "y_std": ()}


def check_state(state, config: MLPConfig, where: str) -> None:
    """:class:`CheckpointError` unless ``state`` holds finite tensors of the shapes ``config`` implies."""
    import torch

    if not isinstance(state, dict) or not all(isinstance(v, torch.Tensor) for v in state.values()):
        raise CheckpointError(f"{where}: the weights are not a state dict of tensors")
    expected = state_shapes(config)
    problems = [f"{k} missing" for k in expected if k not in state]
    problems += [f"{k} unexpected" for k in state if k not in expected]
    problems += [f"{k} is {tuple(state[k].shape)}, config says {shape}" for k, shape in expected.items()
                 if k in state and tuple(state[k].shape) != shape]  # fmt: skip
    if problems:
        raise CheckpointError(
            f"{where}: the weights do not fit its config (in_dim {config.in_dim}, hidden "
            f"{list(config.hidden)}): " + "; ".join(problems[:4]) + (" …" if len(problems) > 4 else "")
        )
    bad = [k for k, v in state.items() if not v.is_floating_point() or not bool(torch.isfinite(v).all())]
    if bad:
        raise CheckpointError(f"{where}: non-finite or non-float weights in {', '.join(bad[:4])}")
    scales = [k for k in ("x_std", "y_std") if not bool((state[k] > 0).all())]
    if scales:
        raise CheckpointError(f"{where}: normalisation scale {', '.join(scales)} is not > 0 "
                              "(corrupt checkpoint)")  # fmt: skip


def load_checkpoint_arrays(
    folder: str | Path,
    robot: str | None = None,
    urdf_sha256: str | None = None,
    features: FeatureSpec | None = None,
    target: str | None = None,
    robot_spec: dict | None = None,
) -> tuple[list[MLPArrays], CheckpointMeta, object]:
    """Every member's arrays, the meta and the trust region (checked as :func:`load_checkpoint`)."""
    from surrogate.network.torch_module import mlp_arrays

    models, meta, trust = load_ensemble(folder, robot, urdf_sha256, features, target, robot_spec)
    return [mlp_arrays(m) for m in models], meta, trust
