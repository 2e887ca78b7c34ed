# This file is here just to define MlpPolicy/CnnPolicy/MultiInputPolicy that work for RSTD3: TD3's own
from stable_baselines3.td3.policies import CnnPolicy, MlpPolicy, MultiInputPolicy

__all__ = ["CnnPolicy", "MlpPolicy", "MultiInputPolicy"]
