"""The affine-SUF second-order-cone program of one state (DESIGN §3.1), built, not solved.

Variables ``x = [ρ, vec(K̄_λ)]`` with ``K̄_λ[k, j] = x[1 + j·3n_c + k]`` (column j is the
response to the disturbance direction j). Clarabel form ``Ax + s = b, s ∈ K``, minimise ``-ρ``.

Two exact simplifications of DESIGN §3.1 keep the program small (the tests compare it with
the literal form written in cvxpy):

* a joint on no contact chain has ``K̄_τ[i, :] = −ρ J_e[:, i]``, so its cone is the linear
  row ``ρ ‖J_e[:, i]‖ ≤ slack_i`` (or nothing, if it is not on the frame's chain either);
* the unilateral row ``−n`` of a pyramid is implied by its ``±t`` faces (their sum is
  ``−√2 μ n``), so only the four side faces get cones.

Cones, in order:

1. zero cone: base rows ``J_s,bᵀ K̄_λ + ρ J_e,bᵀ = 0`` (18 rows, floating base only), then
   rows fixed to zero, ``K̄_λ,c = 0`` and ``K̄_τ[i, :] = 0`` (a limb lock, an unloaded foot or
   a joint at its limit), then ``aᵀK̄_λ,c = 0`` for pinned faces;
2. nonnegative: ``ρ ≥ 0``, then ``slack_i − ρ ‖J_e[:, i]‖ ≥ 0`` per linear joint;
3. one 4-D SOC per free contact-chain joint: ``(slack_i, K̄_τ[i, :])``;
4. one 4-D SOC per free side face of each free contact: ``(−a·λ_c, aᵀK̄_λ,c)``.

A cone whose margin is zero, ``‖·‖ ≤ 0``, has no interior and stalls interior-point
solvers; such cones are written as the equalities they imply (see ``suf.PIN_TOL``).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import clarabel
import numpy as np

from trajopt.model.friction import FACE_NAMES

SIDE_FACES = 4
"""Faces ``+t, −t, +b, −b`` of DESIGN §2 (rows 0–3 of a pyramid)."""


@dataclass(frozen=True)
class SufStructure:
    """What fixes the shape of the program: sizes, joint classes, locks and names."""

    n_base: int
    n_contacts: int
    n_joints: int
    soc_joints: tuple[int, ...]
    """Free joints on a contact chain: one SOC each."""
    linear_joints: tuple[int, ...]
    """Joints on the frame's chain only: one linear row each."""
    locked_contacts: tuple[int, ...]
    """Contacts with ``K̄_λ,c = 0``."""
    locked_joints: tuple[int, ...]
    """Joints with ``K̄_τ[i, :] = 0``."""
    joint_names: tuple[str, ...]
    contact_names: tuple[str, ...]
    pinned_faces: tuple[tuple[int, int], ...] = ()
    """``(contact, face)`` pairs with ``aᵀK̄_λ,c = 0``."""

    @property
    def free_contacts(self) -> tuple[int, ...]:
        """Contacts that keep their pyramid cones."""
        return tuple(c for c in range(self.n_contacts) if c not in self.locked_contacts)

    @cached_property
    def free_faces(self) -> tuple[tuple[int, int], ...]:
        """``(contact, face)`` pairs with a cone."""
        return tuple(
            (c, k) for c in self.free_contacts for k in range(SIDE_FACES) if (c, k) not in self.pinned_faces
        )

    @property
    def n_x(self) -> int:
        """Number of decision variables."""
        return 1 + 9 * self.n_contacts

    @property
    def n_zero(self) -> int:
        """Rows of the zero cone."""
        fixed = 9 * len(self.locked_contacts) + 3 * len(self.locked_joints) + 3 * len(self.pinned_faces)
        return 3 * self.n_base + fixed

    @property
    def n_nonneg(self) -> int:
        """Rows of the nonnegative cone."""
        return 1 + len(self.linear_joints)

    @property
    def n_soc(self) -> int:
        """Number of 4-D second-order cones."""
        return len(self.soc_joints) + len(self.free_faces)

    @property
    def n_rows(self) -> int:
        """Rows of ``A``."""
        return self.n_zero + self.n_nonneg + 4 * self.n_soc

    @cached_property
    def soc_names(self) -> tuple[str, ...]:
        """Name of the constraint behind each SOC."""
        names = [f"torque {self.joint_names[i]}" for i in self.soc_joints]
        names += [f"friction {self.contact_names[c]} {FACE_NAMES[k]}" for c, k in self.free_faces]
        return tuple(names)

    def cones(self) -> list:
        """Clarabel cone list."""
        cones = [clarabel.ZeroConeT(self.n_zero)] if self.n_zero else []
        cones.append(clarabel.NonnegativeConeT(self.n_nonneg))
        return cones + [clarabel.SecondOrderConeT(4)] * self.n_soc

    def objective(self) -> np.ndarray:
        """Linear cost: minimise ``-ρ``."""
        q = np.zeros(self.n_x)
        q[0] = -1.0
        return q


def make_structure(
    n_base: int,
    contacts: tuple[str, ...],
    joint_names: tuple[str, ...],
    contact_limbs: list[tuple[int, ...]],
    frame_limb: tuple[int, ...],
    locked_contacts: tuple[int, ...] = (),
    locked_joints: tuple[int, ...] = (),
    pinned_faces: tuple[tuple[int, int], ...] = (),
) -> SufStructure:
    """Structure of the program for a contact set, the chains of its limbs and fixed rows."""
    on_contact = {i for limb in contact_limbs for i in limb}
    locked_joints = tuple(sorted(i for i in set(locked_joints) if i in on_contact))
    soc = tuple(i for i in range(len(joint_names)) if i in on_contact and i not in locked_joints)
    linear = tuple(i for i in frame_limb if i not in on_contact)
    pinned = tuple(sorted((c, k) for c, k in set(pinned_faces) if c not in locked_contacts))
    return SufStructure(
        n_base, len(contacts), len(joint_names), soc, tuple(sorted(linear)),
        tuple(sorted(locked_contacts)), locked_joints, tuple(joint_names), tuple(contacts), pinned,
    )  # fmt: skip


def frame_column_norms(s: SufStructure, J_e: np.ndarray) -> np.ndarray:
    """``‖J_e[:, i]‖`` of each linear joint."""
    return np.linalg.norm(J_e[:, s.n_base + np.array(s.linear_joints, dtype=int)], axis=0)


def assemble_matrix(
    s: SufStructure, J_s: np.ndarray, J_e: np.ndarray, pyramids: np.ndarray, e_norms=None
) -> np.ndarray:
    """Dense ``A`` of the program; ``pyramids`` is (n_c, 5, 3) rows of DESIGN §2."""
    m, nb = 3 * s.n_contacts, s.n_base
    Jsb, Jsj = J_s[:, :nb], J_s[:, nb:]
    Jeb, Jej = J_e[:, :nb], J_e[:, nb:]
    e_norms = frame_column_norms(s, J_e) if e_norms is None else e_norms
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
    for c, k in s.pinned_faces:
        for j in range(3):
            A[row, 1 + j * m + 3 * c + np.arange(3)] = pyramids[c, k]
            row += 1
    A[row, 0] = -1.0  # ρ ≥ 0
    A[row + 1 : row + s.n_nonneg, 0] = e_norms  # slack_i − ρ‖J_e,i‖ ≥ 0
    row += s.n_nonneg
    joints = np.array(s.soc_joints, dtype=int)
    for j in range(3):  # K̄_τ[i, j] = −(Jsj[:, i]·K̄_λ[:, j] + ρ Jej[j, i]);  s = −A x
        r = row + 4 * np.arange(len(joints)) + 1 + j
        A[r, col[j]] = Jsj[:, joints].T
        A[r, 0] = Jej[j, joints]
    row += 4 * len(joints)
    for c, k in s.free_faces:
        for j in range(3):
            A[row + 1 + j, 1 + j * m + 3 * c + np.arange(3)] = -pyramids[c, k]
        row += 4
    assert row == s.n_rows
    return A


def face_margins(pyramids: np.ndarray, lam: np.ndarray) -> np.ndarray:
    """(n_c, 5) margins ``−a·λ_c`` of every pyramid row; negative means violated."""
    return -np.einsum("cfk,ck->cf", pyramids, lam.reshape(-1, 3))


def assemble_rhs(s: SufStructure, slack: np.ndarray, margins: np.ndarray) -> np.ndarray:
    """``b``: torque slacks and the face margins of :func:`face_margins`."""
    b = np.zeros(s.n_rows)
    b[s.n_zero + 1 : s.n_zero + s.n_nonneg] = slack[list(s.linear_joints)]
    first = s.n_zero + s.n_nonneg + 4 * np.arange(s.n_soc)
    faces = np.array(s.free_faces, dtype=int).reshape(-1, 2)
    b[first] = np.concatenate([slack[list(s.soc_joints)], margins[faces[:, 0], faces[:, 1]]])
    return b


def structural_jacobians(s: SufStructure, contact_limbs, frame_limb) -> tuple[np.ndarray, np.ndarray]:
    """Masks of the possible non-zeros of ``J_s`` and ``J_e``: base columns and chain joints."""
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

    ``A.data = sign * src[index]`` with ``src = [1, vec(J_s), vec(J_e), vec(pyramids),
    ‖J_e,i‖]``; the map is found by assembling :func:`assemble_matrix` once with labels.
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
        norms = frame_column_norms(self.structure, J_e)
        src = np.concatenate([[1.0], J_s.ravel(), J_e.ravel(), pyramids.ravel(), norms])
        return self.sign * src[self.index]


def compile_structure(s: SufStructure, contact_limbs, frame_limb) -> CompiledSuf:
    """Pattern and gather map of ``A`` for a structure and the robot's kinematic chains."""
    J_s_mask, J_e_mask = structural_jacobians(s, contact_limbs, frame_limb)
    sizes = np.cumsum([J_s_mask.size, J_e_mask.size, 15 * s.n_contacts, len(s.linear_joints)])
    labels = np.arange(2, 2 + sizes[-1], dtype=float)  # label 1 is the constant 1.0
    J_s = labels[: sizes[0]].reshape(J_s_mask.shape) * J_s_mask
    J_e = labels[sizes[0] : sizes[1]].reshape(J_e_mask.shape) * J_e_mask
    pyramids = labels[sizes[1] : sizes[2]].reshape(s.n_contacts, 5, 3)
    labelled = assemble_matrix(s, J_s, J_e, pyramids, labels[sizes[2] :])
    cols, rows = np.nonzero(labelled.T)  # column-major = CSC order
    values = labelled[rows, cols]
    indptr = np.concatenate([[0], np.cumsum(np.bincount(cols, minlength=s.n_x))])
    return CompiledSuf(s, J_s_mask, J_e_mask, rows, indptr, (np.abs(values) - 1).astype(int), np.sign(values))
