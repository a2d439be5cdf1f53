"""The NLP ``nlpsol`` receives for a :class:`~trajopt.transcription.problem.TrajOptProblem`.

With per-knot functions (``compiled`` or ``virtual-machine``), the NLP and its derivatives
are assembled from them (:mod:`trajopt.transcription.knots.assembly`); ``expanded`` hands
``nlpsol`` the whole expression graph to expand and differentiate (``docs/DESIGN.md`` §4.3).
"""

from __future__ import annotations

from trajopt.transcription.knots.assembly import knot_nlp
from trajopt.transcription.objectives import get_objective


def nlp_of(problem) -> tuple[dict, dict]:
    """The NLP dict and the ``nlpsol`` options that go with it."""
    objective = get_objective(problem.objective)
    if problem.functions is None or problem.functions.evaluation == "expanded":
        custom = objective.solver_setup(problem)
        return custom if custom is not None else ({"x": problem.x, "f": problem.f, "g": problem.g}, {})
    f_rest, term = objective.knot_cost(problem)
    return knot_nlp(problem.x, f_rest, problem.remainder_rows, problem.remainder, problem.mapped,
                    problem.g.shape[0], term, problem.functions.current)  # fmt: skip
