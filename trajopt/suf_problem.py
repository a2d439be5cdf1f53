"""The affine-SUF second-order-cone program of one state (SPEC §3.1), built, not solved.

Variables ``x = [ρ, vec(K̄_λ)]`` with ``K̄_λ[k, j] = x[1 + j·3n_c + k]`` (column j is the
response to the disturbance direction j). Clarabel form ``Ax + s = b, s ∈ K``, minimise ``-ρ``.
Cones, in order:

1. zero cone: base rows ``J_s,bᵀ K̄_λ + ρ J_e,bᵀ = 0`` (18 rows, floating base only), then
   limb-lock rows ``K̄_λ,c = 0`` and ``K̄_τ[i, :] = 0``;
2. ``ρ ≥ 0``;
3. one 4-D SOC per free joint: ``(slack_i, K̄_τ[i, :])``;
4. one 4-D SOC per pyramid face of each free contact: ``(-a·λ_c, aᵀK̄_λ,c)``.
"""

from __future__ import annotations

from dataclasses import dataclass

import clarabel
import numpy as np

from trajopt.friction import FACE_NAMES


@dataclass(frozen=True)
class SufStructure:
    """What fixes the shape of the program: sizes, locks and the name of every SOC."""

    n_base: int
    n_contacts: int
    n_joints: int
    locked_contacts: tuple[int, ...]
    locked_joints: tuple[int, ...]
    soc_names: tuple[str, ...]
    soc_kinds: tuple[str, ...]

    @property
    def free_joints(self) -> np.ndarray:
        """Joints that keep their torque cone."""
        return np.setdiff1d(np.arange(self.n_joints), self.locked_joints)

    @property
    def free_contacts(self) -> np.ndarray:
        """Contacts that keep their pyramid cones."""
        return np.setdiff1d(np.arange(self.n_contacts), self.locked_contacts)

    @property
    def n_x(self) -> int:
        """Number of decision variables."""
        return 1 + 9 * self.n_contacts

    @property
    def n_zero(self) -> int:
        """Rows of the zero cone."""
        return 3 * self.n_base + 9 * len(self.locked_contacts) + 3 * len(self.locked_joints)

    @property
    def n_rows(self) -> int:
        """Rows of ``A``."""
        return self.n_zero + 1 + 4 * len(self.soc_names)

    def cones(self) -> list:
        """Clarabel cone list."""
        cones = [clarabel.ZeroConeT(self.n_zero)] if self.n_zero else []
        cones.append(clarabel.NonnegativeConeT(1))
        cones += [clarabel.SecondOrderConeT(4)] * len(self.soc_names)
        return cones

    def objective(self) -> np.ndarray:
        """Linear cost: minimise ``-ρ``."""
        q = np.zeros(self.n_x)
        q[0] = -1.0
        return q


def make_structure(
    n_base: int,
    contacts: tuple[str, ...],
    joint_names: tuple[str, ...],
    locked_contacts: tuple[int, ...] = (),
    locked_joints: tuple[int, ...] = (),
) -> SufStructure:
    """Structure of the program for a contact set and a limb lock."""
    nj = len(joint_names)
    free_j = [i for i in range(nj) if i not in locked_joints]
    free_c = [c for c in range(len(contacts)) if c not in locked_contacts]
    names = [f"torque {joint_names[i]}" for i in free_j]
    names += [f"friction {contacts[c]} {face}" for c in free_c for face in FACE_NAMES]
    kinds = ["torque"] * len(free_j) + ["friction"] * (5 * len(free_c))
    return SufStructure(
        n_base, len(contacts), nj, tuple(locked_contacts), tuple(locked_joints),
        tuple(names), tuple(kinds),
    )


def assemble_matrix(s: SufStructure, J_s: np.ndarray, J_e: np.ndarray, pyramids: np.ndarray) -> np.ndarray:
    """Dense ``A`` of the program; ``pyramids`` is (n_c, 5, 3) rows of SPEC §2."""
    m, nb = 3 * s.n_contacts, s.n_base
    Jsb, Jsj = J_s[:, :nb], J_s[:, nb:]
    Jeb, Jej = J_e[:, :nb], J_e[:, nb:]
    A = np.zeros((s.n_rows, s.n_x))
    col = [slice(1 + j * m, 1 + (j + 1) * m) for j in range(3)]
    row = 0
    for j in range(3):  # base rows, direction j
        A[row : row + nb, col[j]] = Jsb.T
        A[row : row + nb, 0] = Jeb[j]
        row += nb
    for c in s.locked_contacts:
        for j in range(3):
            A[row + np.arange(3), 1 + j * m + 3 * c + np.arange(3)] = 1.0
            row += 3
    for i in s.locked_joints:
        for j in range(3):
            A[row, col[j]] = Jsj[:, i]
            A[row, 0] = Jej[j, i]
            row += 1
    A[row, 0] = -1.0  # ρ ≥ 0
    row += 1
    free_j = s.free_joints
    for j in range(3):  # K̄_τ[i, j] = -(Jsj[:, i]·K̄_λ[:, j] + ρ Jej[j, i]);  s = -A x
        r = row + 4 * np.arange(len(free_j)) + 1 + j
        A[r, col[j]] = Jsj[:, free_j].T
        A[r, 0] = Jej[j, free_j]
    row += 4 * len(free_j)
    for c in s.free_contacts:
        for a in pyramids[c]:
            for j in range(3):
                A[row + 1 + j, 1 + j * m + 3 * c + np.arange(3)] = -a
            row += 4
    assert row == s.n_rows
    return A


def assemble_rhs(s: SufStructure, slack: np.ndarray, pyramids: np.ndarray, lam: np.ndarray) -> np.ndarray:
    """``b``: torque slacks and pyramid margins ``-a·λ_c`` in the first row of each SOC."""
    b = np.zeros(s.n_rows)
    first = s.n_zero + 1 + 4 * np.arange(len(s.soc_names))
    margins = [-(pyramids[c] @ lam[3 * c : 3 * c + 3]) for c in s.free_contacts]
    b[first] = np.concatenate([slack[s.free_joints], *margins])
    return b


def structural_jacobians(s: SufStructure, contact_limbs, frame_limb) -> tuple[np.ndarray, np.ndarray]:
    """0/1 masks of the possible non-zeros of ``J_s`` and ``J_e``: base columns, chain joints."""
    nv = s.n_base + s.n_joints
    J_s = np.zeros((3 * s.n_contacts, nv), dtype=bool)
    J_s[:, : s.n_base] = True
    for c, limb in enumerate(contact_limbs):
        J_s[3 * c : 3 * c + 3, s.n_base + np.array(limb, dtype=int)] = True
    J_e = np.zeros((3, nv), dtype=bool)
    J_e[:, : s.n_base] = True
    J_e[:, s.n_base + np.array(frame_limb, dtype=int)] = True
    return J_s, J_e


@dataclass(frozen=True)
class CompiledSuf:
    """Sparse pattern of ``A`` and a gather map from the inputs to its CSC values.

    ``A.data = sign * src[index]`` with ``src = [1, vec(J_s), vec(J_e), vec(pyramids)]``;
    the map is found by assembling :func:`assemble_matrix` once with labelled inputs.
    """

    structure: SufStructure
    J_s_mask: np.ndarray
    J_e_mask: np.ndarray
    rows: np.ndarray
    indptr: np.ndarray
    index: np.ndarray
    sign: np.ndarray

    @property
    def shape(self) -> tuple[int, int]:
        """Shape of ``A``."""
        return self.structure.n_rows, self.structure.n_x

    def matrix_data(self, J_s: np.ndarray, J_e: np.ndarray, pyramids: np.ndarray) -> np.ndarray:
        """CSC values of ``A`` for these inputs (checks that they fit the pattern)."""
        if np.any(J_s[~self.J_s_mask]) or np.any(J_e[~self.J_e_mask]):
            raise ValueError("Jacobian has non-zeros outside the kinematic-chain pattern")
        src = np.concatenate([[1.0], J_s.ravel(), J_e.ravel(), pyramids.ravel()])
        return self.sign * src[self.index]


def compile_structure(s: SufStructure, contact_limbs, frame_limb) -> CompiledSuf:
    """Pattern and gather map of ``A`` for a structure and the robot's kinematic chains."""
    J_s_mask, J_e_mask = structural_jacobians(s, contact_limbs, frame_limb)
    n_s, n_e = J_s_mask.size, J_e_mask.size
    labels = np.arange(2, 2 + n_s + n_e + 15 * s.n_contacts, dtype=float)
    J_s = labels[:n_s].reshape(J_s_mask.shape) * J_s_mask
    J_e = labels[n_s : n_s + n_e].reshape(J_e_mask.shape) * J_e_mask
    pyramids = labels[n_s + n_e :].reshape(s.n_contacts, 5, 3)
    labelled = assemble_matrix(s, J_s, J_e, pyramids)
    cols, rows = np.nonzero(labelled.T)  # column-major = CSC order
    values = labelled[rows, cols]
    indptr = np.concatenate([[0], np.cumsum(np.bincount(cols, minlength=s.n_x))])
    return CompiledSuf(
        s, J_s_mask, J_e_mask, rows, indptr,
        (np.abs(values) - 1).astype(int), np.sign(values),
    )
