"""The robot model (``docs/DESIGN.md`` §1–2).

Specs, states, Pinocchio kinematics, friction, equilibrium, random stances, the stance ↔
all-contacts map, and the symbolic (CasADi) twin of the dynamics.
"""
