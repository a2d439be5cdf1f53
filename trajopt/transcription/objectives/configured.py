"""An objective as a plan uses it: its registered name and its own settings, checked once.

A :class:`ConfiguredObjective` is built once (by the CLI, a benchmark, datagen) and handed to
:func:`~trajopt.transcription.chain.plan` and
:func:`~trajopt.transcription.problem.build_problem`; the earlier solves of a chain are
configured plainly (:meth:`ConfiguredObjective.plain`). Only an objective that plans with a
checkpoint carries a surrogate and its form.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from surrogate.errors import InvalidTask
from trajopt.transcription.objectives import get_objective
from trajopt.transcription.objectives.base import Objective

SURROGATE_FORMS = ("reduced", "lifted")
"""How a learned cost enters the NLP (``docs/DESIGN.md`` §6): reduced is the default."""


@dataclass(frozen=True)
class ConfiguredObjective:
    """A registered objective with its ``options``, and for a checkpoint objective its surrogate and form.

    ``options``: the objective's own settings (keys of its ``option_names``, for example
    ``{"directions": 42}``); ``surrogate``: the :class:`~surrogate.cost.SurrogateCost` an
    objective that needs a checkpoint plans with (planning overrides applied); ``form``: how
    that learned cost enters the NLP, one of :data:`SURROGATE_FORMS`. A setting the objective
    does not read raises :class:`~surrogate.errors.InvalidTask`.
    """

    name: str
    options: dict = field(default_factory=dict)
    surrogate: object = field(default=None, repr=False)
    form: str = "reduced"

    def __post_init__(self) -> None:
        obj = get_objective(self.name)
        object.__setattr__(self, "options", dict(self.options))
        unknown = sorted(set(self.options) - set(obj.option_names))
        if unknown:
            raise InvalidTask(f"the {obj.name} objective takes no option {', '.join(unknown)}"
                              f" (it takes: {', '.join(obj.option_names) or 'none'})")  # fmt: skip
        if obj.needs_checkpoint != (self.surrogate is not None):
            raise InvalidTask(f"the {obj.name} objective needs a surrogate (--checkpoint)"
                              if obj.needs_checkpoint else
                              f"the {obj.name} objective takes no surrogate")  # fmt: skip
        if self.form not in SURROGATE_FORMS:
            raise InvalidTask(f"surrogate form must be one of {SURROGATE_FORMS}, got {self.form!r}")

    @classmethod
    def plain(cls, objective: str | ConfiguredObjective) -> ConfiguredObjective:
        """``objective`` as it is when already configured, else the name with no settings."""
        return objective if isinstance(objective, ConfiguredObjective) else cls(objective)

    @property
    def objective(self) -> Objective:
        """The registered :class:`~trajopt.transcription.objectives.base.Objective`."""
        return get_objective(self.name)
