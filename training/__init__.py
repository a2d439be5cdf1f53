"""Training layer: surrogate training, the benchmarks, the ``suf`` CLI and the RL environment.

Importing it imports neither torch nor gymnasium; ``import training.rl`` registers
``suf/RobustStance-v0`` with gymnasium (or ``gymnasium.make("training.rl:suf/RobustStance-v0")``).
"""
