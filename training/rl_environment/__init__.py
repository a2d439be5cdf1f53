"""Reinforcement learning with the SUF as reward; importing this registers ``suf/RobustStance-v1``."""

from gymnasium.envs.registration import register, registry

if "suf/RobustStance-v1" not in registry:
    register(id="suf/RobustStance-v1", entry_point="training.rl_environment.env:RobustStanceEnv")
