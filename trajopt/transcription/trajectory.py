"""A planned trajectory as one value: knots, stance schedule, and the ``trajectory.npz`` file.

Arrays are knot-major (row ``k`` is knot ``k``). ``tau``, ``lam``, ``stance`` and
``normals`` have one row per interval (knots 0 … M−2, ``docs/DESIGN.md`` §4) and cover
every contact frame of the robot (:mod:`trajopt.model.contacts`).

``trajectory.npz`` (format :data:`FORMAT`) holds these arrays under the same names, plus
``t`` and whatever per-knot results the writer adds (``suf``, ``suf_true``, ``rho_opt``):

============== ============= ===========================================================
key            shape         meaning
============== ============= ===========================================================
``format``     ()            :data:`FORMAT`
``t``          (M,)          time [s]
``q``          (M, n_q)      Pinocchio configuration (free-flyer: xyz, quaternion xyzw)
``v``          (M, n_v)      Pinocchio velocity (base linear/angular in the base frame)
``tau``        (M−1, n_j)    joint torques [N·m] on each interval
``lam``        (M−1, 3 n_c)  world-frame contact forces [N], every contact frame, 0 if swinging
``stance``     (M−1, n_c)    1 where the contact is in stance
``normals``    (M−1, n_c, 3) contact normals (world frame)
``contacts``   (n_c,)        contact frame names
``mu``         ()            friction coefficient
``robot``      ()            robot name; ``task``, ``objective`` likewise
``robot_spec`` ()            the robot's full spec as JSON (it rebuilds the robot)
``urdf_sha256`` ()           SHA-256 of the URDF the robot was loaded from
``suf``        (M−1,)        exact affine SUF [N] at each knot, post hoc (§3.1)
``suf_true``   (M−1, 2)      certified lower, upper bounds of the true SUF ρ* [N] (§3.2)
``rho_opt``    (M−1,)        the optimiser's internal ρ (``suf-exact`` only, else NaN)
============== ============= ===========================================================
"""

from __future__ import annotations

import json
import zipfile
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from surrogate.errors import BadTrajectory
from trajopt.model.contacts import gather_forces, stance_of_mask
from trajopt.model.robots import Robot
from trajopt.model.state import StanceState, make_state

FORMAT = "robust-suf-trajectory/2"
_ARRAYS = ("q", "v", "tau", "lam", "stance", "normals")


@dataclass(frozen=True)
class Knot:
    """One knot's variables (``tau``, ``lam`` are None at the last knot)."""

    q: np.ndarray
    v: np.ndarray
    tau: np.ndarray | None
    lam: np.ndarray | None
    stance: tuple[str, ...]


@dataclass(frozen=True)
class Trajectory:
    """A trajectory of one robot on one task (see the module docstring for the arrays)."""

    robot: str
    contacts: tuple[str, ...]
    step: float
    """Time step ``h`` [s]."""
    q: np.ndarray
    v: np.ndarray
    tau: np.ndarray
    lam: np.ndarray
    stance: np.ndarray
    normals: np.ndarray
    mu: float
    task: str = ""
    objective: str = ""
    robot_spec: dict = field(default_factory=dict)
    """The full :class:`~trajopt.model.robots.RobotSpec` (``as_dict``) the trajectory was planned with."""
    urdf_sha256: str = ""
    results: dict[str, np.ndarray] = field(default_factory=dict)
    """Per-knot results stored with the file (``suf``, ``suf_true``, ``rho_opt``)."""

    def __post_init__(self) -> None:
        M, nc = self.q.shape[0], len(self.contacts)
        expected = {"v": M, "tau": M - 1, "lam": M - 1, "stance": M - 1, "normals": M - 1}
        for name, rows in expected.items():
            if getattr(self, name).shape[0] != rows:
                raise BadTrajectory(
                    f"trajectory {name} has {getattr(self, name).shape[0]} rows, expected {rows}"
                )
        if self.lam.shape[1] != 3 * nc or self.stance.shape[1:] != (nc,) or self.normals.shape[1:] != (nc, 3):
            raise BadTrajectory(f"trajectory force, stance or normal arrays do not cover the {nc} contacts")

    @property
    def knots(self) -> int:
        """Number of knots ``M``."""
        return self.q.shape[0]

    @property
    def t(self) -> np.ndarray:
        """(M,) time of each knot [s]."""
        return np.arange(self.knots) * self.step

    def stance_of(self, k: int) -> tuple[str, ...]:
        """Feet in contact on interval ``k``."""
        return stance_of_mask(self.contacts, self.stance[k])

    def knot(self, k: int) -> Knot:
        """The variables of knot ``k``."""
        last = k == self.knots - 1
        return Knot(self.q[k], self.v[k], None if last else self.tau[k], None if last else self.lam[k],
                    () if last else self.stance_of(k))  # fmt: skip

    def state(self, robot: Robot, k: int) -> StanceState:
        """The validated stance state ``(q, τ, λ)`` of knot ``k < M − 1`` (stance forces only)."""
        stance = self.stance_of(k)
        lam = gather_forces(self.contacts, stance, self.lam[k])
        normals = self.normals[k][self.stance[k].astype(bool)] if stance else None
        return make_state(robot, self.q[k], self.tau[k], lam, stance, self.mu, normals)

    def states(self, robot: Robot) -> list[StanceState]:
        """The stance states of knots 0 … M−2."""
        return [self.state(robot, k) for k in range(self.knots - 1)]

    def with_results(self, **results: np.ndarray) -> Trajectory:
        """A copy carrying more per-knot results (written by :meth:`to_npz`)."""
        return Trajectory(**{**self.__dict__, "results": {**self.results, **results}})

    def to_npz(self, path: str | Path) -> Path:
        """Write ``trajectory.npz`` (format :data:`FORMAT`)."""
        path = Path(path)
        np.savez(
            path, format=FORMAT, t=self.t, q=self.q, v=self.v, tau=self.tau, lam=self.lam,
            stance=self.stance.astype(np.int8), normals=self.normals,
            contacts=np.array(self.contacts, dtype=str),
            mu=np.float64(self.mu), step=np.float64(self.step), robot=self.robot, task=self.task,
            objective=self.objective, robot_spec=json.dumps(self.robot_spec), urdf_sha256=self.urdf_sha256,
            **self.results,
        )  # fmt: skip
        return path

    @classmethod
    def from_npz(cls, path: str | Path) -> Trajectory:
        """Read a ``trajectory.npz`` (or its folder); :class:`BadTrajectory` for another format."""
        path = Path(path)
        if not path.exists():
            raise BadTrajectory(f"{path} does not exist")
        if path.is_dir():
            if not (path / "trajectory.npz").is_file():
                raise BadTrajectory(f"folder {path} holds no trajectory.npz (not a plan folder of suf plan)")
            path = path / "trajectory.npz"
        if not zipfile.is_zipfile(path):
            raise BadTrajectory(f"{path} is not a trajectory.npz written by suf plan (not an npz archive)")
        try:
            npz = dict(np.load(path, allow_pickle=False))
        except (OSError, ValueError, zipfile.BadZipFile) as exc:
            raise BadTrajectory(f"cannot read {path}: {exc}") from exc
        if "format" not in npz:
            raise BadTrajectory(f"{path} is not a trajectory written by suf plan: an npz archive without the "
                                f"trajectory format key (expected {FORMAT})")  # fmt: skip
        found = str(npz["format"])
        if found != FORMAT:
            raise BadTrajectory(f"{path} has trajectory format {found}, expected {FORMAT}: plan it again")
        known = {"format", "t", "contacts", "mu", "step", "robot", "task", "objective", "robot_spec",
                 "urdf_sha256", *_ARRAYS}  # fmt: skip
        try:
            spec = json.loads(str(npz["robot_spec"]))
        except (KeyError, ValueError) as exc:
            raise BadTrajectory(f"{path} holds no readable robot spec: {exc}") from exc
        missing = sorted(set(known) - set(npz) - {"urdf_sha256"})
        if missing:
            raise BadTrajectory(f"{path} lacks the keys {missing}: not a trajectory written by suf plan")
        arrays = {k: _numeric(path, k, npz[k], ndim) for k, ndim in _NDIM.items()}
        if not np.isin(arrays["stance"], (0, 1)).all():
            raise BadTrajectory(f"{path}: stance must hold 0 (swinging) or 1 (in stance) only")
        contacts = npz["contacts"]
        if contacts.ndim != 1 or contacts.dtype.kind != "U":
            raise BadTrajectory(f"{path}: contacts must be a list of frame names, got {contacts.dtype} "
                                f"of shape {contacts.shape}")  # fmt: skip
        step, mu = _positive(path, "step", npz["step"]), _positive(path, "mu", npz["mu"])
        _check_times(path, _numeric(path, "t", npz["t"], 1), len(arrays["q"]), step)
        return cls(
            robot=str(npz["robot"]), contacts=tuple(str(c) for c in contacts), step=step,
            **{k: arrays[k] for k in _ARRAYS if k != "stance"}, stance=arrays["stance"].astype(bool),
            mu=mu, task=str(npz["task"]), objective=str(npz["objective"]), robot_spec=spec,
            urdf_sha256=str(npz.get("urdf_sha256", "")),
            results={k: v for k, v in npz.items() if k not in known},
        )  # fmt: skip


_NDIM = {"q": 2, "v": 2, "tau": 2, "lam": 2, "stance": 2, "normals": 3}
"""Dimensions of each array of ``trajectory.npz``."""


def _numeric(path: Path, key: str, value: np.ndarray, ndim: int) -> np.ndarray:
    """``value`` as a finite float array of ``ndim`` dimensions; :class:`BadTrajectory` otherwise."""
    if value.dtype.kind not in "biuf" or value.ndim != ndim:
        raise BadTrajectory(f"{path}: {key} must be a {ndim}-D array of numbers, got {value.dtype} of shape "
                            f"{value.shape}")  # fmt: skip
    value = value.astype(float)
    if not np.all(np.isfinite(value)):
        raise BadTrajectory(f"{path}: {key} holds non-finite values")
    return value


def _check_times(path: Path, t: np.ndarray, knots: int, step: float) -> None:
    """The stored knot times are 0, h, 2h, ... (one per knot); :class:`BadTrajectory` otherwise."""
    if t.shape != (knots,):
        raise BadTrajectory(f"{path}: t has {t.size} times for {knots} knots")
    bad = np.flatnonzero(np.abs(t - np.arange(knots) * step) > 1e-9 * max(1.0, knots * step))
    if bad.size:
        k = int(bad[0])
        raise BadTrajectory(f"{path}: t must increase by the step h = {step:g} s from 0; knot {k} is at "
                            f"{t[k]:g} s, not {k * step:g} s")  # fmt: skip


def _positive(path: Path, key: str, value: np.ndarray) -> float:
    """The finite positive number stored under ``key``; :class:`BadTrajectory` otherwise."""
    if value.shape != () or value.dtype.kind not in "iuf" or not (np.isfinite(value) and value > 0):
        raise BadTrajectory(f"{path}: {key} must be one finite number > 0, got {value!r}"[:300])
    return float(value)
