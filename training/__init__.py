"""Training layer: surrogate training, comparison, and the RL environment.

Importing it registers ``suf/RobustStance-v0`` with gymnasium
(``gymnasium.make("suf/RobustStance-v0")``).
"""

from gymnasium.envs.registration import register, registry

if "suf/RobustStance-v0" not in registry:
    register(id="suf/RobustStance-v0", entry_point="training.rl.env:RobustStanceEnv")
