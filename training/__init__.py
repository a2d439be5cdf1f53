"""Training layer: surrogate training, the benchmarks, the ``suf`` CLI and the RL environment.

Importing it imports neither torch nor gymnasium; ``import training.rl_environment`` registers
``suf/RobustStance-v1`` with gymnasium (or ``gymnasium.make("training.rl_environment:suf/RobustStance-v1")``).
"""
