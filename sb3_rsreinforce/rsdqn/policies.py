# This file is here just to define MlpPolicy/CnnPolicy/MultiInputPolicy that work for RSDQN: DQN's own
from stable_baselines3.dqn.policies import CnnPolicy, MlpPolicy, MultiInputPolicy

__all__ = ["CnnPolicy", "MlpPolicy", "MultiInputPolicy"]
