"""Every default shared by more than one place, defined once (read, never changed, by all layers)."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Defaults:
    """Package-wide defaults; each command and config reads its value from :data:`DEFAULTS`."""

    rho_star_tol: float = 0.05
    """[N] Certified gap ``upper − lower`` at which the true SUF ρ* stops (``docs/DESIGN.md`` §3.2)."""
    rho_star_max_lps: int = 200
    """Radial LPs after which ρ* stops with status ``max_lps`` (bounds still valid)."""
    plan_max_iter: int = 3000
    """IPOPT iteration limit of one solve of ``suf plan`` and the benchmarks."""
    datagen_max_iter: int = 1500
    """IPOPT iteration limit of one solve of ``suf datagen --source plans``."""
    compare_knots: int = 21
    """Knots of the held-out instances of ``suf bench compare``."""
    compare_instances: int = 3
    """Held-out instances per task of ``suf bench compare``."""


DEFAULTS = Defaults()
