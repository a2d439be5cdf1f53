"""Reinforcement learning with the SUF as reward: the ``suf/RobustStance-v0`` environment."""
