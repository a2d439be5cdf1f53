"""The lowest layer: errors, features, network, checkpoints and the surrogate cost (``docs/DESIGN.md`` §7–8).

Imports no other layer of the package, and no torch unless a checkpoint is read or a model trained.
"""
