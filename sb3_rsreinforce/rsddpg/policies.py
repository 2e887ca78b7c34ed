# This file is here just to define MlpPolicy/CnnPolicy/MultiInputPolicy that work for RSDDPG: DDPG's own (TD3's)
from stable_baselines3.ddpg.policies import CnnPolicy, MlpPolicy, MultiInputPolicy

__all__ = ["CnnPolicy", "MlpPolicy", "MultiInputPolicy"]
