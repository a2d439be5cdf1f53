"""Direct transcription (``docs/DESIGN.md`` §4).

Tasks, the problem builder, constraint families, the objective registry, initial guesses,
one solve, the warm-start chain (``chain.plan``), the trajectory value, validation and judging.
"""
