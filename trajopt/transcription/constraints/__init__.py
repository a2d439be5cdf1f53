"""Constraint families of the transcription (``docs/DESIGN.md`` §4), one module each.

Each module holds named SX ``casadi.Function`` factories of one knot's variables and the
adder that maps them over the knots of a :class:`~trajopt.transcription.builder.Context`.
"""
