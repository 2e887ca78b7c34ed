# This file is here just to define MlpPolicy/CnnPolicy/MultiInputPolicy that work for RSSAC: SAC's own
from stable_baselines3.sac.policies import CnnPolicy, MlpPolicy, MultiInputPolicy

__all__ = ["CnnPolicy", "MlpPolicy", "MultiInputPolicy"]
