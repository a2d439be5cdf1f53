"""Variable scaling of the NLP: IPOPT sees ``y = x / s`` (``docs/DESIGN.md`` §4.2).

IPOPT scales the objective and the constraint rows (``nlp_scaling_method``) but not the
variables, so a step mixes radians with forces of hundreds of newtons. Here each block is
divided by a typical magnitude taken from the robot: forces, ``ρ``, gains and recourses by
its weight per contact frame, torques by their limits, everything else by 1. The
substitution is exact; only the iterates IPOPT takes change.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

GRAVITY = 9.81
FORCE_BLOCKS = ("lam", "rho", "K", "recourse")
"""Blocks in newtons (or newtons per unit force), scaled by the weight per contact frame."""


def force_scale(robot) -> float:
    """The robot's weight per contact frame [N] (its whole weight on a fixed base)."""
    return robot.total_mass * GRAVITY / max(len(robot.spec.contact_frames), 1)


def variable_scales(problem) -> np.ndarray:
    """``s`` with ``x = s ⊙ y``: one positive entry per variable of ``problem``."""
    s = np.ones(problem.x.shape[0])
    robot = problem.robot
    for name, (offset, (rows, cols)) in problem.layout.items():
        if name in FORCE_BLOCKS:
            block = np.full((rows, cols), force_scale(robot))
        elif name == "tau":
            block = np.tile(np.asarray(robot.tau_max, float).reshape(-1, 1), (1, cols))
        else:
            continue
        s[offset : offset + rows * cols] = block.ravel(order="F")
    return s


def scaled_nlp(nlp: dict, extra: dict, s: np.ndarray) -> tuple[dict, dict]:
    """The NLP (and any user derivatives in ``extra``) in ``y = x / s``."""
    nx = nlp["x"].shape[0]
    y, S = ca.MX.sym("y", nx), ca.DM(s)
    F = ca.Function("fg", [nlp["x"]], [nlp["f"], nlp["g"]])
    f, g = F(S * y)
    extra = dict(extra)
    p, lf, lg = ca.MX.sym("p", 0), ca.MX.sym("lam_f"), ca.MX.sym("lam_g", g.shape[0])
    D = ca.diag(S)
    if "grad_f" in extra:
        fx, grad = extra["grad_f"](S * y, p)
        extra["grad_f"] = ca.Function("grad_f", [y, p], [fx, S * grad], ["x", "p"], ["f", "grad"])
    if "jac_g" in extra:
        gx, jac = extra["jac_g"](S * y, p)
        extra["jac_g"] = ca.Function("jac_g", [y, p], [gx, ca.mtimes(jac, D)], ["x", "p"], ["g", "jac_g_x"])
    if "hess_lag" in extra:
        H = extra["hess_lag"](S * y, p, lf, lg)
        extra["hess_lag"] = ca.Function("hess_lag", [y, p, lf, lg], [ca.mtimes(ca.mtimes(D, H), D)],
                                        ["x", "p", "lam_f", "lam_g"], ["hess"])  # fmt: skip
    return {"x": y, "f": f, "g": g}, extra
