"""The accuracy each kind of solver output is certified to (docs/TESTING.md, "Accuracy each assertion
relies on"). Tests compare solver outputs at these, never at round-off: another CPU or BLAS takes
another iterate path and stops elsewhere inside the same tolerance."""

from trajopt.model.conic import default_settings
from trajopt.suf.certify import GAP_TOL
from trajopt.transcription.solve import SolveOptions

CLARABEL_GAP_RTOL = default_settings().reduced_tol_gap_rel
"""5e-5: the relative duality gap of Clarabel's ``AlmostSolved``, the loosest answer the package accepts
(``Solved`` is 1e-8). Each answer is within its gap of the optimum."""
SUF_RTOL = GAP_TOL
"""1e-4: an affine SUF reported ``solved`` is within a relative gap of 1e-4 of the optimum (``classify``)."""
TWO_SUF_RTOL = 2 * SUF_RTOL
"""Two SUF solves of one program (kept and fresh solvers, a moved stance, cvxpy's program) agree to this."""
IPOPT_TOL = SolveOptions().tol
"""1e-6: IPOPT's overall (scaled) optimality tolerance of every plan; costs of two solves that stop at
one optimum agree to this relative."""
