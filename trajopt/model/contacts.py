"""The one map between a stance (the feet in contact) and all of a robot's contact frames.

Stored arrays (trajectories, dataset rows, the NLP's force variables) cover every contact
frame, with zeros for a swinging foot; a :class:`~trajopt.model.state.StanceState` covers
the stance only (``docs/DESIGN.md`` §1). These functions convert between the two.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from trajopt.model.state import StanceState


def stance_rows(all_contacts: tuple[str, ...], stance: tuple[str, ...], per_contact: int = 3) -> list[int]:
    """Indices, in an all-contacts stacked vector, of the entries that belong to ``stance``."""
    return [per_contact * all_contacts.index(c) + r for c in stance for r in range(per_contact)]


def stance_mask(all_contacts: tuple[str, ...], stance: tuple[str, ...]) -> np.ndarray:
    """(n_c,) booleans: which contact frames are in stance."""
    return np.array([c in stance for c in all_contacts], dtype=bool)


def stance_of_mask(all_contacts: tuple[str, ...], mask) -> tuple[str, ...]:
    """The stance named by a mask over every contact frame (the inverse of :func:`stance_mask`)."""
    return tuple(c for c, m in zip(all_contacts, mask, strict=True) if m)


def scatter_forces(all_contacts: tuple[str, ...], stance: tuple[str, ...], lam: np.ndarray) -> np.ndarray:
    """(3 n_c,) all-contacts forces from the stance's forces; zeros for the other feet."""
    full = np.zeros(3 * len(all_contacts))
    full[stance_rows(all_contacts, stance)] = np.asarray(lam, float)
    return full


def gather_forces(all_contacts: tuple[str, ...], stance: tuple[str, ...], lam_all: np.ndarray) -> np.ndarray:
    """(3 n_stance,) the stance's forces out of an all-contacts vector."""
    return np.asarray(lam_all, float)[stance_rows(all_contacts, stance)]


@dataclass(frozen=True)
class AllContacts:
    """A state's forces, stance flags and normals over every contact frame (the stored layout)."""

    lam: np.ndarray
    """(3 n_c,) world-frame forces; 0 for a swinging foot."""
    mask: np.ndarray
    """(n_c,) True where the foot is in stance."""
    normals: np.ndarray
    """(n_c, 3) unit normals; a swinging foot gets the ground normal of the first stance foot."""

    @classmethod
    def of_state(cls, all_contacts: tuple[str, ...], state: StanceState) -> AllContacts:
        """The all-contacts layout of a stance state."""
        normals = np.tile([0.0, 0.0, 1.0], (len(all_contacts), 1))
        if state.contacts:  # lifted feet get the ground's normal
            normals[:] = state.normals[0]
        for i, c in enumerate(state.contacts):
            normals[all_contacts.index(c)] = state.normals[i]
        return cls(scatter_forces(all_contacts, state.contacts, state.lam),
                   stance_mask(all_contacts, state.contacts), normals)  # fmt: skip

    def stance(self, all_contacts: tuple[str, ...]) -> tuple[str, ...]:
        """The feet in stance."""
        return stance_of_mask(all_contacts, self.mask)

    def stance_normals(self, all_contacts: tuple[str, ...]) -> np.ndarray:
        """(n_stance, 3) normals of the stance feet."""
        return self.normals[self.mask].reshape(-1, 3)

    def stance_forces(self, all_contacts: tuple[str, ...]) -> np.ndarray:
        """(3 n_stance,) forces of the stance feet."""
        return gather_forces(all_contacts, self.stance(all_contacts), self.lam)
