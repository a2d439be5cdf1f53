"""A robot state for SUF evaluation: configuration, torques, contact forces and terrain."""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from surrogate.errors import InvalidState
from trajopt.model.friction import MU_MAX
from trajopt.model.robots import Robot


@dataclass(frozen=True)
class StanceState:
    """``(q, τ, λ)`` with the contact set, friction and per-contact normals (DESIGN §1–2)."""

    q: np.ndarray
    tau: np.ndarray
    lam: np.ndarray
    """(3 n_c,) world-frame contact forces, in ``contacts`` order."""
    contacts: tuple[str, ...] = ()
    mu: float = 0.7
    normals: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    """(n_c, 3) unit contact normals."""

    def to_dict(self) -> dict:
        """JSON-ready dict (the format read by ``suf suf --state``)."""
        return {
            "q": self.q.tolist(),
            "tau": self.tau.tolist(),
            "lam": self.lam.tolist(),
            "contacts": list(self.contacts),
            "mu": self.mu,
            "normals": self.normals.tolist(),
        }


def flat_normals(n_contacts: int) -> np.ndarray:
    """Normals of flat ground, ``(0, 0, 1)`` for each contact."""
    return np.tile([0.0, 0.0, 1.0], (n_contacts, 1))


def _is_real(x) -> bool:
    return isinstance(x, (int, float, np.integer, np.floating)) and not isinstance(x, (bool, np.bool_))


def _numeric_array(name: str, value) -> np.ndarray:
    """``value`` as a float array; strings, booleans and ragged lists are refused, never coerced."""
    try:
        arr = np.asarray(value) if not isinstance(value, np.ndarray) else value
    except ValueError as exc:  # a ragged list
        raise InvalidState(f"{name} must be a flat list of numbers: {exc}") from exc
    if arr.dtype.kind not in "fiu":
        if arr.dtype.kind == "O" and all(_is_real(x) for x in arr.ravel()):
            return arr.astype(float)
        raise InvalidState(f"{name} must hold numbers only, got {value!r}"[:200])
    return arr.astype(float)


def _field(robot: Robot, name: str, value, shape: tuple[int, ...], nc: int) -> np.ndarray:
    """One array field of a state as a finite float array of ``shape``; :class:`InvalidState` naming it."""
    if value is None:
        raise InvalidState(f"{name} is required for a state with {nc} contacts")
    arr = _numeric_array(name, value)
    if name == "lam" and arr.shape == (nc, 3):
        arr = arr.reshape(-1)
    if name == "normals" and nc == 0 and arr.size == 0:
        arr = arr.reshape(0, 3)  # JSON writes no contacts' normals as []
    if arr.shape != shape:
        raise InvalidState(f"{name} has shape {arr.shape}, expected {shape} for {robot.name}")
    if not np.all(np.isfinite(arr)):
        bad = np.flatnonzero(~np.isfinite(arr.ravel()))
        raise InvalidState(f"{name} has non-finite entries (at {bad[:8].tolist()})")  # one line
    return arr


def make_state(
    robot: Robot,
    q,
    tau,
    lam=None,
    contacts: tuple[str, ...] | None = None,
    mu: float | None = None,
    normals=None,
) -> StanceState:
    """Validate shapes and finiteness and fill defaults from the robot spec.

    Defaults: all of the spec's contact frames, the spec's friction coefficient, flat ground.
    Raises :class:`InvalidState` naming the offending field.
    """
    if contacts is not None and (isinstance(contacts, str) or not all(isinstance(c, str) for c in contacts)):
        raise InvalidState(f"contacts must be a list of contact frame names, got {contacts!r}")
    contacts = robot.spec.contact_frames if contacts is None else robot.check_contacts(tuple(contacts))
    nc = len(contacts)
    if mu is not None and not _is_real(mu):
        raise InvalidState(f"friction coefficient mu must be a number, got {mu!r}")
    mu = robot.spec.friction if mu is None else float(mu)
    lam = np.zeros(0) if lam is None and nc == 0 else lam
    normals = flat_normals(nc) if normals is None else normals
    shapes = {
        "q": (q, (robot.model.nq,)),
        "tau": (tau, (robot.nj,)),
        "lam": (lam, (3 * nc,)),
        "normals": (normals, (nc, 3)),
    }
    arrays = {name: _field(robot, name, value, shape, nc) for name, (value, shape) in shapes.items()}
    if not (np.isfinite(mu) and 0 < mu <= MU_MAX):
        raise InvalidState(f"friction coefficient mu must be in (0, {MU_MAX:g}], got {mu}")
    norms = np.linalg.norm(arrays["normals"], axis=1)
    if np.any(norms < 1e-9):
        raise InvalidState("contact normals must be non-zero")
    if robot.spec.floating_base:
        qn = np.linalg.norm(arrays["q"][3:7])
        if abs(qn - 1.0) > 1e-6:
            raise InvalidState(f"base quaternion q[3:7] must be unit, has norm {qn}")
    return StanceState(
        q=arrays["q"],
        tau=arrays["tau"],
        lam=arrays["lam"],
        contacts=contacts,
        mu=mu,
        normals=arrays["normals"] / norms[:, None],
    )


Q_MAX = 1e6
"""[m, rad] Largest magnitude of any configuration entry: beyond it no robot is anywhere physical."""
LIMIT_TOL = 1e-6
"""[rad, m] Slack on the joint position limits (a solver's bound tolerance)."""


def check_configuration(robot: Robot, q, what: str = "q") -> None:
    """Refuse (:class:`InvalidState`) a finite ``q`` of ``robot``'s shape outside its joint position limits.

    Joint entries larger than :data:`Q_MAX` in magnitude are refused as non-physical. The base position
    is not bounded: the SUF is invariant to moving the whole robot (tested up to 1e15 m, DESIGN §3).
    """
    q = np.asarray(q, float)
    j0 = 7 if robot.spec.floating_base else 0
    huge = np.flatnonzero(np.abs(q[j0:]) > Q_MAX) + j0
    if huge.size:
        raise InvalidState(f"{what} is not a physical configuration: entries {huge[:8].tolist()} exceed "
                           f"{Q_MAX:g} in magnitude")  # fmt: skip
    lo, hi = robot.model.lowerPositionLimit, robot.model.upperPositionLimit
    out = np.flatnonzero((q[j0:] < lo[j0:] - LIMIT_TOL) | (q[j0:] > hi[j0:] + LIMIT_TOL)) + j0
    if out.size:
        i = int(out[0])
        raise InvalidState(f"{what} is outside {robot.name}'s joint position limits: q[{i}] = {q[i]:g} "
                           f"not in "
                           f"[{lo[i]:g}, {hi[i]:g}] ({out.size} entries outside)")  # fmt: skip


def load_state_json(robot: Robot, path: str | Path) -> dict:
    """Read a state JSON file: keys ``q`` (required), ``tau``, ``lam``, ``contacts``, ``mu``, ``normals``."""
    try:
        raw = json.loads(Path(path).read_text())
    except (OSError, ValueError, RecursionError) as exc:  # not JSON, not UTF-8 (binary), nested too deep
        raise InvalidState(f"cannot read state file {path}: {exc}") from exc
    allowed = {"q", "tau", "lam", "contacts", "mu", "normals"}
    if isinstance(raw, dict) and "q" not in raw and isinstance(raw.get("state"), dict):
        raw = raw["state"]  # the file `suf suf --json` writes: the state under "state"
    if not isinstance(raw, dict) or "q" not in raw:
        raise InvalidState(f"{path}: a JSON object with 'q' (or the file suf suf --json writes) and optional "
                           f"keys {sorted(allowed - {'q'})}")  # fmt: skip
    if set(raw) - allowed:
        raise InvalidState(f"{path}: unknown keys {sorted(set(raw) - allowed)}; a state has 'q' and optional "
                           f"keys {sorted(allowed - {'q'})}")  # fmt: skip
    q = _numeric_array("q", raw["q"])
    if q.shape == (robot.model.nq,) and np.all(np.isfinite(q)):  # else make_state says what is wrong
        check_configuration(robot, q, f"{path}: q")
    return raw
