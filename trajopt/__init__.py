"""Robots and the exact SUF of a state, and trajectory optimisation (``docs/DESIGN.md`` §1–5).

Subpackages: :mod:`trajopt.model` (the robot), :mod:`trajopt.suf` (the SUF of one state),
:mod:`trajopt.metrics` (the chapter-3 metrics), :mod:`trajopt.measures` (every measure of a state
by name: the registry the judge, datagen and training read), :mod:`trajopt.transcription`
(planning), :mod:`trajopt.reports` (what a user reads).
Data flows one way: ``surrogate`` ← ``trajopt`` ← ``datagen`` ← ``training``.
"""

__version__ = "0.1.0"
