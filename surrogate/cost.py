"""A trained surrogate as a cost: its features and network, symbolic and numeric (``docs/DESIGN.md`` §7).

Robot-free: a :class:`SurrogateCost` knows the feature spec and the robot's name and URDF
hash its checkpoint was made for; binding it to a loaded robot is the planner's job
(:func:`trajopt.transcription.objectives.suf_surrogate.load_surrogate`).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import casadi as ca
import numpy as np

from surrogate.checkpoint import CheckpointMeta, load_checkpoint_arrays
from surrogate.features import FeatureSpec, features_casadi, features_numpy
from surrogate.network.arrays import MLPArrays, mlp_numpy
from surrogate.network.casadi_export import mlp_function


@dataclass(frozen=True)
class SurrogateCost:
    """A loaded surrogate: network arrays, checkpoint meta and where it came from."""

    arrays: MLPArrays
    meta: CheckpointMeta
    path: str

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
        """``ρ̂`` of feature rows ``X`` (NumPy, float64): the network's view, never reported as the SUF."""
        return mlp_numpy(self.arrays, X)


def load_surrogate_cost(
    path: str | Path,
    robot: str | None = None,
    urdf_sha256: str | None = None,
    features: FeatureSpec | None = None,
    robot_spec: dict | None = None,
) -> SurrogateCost:
    """Read a checkpoint; :class:`~surrogate.errors.CheckpointMismatch` if it was made for another robot."""
    arrays, meta = load_checkpoint_arrays(path, robot, urdf_sha256, features, robot_spec=robot_spec)
    return SurrogateCost(arrays, meta, str(path))
