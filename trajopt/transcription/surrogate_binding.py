"""A trained surrogate bound to a loaded robot and evaluated numerically (``docs/DESIGN.md`` §7).

Loading a checkpoint for a robot (its feature spec, name, spec and URDF hash are checked), the
feature rows of states and of a trajectory's knots, and the network's prediction ``ρ̂`` at
every knot. The judge reports predictions from here; the ``suf-surrogate`` objective plans
with the same surrogate symbolically.
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np

from surrogate.cost import SurrogateCost, load_surrogate_cost
from surrogate.errors import CheckpointMismatch
from surrogate.features import FeatureSpec
from trajopt.model.contacts import AllContacts
from trajopt.model.robots import Robot


def feature_spec(robot: Robot) -> FeatureSpec:
    """The feature spec of ``robot`` (what a checkpoint for it must have been trained on)."""
    return FeatureSpec(robot.nj, len(robot.spec.contact_frames), robot.spec.floating_base)


def load_surrogate(robot: Robot, path: str | Path) -> SurrogateCost:
    """Load a checkpoint for ``robot``; ``CheckpointMismatch`` if made for another robot, spec or URDF."""
    return load_surrogate_cost(path, robot.name, robot.urdf_sha256, feature_spec(robot), robot.spec.as_dict())


def state_features(surrogate: SurrogateCost, robot: Robot, states) -> np.ndarray:
    """Feature rows of :class:`~trajopt.model.state.StanceState` values (the dataset layout)."""
    rows = []
    for st in states:
        full = AllContacts.of_state(robot.spec.contact_frames, st)
        rows.append(surrogate.features(st.q, st.tau, full.lam, full.mask, full.normals, st.mu))
    return np.array(rows)


def predict_state(surrogate: SurrogateCost, robot: Robot, states) -> np.ndarray | float:
    """``ρ̂`` of one :class:`~trajopt.model.state.StanceState` (a float) or of a sequence of them (an array).

    The convenience for :meth:`SurrogateCost.predict <surrogate.cost.SurrogateCost.predict>`, which takes
    feature rows; :class:`~surrogate.errors.CheckpointMismatch` if the surrogate was made for another robot.
    """
    meta = surrogate.meta
    if (meta.robot, meta.urdf_sha256) != (robot.name, robot.urdf_sha256) or meta.features != replace(
            feature_spec(robot), version=meta.features.version):  # fmt: skip
        why = f"made for {meta.robot}, not this {robot.name} (or its URDF or contacts differ)"
        raise CheckpointMismatch(surrogate.path, [why])
    one = not isinstance(states, (list, tuple))
    rho = surrogate.predict(state_features(surrogate, robot, [states] if one else states))
    return float(rho[0]) if one else rho


def trajectory_features(surrogate: SurrogateCost, traj) -> np.ndarray:
    """Feature rows of knots 0 … M−2 of a :class:`~trajopt.transcription.trajectory.Trajectory`."""
    return np.array([surrogate.features(traj.q[k], traj.tau[k], traj.lam[k], traj.stance[k], traj.normals[k],
                                        traj.mu) for k in range(traj.knots - 1)])  # fmt: skip


def predict_trajectory(surrogate: SurrogateCost, traj) -> np.ndarray:
    """``ρ̂`` at knots 0 … M−2 (the network's own view, never reported as the SUF)."""
    return surrogate.predict(trajectory_features(surrogate, traj))
