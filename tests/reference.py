"""Independent reference implementations used only by the tests.

They read Pinocchio directly and re-derive DESIGN §2–3 with their own code, so that a bug
in the package's assembly does not cancel out.
"""

import cvxpy as cp
import numpy as np
import pinocchio as pin
from scipy.optimize import linprog
from scipy.spatial.transform import Rotation


def jacobians(robot, q, contacts, frame):
    model = robot.model
    data = model.createData()
    rows = []
    for name in (*contacts, frame):
        J = pin.computeFrameJacobian(model, data, q, model.getFrameId(name), pin.LOCAL_WORLD_ALIGNED)
        rows.append(J[:3])
    J_s = np.vstack(rows[:-1]) if contacts else np.zeros((0, model.nv))
    return J_s, rows[-1]


def heading(q, floating_base=True):
    """Base x-axis in the world (the package's pyramid reference), via scipy's quaternions."""
    if not floating_base:
        return np.array([1.0, 0, 0])
    return Rotation.from_quat(q[3:7]).as_matrix()[:, 0]


def pyramid(normal, mu, ref=(1.0, 0, 0)):
    n = normal / np.linalg.norm(normal)
    helper = np.asarray(ref, float)
    if np.linalg.norm(np.cross(n, helper)) < 0.1:
        helper = np.array([helper[2], helper[0], helper[1]])
    t = np.cross(np.cross(n, helper), n)
    t /= np.linalg.norm(t)
    b = np.cross(n, t)
    k = mu / np.sqrt(2)
    return np.array([t - k * n, -t - k * n, b - k * n, -b - k * n, -n])


def cvxpy_suf(robot, state, frame=None, solver=cp.CLARABEL, **solver_opts):
    """DESIGN §3.1 written with cvxpy expressions."""
    frame = frame or robot.spec.ee_frame
    J_s, J_e = jacobians(robot, state.q, state.contacts, frame)
    nb, nc = robot.n_base, len(state.contacts)
    rho = cp.Variable(nonneg=True)
    slack = robot.tau_max - np.abs(state.tau)
    if nc:
        K = cp.Variable((3 * nc, 3))
        K_tau = -(J_s[:, nb:].T @ K + rho * J_e[:, nb:].T)
        cons = [J_s[:, :nb].T @ K + rho * J_e[:, :nb].T == 0]
    else:
        K_tau = -rho * J_e.T
        cons = []
    cons += [cp.norm(K_tau[i, :]) <= slack[i] for i in range(robot.nj)]
    for c in range(nc):
        lam_c = state.lam[3 * c : 3 * c + 3]
        for a in pyramid(state.normals[c], state.mu, heading(state.q, robot.spec.floating_base)):
            cons.append(a @ lam_c + cp.norm(a @ K[3 * c : 3 * c + 3, :]) <= 0)
    problem = cp.Problem(cp.Maximize(rho), cons)
    problem.solve(solver=solver, **solver_opts)
    assert problem.status == cp.OPTIMAL, problem.status
    return float(rho.value)


def support_lp(robot, state, u, frame=None):
    """DESIGN §3.2: largest t such that the force t·u is rejectable (one LP)."""
    frame = frame or robot.spec.ee_frame
    J_s, J_e = jacobians(robot, state.q, state.contacts, frame)
    nb, nj, m = robot.n_base, robot.nj, 3 * len(state.contacts)
    nx = 1 + nj + m  # [t, dtau, dlam]
    S_T = np.vstack([np.zeros((nb, nj)), np.eye(nj)])
    A_eq = np.hstack([(J_e.T @ u)[:, None], S_T, J_s.T])
    A_ub, b_ub = [], []
    for c in range(len(state.contacts)):
        P = pyramid(state.normals[c], state.mu, heading(state.q, robot.spec.floating_base))
        block = np.zeros((5, nx))
        block[:, 1 + nj + 3 * c : 1 + nj + 3 * c + 3] = P
        A_ub.append(block)
        b_ub.append(-P @ state.lam[3 * c : 3 * c + 3])
    bounds = [(0, None)] + [(-hi - t, hi - t) for hi, t in zip(robot.tau_max, state.tau)] + [(None, None)] * m
    cost = np.zeros(nx)
    cost[0] = -1.0
    res = linprog(
        cost,
        A_ub=np.vstack(A_ub) if A_ub else None,
        b_ub=np.concatenate(b_ub) if b_ub else None,
        A_eq=A_eq,
        b_eq=np.zeros(robot.model.nv),
        bounds=bounds,
        method="highs",
        options={"primal_feasibility_tolerance": 1e-10, "dual_feasibility_tolerance": 1e-10},
    )
    if res.status == 3:  # unbounded along u
        return np.inf
    assert res.status == 0, res.message
    return float(res.x[0])


def sphere_directions(n):
    """``n`` near-uniform unit directions (a Fibonacci sphere, written here independently)."""
    k = np.arange(n) + 0.5
    z = 1 - 2 * k / n
    phi = np.pi * (1 + np.sqrt(5)) * k
    r = np.sqrt(1 - z * z)
    return np.column_stack([r * np.cos(phi), r * np.sin(phi), z])


def sampled_rho_star(robot, state, directions=200):
    """``min_u h_F(u)`` over sampled directions: an upper estimate of ρ* (DESIGN §3.2) by brute force."""
    return min(support_lp(robot, state, u) for u in sphere_directions(directions))


def cvxpy_best_force_suf(robot, q, contacts, mu, normals, frame=None):
    """The best-force SUF written with cvxpy: §3.1 with λ free in static equilibrium (own gravity)."""
    frame = frame or robot.spec.ee_frame
    model = robot.model
    g = pin.computeGeneralizedGravity(model, model.createData(), q)
    J_s, J_e = jacobians(robot, q, contacts, frame)
    nb, nc = robot.n_base, len(contacts)
    rho, lam, K = cp.Variable(nonneg=True), cp.Variable(3 * nc), cp.Variable((3 * nc, 3))
    tau = g[nb:] - J_s[:, nb:].T @ lam
    K_tau = -(J_s[:, nb:].T @ K + rho * J_e[:, nb:].T)
    cons = [J_s[:, :nb].T @ lam == g[:nb], J_s[:, :nb].T @ K + rho * J_e[:, :nb].T == 0]
    for i in range(robot.nj):
        cons += [
            cp.norm(K_tau[i, :]) <= robot.tau_max[i] - tau[i],
            cp.norm(K_tau[i, :]) <= robot.tau_max[i] + tau[i],
        ]
    for c in range(nc):
        for a in pyramid(normals[c], mu, heading(q, robot.spec.floating_base)):
            cons.append(a @ lam[3 * c : 3 * c + 3] + cp.norm(a @ K[3 * c : 3 * c + 3, :]) <= 0)
    problem = cp.Problem(cp.Maximize(rho), cons)
    problem.solve(solver=cp.CLARABEL)
    assert problem.status == cp.OPTIMAL, problem.status
    return float(rho.value)


def sign_violation(config, weights) -> float:
    """Largest violation by ``weights`` of the signs :func:`weight_signs` allows (0: concave as set)."""
    from surrogate.network.arrays import weight_signs

    worst = 0.0
    for W, S in zip(weights, weight_signs(config), strict=True):
        W = np.asarray(W, float)
        worst = max(worst, float(np.max(np.abs(W[S == 0]), initial=0.0)),
                    float(np.max(-W[S > 0], initial=0.0)), float(np.max(W[S < 0], initial=0.0)))  # fmt: skip
    return worst
