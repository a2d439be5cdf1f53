"""Contact constraints (``docs/DESIGN.md`` §2, §4).

Friction pyramids of the stance forces, stance feet at their footholds, swing-foot clearance.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from surrogate.quaternion import heading_sym
from trajopt.model.symbolic import SymbolicRobot
from trajopt.transcription.builder import Context, stance_groups


def base_heading_sym(q):
    """Base x-axis in the world from the quaternion (the pyramid reference, §2)."""
    return heading_sym(q[3:7])


def pyramid_rows_sym(q, normal, mu, floating_base: bool):
    """(5, 3) pyramid rows whose tangent follows the base heading (as ``friction.contact_pyramids``).

    ``normal`` and ``mu``: numbers, or SX (the inputs of :func:`contact_inputs`).
    """
    numeric = isinstance(normal, np.ndarray)
    n = ca.DM(normal / np.linalg.norm(normal)) if numeric else normal / ca.norm_2(normal)
    ref = base_heading_sym(q) if floating_base else ca.DM([1.0, 0.0, 0.0])
    t = ref - ca.dot(ref, n) * n
    t = t / ca.norm_2(t)
    b = ca.cross(n, t)
    c = mu / np.sqrt(2.0)
    return ca.horzcat(t - c * n, -t - c * n, b - c * n, -b - c * n, -n).T


def contact_inputs(n_contacts: int, normals: np.ndarray | None, mu: float | None) -> tuple:
    """The normals (one 3-vector per contact) and μ a builder uses, and the inputs it appends.

    Numbers give no input; ``None`` gives SX inputs ``normals`` (3 n_c, stacked) and ``mu``, the
    last inputs of the function, so that one compiled function serves every slope and friction.
    """
    if (normals is None) != (mu is None):
        raise ValueError("normals and mu are both numbers or both inputs")
    if normals is not None:
        return [np.asarray(n, float) for n in normals], mu, []
    stacked, mu_in = ca.SX.sym("normals", 3 * n_contacts), ca.SX.sym("mu")
    return [stacked[3 * c : 3 * c + 3] for c in range(n_contacts)], mu_in, [stacked, mu_in]


def contact_constants(normals: np.ndarray, mu: float) -> np.ndarray:
    """The constant column of a knot function built with :func:`contact_inputs`' inputs."""
    return np.r_[np.asarray(normals, float).ravel(), mu]


def contact_constraints(sym: SymbolicRobot, contacts, normals: np.ndarray | None,
                        mu: float | None) -> ca.Function:  # fmt: skip
    """Pyramid rows ``A_c λ_c`` (≤ 0) of every contact, 5 each (``normals``, ``mu``: ``contact_inputs``)."""
    q, lam = ca.SX.sym("q", sym.nq), ca.SX.sym("lam", 3 * len(contacts))
    normals, mu, extra = contact_inputs(len(contacts), normals, mu)
    rows = [
        pyramid_rows_sym(q, normals[c], mu, sym.robot.spec.floating_base) @ lam[3 * c : 3 * c + 3]
        for c in range(len(contacts))
    ]
    return ca.Function("pyramids", [q, lam, *extra], [ca.vertcat(*rows)])


def frame_positions(sym: SymbolicRobot, frames: tuple[str, ...]) -> ca.Function:
    """World positions of several frames, stacked."""
    q = ca.SX.sym("q", sym.nq)
    placements = sym.placements(q)
    out = []
    for f in frames:
        frame = sym.robot.model.frames[sym.robot.frame_id(f)]
        R_j, p_j = placements[frame.parentJoint]
        out.append(p_j + R_j @ ca.DM(np.array(frame.placement.translation)))
    return ca.Function("positions", [q], [ca.vertcat(*out)])


def frame_offsets(sym: SymbolicRobot, frames: tuple[str, ...]) -> ca.Function:
    """World positions of several frames, stacked, less the second input ``target``."""
    positions = frame_positions(sym, frames)
    q, target = ca.SX.sym("q", sym.nq), ca.SX.sym("target", 3 * len(frames))
    return ca.Function("offsets", [q, target], [positions(q) - target])


def constrain_friction(
    c: Context, stance: tuple[str, ...], ks: list[int], lam: ca.MX, normals: np.ndarray
) -> None:
    """Stance forces of the intervals ``ks`` inside their pyramids."""
    if stance:
        build = lambda: contact_constraints(c.sym, stance, None, None)  # noqa: E731
        pyr = c.functions.get("pyramids", {"stance": stance}, build, constants=2)
        name = f"friction {'+'.join(stance)}"
        c.b.constrain_mapped(name, pyr, (c.Q[:, ks], lam), -np.inf, 0.0, knots=ks,
                             constants=contact_constants(normals, c.mu))  # fmt: skip


def constrain_feet(c: Context, feet0: np.ndarray, footholds: ca.MX | None) -> None:
    """Stance feet at their footholds (fixed, or the ``footholds`` variables), swing clearance."""
    robot, task, M, F = c.robot, c.task, c.task.knots, footholds
    contacts = robot.spec.contact_frames
    foot_knots = range(0 if F is not None else 1, M - 1)
    for stance, ks in stance_groups(foot_knots, c.stance_of).items():
        if not stance:
            continue
        if F is None:
            target = np.concatenate([feet0[contacts.index(f)] for f in stance])
            offsets = c.functions.get("stance_feet", {"stance": stance},
                                      lambda s=stance: frame_offsets(c.sym, s), constants=1)  # fmt: skip
            c.b.constrain_mapped("stance feet", offsets, (c.Q[:, ks],), 0.0, 0.0, knots=ks, constants=target)
            continue
        pos = frame_positions(c.sym, stance).map(len(ks))(c.Q[:, ks])
        rows = []
        for i, foot in enumerate(stance):
            ci = contacts.index(foot)
            rows += [pos[3 * i, :] - F[0, ci], pos[3 * i + 1, :] - F[1, ci], pos[3 * i + 2, :] - feet0[ci, 2]]
        c.b.constrain("stance feet", ca.vertcat(*rows), 0.0, 0.0, knots=ks)
    for foot, _ in task.swing:
        lifted = frame_positions(c.sym, (foot,))(c.Q[:, M - 2]) - feet0[contacts.index(foot)]
        c.b.constrain(
            f"swing clearance {foot}",
            ca.dot(ca.DM(task.normal()), lifted),
            task.swing_clearance,
            np.inf,
            knots=(M - 2,),
            point=True,
        )
    if F is not None:
        c.b.constrain("base quaternion norm", ca.sumsqr(c.Q[3:7, 0]), 1.0, 1.0, knots=(0,), point=True)
