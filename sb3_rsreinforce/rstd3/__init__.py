from sb3_rsreinforce.rstd3.policies import CnnPolicy, MlpPolicy, MultiInputPolicy
from sb3_rsreinforce.rstd3.rstd3 import RSTD3

__all__ = ["RSTD3", "CnnPolicy", "MlpPolicy", "MultiInputPolicy"]
