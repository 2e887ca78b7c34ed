from sb3_rsreinforce.rsppo.policies import CnnPolicy, MlpPolicy, MultiInputPolicy
from sb3_rsreinforce.rsppo.rsppo import RSPPO

__all__ = ["RSPPO", "CnnPolicy", "MlpPolicy", "MultiInputPolicy"]
