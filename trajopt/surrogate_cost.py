"""The trained SUF surrogate as a trajectory-optimisation cost (SPEC §4, ``suf-surrogate``).

:func:`load_surrogate` reads a checkpoint for a robot and refuses one made for another
robot, URDF or feature spec (:class:`~surrogate.checkpoint.CheckpointMismatch`).
:class:`SurrogateCost` gives ``ρ̂`` of a knot as a native CasADi expression of
``(q_k, τ_k, λ_k)`` (exact derivatives for IPOPT) and, numerically, along a trajectory.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import casadi as ca
import numpy as np
import torch

from surrogate.casadi_export import mlp_columns_expression, mlp_function
from surrogate.checkpoint import CheckpointMeta, load_checkpoint
from surrogate.features import FeatureSpec, features_casadi, features_numpy
from surrogate.mlp import MLPArrays, SufMLP, mlp_arrays
from trajopt.robots import Robot


def feature_spec(robot: Robot) -> FeatureSpec:
    """The feature spec of ``robot`` (what a checkpoint for it must have been trained on)."""
    return FeatureSpec(robot.nj, len(robot.spec.contact_frames), robot.spec.floating_base)


@dataclass(frozen=True)
class SurrogateCost:
    """A loaded surrogate bound to its robot."""

    robot: Robot
    model: SufMLP
    meta: CheckpointMeta
    arrays: MLPArrays
    path: str

    @property
    def spec(self) -> FeatureSpec:
        """The checkpoint's feature spec."""
        return self.meta.features

    def feature_function(self) -> ca.Function:
        """``(q, τ, λ, stance mask, normals, μ) ↦`` features, one SX function (λ, normals: all contacts)."""
        r, nc = self.robot, self.spec.n_contacts
        args = [ca.SX.sym("q", r.model.nq), ca.SX.sym("tau", r.nj), ca.SX.sym("lam", 3 * nc),
                ca.SX.sym("mask", nc), ca.SX.sym("normals", 3 * nc), ca.SX.sym("mu")]  # fmt: skip
        return ca.Function("suf_surrogate_features", args, [features_casadi(self.spec, *args)])

    def knot_function(self) -> ca.Function:
        """``(q, τ, λ, stance mask, normals, μ) ↦ ρ̂``, the nested network, one SX function."""
        features = self.feature_function()
        args = features.sx_in()
        rho = mlp_function(self.arrays)(features(*args))
        return ca.Function("suf_surrogate_knot", args, [rho])

    def columns_expression(self, F):
        """``ρ̂`` of the feature columns ``F`` as dense MX matrix operations (1 × K)."""
        return mlp_columns_expression(self.arrays, F)

    def predict_states(self, X: np.ndarray) -> np.ndarray:
        """``ρ̂`` of feature rows ``X`` (PyTorch, float64)."""
        with torch.no_grad():
            return self.model(torch.as_tensor(np.asarray(X, float))).numpy()

    def trajectory_features(self, problem, traj: dict[str, np.ndarray]) -> np.ndarray:
        """Feature rows of knots 0 … M−2 of a solution of ``problem``."""
        frames = self.robot.spec.contact_frames
        rows = []
        for k in range(problem.knots - 1):
            mask = [c in problem.stance(k) for c in frames]
            rows.append(
                features_numpy(self.spec, traj["q"][:, k], traj["tau"][:, k], traj["lam"][:, k], mask,
                               problem.normals, problem.mu)
            )  # fmt: skip
        return np.array(rows)

    def state_features(self, states) -> np.ndarray:
        """Feature rows of :class:`~trajopt.state.StanceState` values (the layout of ``suf datagen`` rows)."""
        frames = self.robot.spec.contact_frames
        rows = []
        for st in states:
            lam, normals = np.zeros(3 * len(frames)), np.tile([0.0, 0.0, 1.0], (len(frames), 1))
            if len(st.contacts):  # lifted feet get the ground's normal, as in the datasets
                normals[:] = st.normals[0]
            for i, c in enumerate(st.contacts):
                j = frames.index(c)
                lam[3 * j : 3 * j + 3], normals[j] = st.lam[3 * i : 3 * i + 3], st.normals[i]
            mask = [c in st.contacts for c in frames]
            rows.append(features_numpy(self.spec, st.q, st.tau, lam, mask, normals, st.mu))
        return np.array(rows)

    def predict_trajectory(self, problem, traj: dict[str, np.ndarray]) -> np.ndarray:
        """``ρ̂`` at knots 0 … M−2 (the network's own view, never reported as the SUF)."""
        return self.predict_states(self.trajectory_features(problem, traj))


def load_surrogate(robot: Robot, path: str | Path) -> SurrogateCost:
    """Load a checkpoint for ``robot``; raises ``CheckpointMismatch`` if it was made for another."""
    model, meta = load_checkpoint(path, robot=robot.name, urdf_sha256=robot.urdf_sha256,
                                  features=feature_spec(robot))  # fmt: skip
    return SurrogateCost(robot, model, meta, mlp_arrays(model), str(path))
