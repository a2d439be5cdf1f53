"""Direct transcription (``docs/DESIGN.md`` §4).

Tasks, the problem builder, constraint families, the objective registry, initial guesses,
solving, the trajectory value, validation and judging.
"""
