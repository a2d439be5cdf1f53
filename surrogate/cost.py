"""A trained surrogate as a cost: its features and network, symbolic and numeric (``docs/DESIGN.md`` §7).

Robot-free: a :class:`SurrogateCost` knows the feature spec and the robot's name and URDF
hash its checkpoint was made for; binding it to a loaded robot is the planner's job
(:func:`trajopt.transcription.objectives.suf_surrogate.load_surrogate`).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path

import casadi as ca
import numpy as np

from surrogate.checkpoint import CheckpointMeta, load_checkpoint_arrays
from surrogate.errors import InvalidConfig
from surrogate.features import FeatureSpec, features_casadi, features_numpy
from surrogate.network.arrays import MLPArrays
from surrogate.network.casadi_export import mlp_function
from surrogate.planning import PlanningCost, TrustRegion


@dataclass(frozen=True)
class SurrogateCost:
    """A loaded surrogate: its networks, checkpoint meta, where it came from and how it plans.

    ``kappa`` and ``trust_weight`` start at the checkpoint's planning defaults
    (:attr:`CheckpointMeta.planning`); :meth:`with_planning` gives a copy with others.
    """

    members: tuple[MLPArrays, ...]
    meta: CheckpointMeta
    path: str
    trust: TrustRegion | None = None
    kappa: float = 0.0
    trust_weight: float = 0.0

    def __post_init__(self) -> None:
        PlanningCost(self.members, self.kappa, self.trust, self.trust_weight)  # checks the settings

    @property
    def arrays(self) -> MLPArrays:
        """The single network (the lifted form and the nested SX export take one network only)."""
        if len(self.members) != 1:
            raise InvalidConfig(
                f"{self.path} is an ensemble of {len(self.members)} networks: use the reduced surrogate "
                "form, or with_planning(members=1) for its first network"
            )
        return self.members[0]

    @property
    def planning_cost(self) -> PlanningCost:
        """What the planner maximises at a knot (``docs/DESIGN.md`` §7)."""
        return PlanningCost(self.members, self.kappa, self.trust, self.trust_weight)

    def with_planning(self, kappa: float | None = None, trust_weight: float | None = None,
                      members: int | None = None) -> SurrogateCost:  # fmt: skip
        """A copy planning with other ``kappa``, ``trust_weight`` or only the first ``members`` networks."""
        n = len(self.members) if members is None else members
        if not 1 <= n <= len(self.members):
            raise InvalidConfig(f"members must be in 1…{len(self.members)}, got {n}")
        return dataclasses.replace(
            self, members=self.members[:n], kappa=self.kappa if kappa is None else float(kappa),
            trust_weight=self.trust_weight if trust_weight is None else float(trust_weight),
        )  # fmt: skip

    @property
    def robot(self) -> str:
        """Name of the robot the checkpoint was made for."""
        return self.meta.robot

    @property
    def spec(self) -> FeatureSpec:
        """The checkpoint's feature spec."""
        return self.meta.features

    @property
    def target(self) -> str:
        """The label it learned: ``affine`` or ``true`` (ρ*)."""
        return self.meta.target

    def feature_function(self) -> ca.Function:
        """``(q, τ, λ, stance mask, normals, μ) ↦`` features, one SX function (λ, normals: all contacts)."""
        s = self.spec
        nq = s.n_joints + (7 if s.floating_base else 0)
        args = [ca.SX.sym("q", nq), ca.SX.sym("tau", s.n_joints), ca.SX.sym("lam", 3 * s.n_contacts),
                ca.SX.sym("mask", s.n_contacts), ca.SX.sym("normals", 3 * s.n_contacts),
                ca.SX.sym("mu")]  # fmt: skip
        return ca.Function("suf_surrogate_features", args, [features_casadi(s, *args)])

    def knot_function(self) -> ca.Function:
        """``(q, τ, λ, stance mask, normals, μ) ↦ ρ̂``, the nested network, one SX function."""
        features = self.feature_function()
        args = features.sx_in()
        return ca.Function("suf_surrogate_knot", args, [mlp_function(self.arrays)(features(*args))])

    def features(self, q, tau, lam, mask, normals, mu) -> np.ndarray:
        """Feature row of one state in the all-contacts layout (``lam`` 3 n_c, ``normals`` n_c × 3)."""
        return features_numpy(self.spec, q, tau, lam, mask, normals, mu)

    def predict(self, X: np.ndarray) -> np.ndarray:
        """``ρ̂`` (the members' mean) of feature rows ``X``: the network's view, never reported as the SUF.

        For a robot and a state, :func:`trajopt.transcription.surrogate_binding.predict_state`
        computes the feature rows itself (this ground-floor module knows no robot).
        """
        return self.planning_cost.mean(X)

    def __repr__(self) -> str:
        """What the surrogate is and where it came from, without its weights."""
        c = self.members[0].config
        form = "concave" if c.concave_in else "plain"
        return (f"SurrogateCost(robot={self.robot!r}, target={self.target!r}, "
                f"features={self.spec.version!r}, form={form!r}, members={len(self.members)}, "
                f"in_dim={c.in_dim}, hidden={c.hidden}, activation={c.activation!r}, kappa={self.kappa:g}, "
                f"trust_weight={self.trust_weight:g}, path={self.path!r})")  # fmt: skip


def load_surrogate_cost(
    path: str | Path,
    robot: str | None = None,
    urdf_sha256: str | None = None,
    features: FeatureSpec | None = None,
    robot_spec: dict | None = None,
) -> SurrogateCost:
    """Read a checkpoint; :class:`~surrogate.errors.CheckpointMismatch` if it was made for another robot."""
    members, meta, trust = load_checkpoint_arrays(path, robot, urdf_sha256, features, robot_spec=robot_spec)
    planning = meta.planning
    return SurrogateCost(tuple(members), meta, str(path), trust, float(planning.get("kappa", 0.0)),
                         float(planning.get("trust_weight", 0.0)))  # fmt: skip
