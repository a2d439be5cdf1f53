"""The robot model (``docs/DESIGN.md`` §1–2).

Specs, states, Pinocchio kinematics, friction, equilibrium, random stances, the stance ↔
all-contacts map, the symbolic (CasADi) twin of the dynamics, and the Clarabel wrapper
(:mod:`~trajopt.model.conic`) that the equilibrium and the SUF programs solve with.
"""
