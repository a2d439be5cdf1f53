"""Reinforcement learning with the SUF as reward; importing this registers ``suf/RobustStance-v0``."""

from gymnasium.envs.registration import register, registry

if "suf/RobustStance-v0" not in registry:
    register(id="suf/RobustStance-v0", entry_point="training.rl.env:RobustStanceEnv")
