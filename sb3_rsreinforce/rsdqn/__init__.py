from sb3_rsreinforce.rsdqn.policies import CnnPolicy, MlpPolicy, MultiInputPolicy
from sb3_rsreinforce.rsdqn.rsdqn import RSDQN

__all__ = ["RSDQN", "CnnPolicy", "MlpPolicy", "MultiInputPolicy"]
