from sb3_rsreinforce.rstqc.policies import CnnPolicy, MlpPolicy, MultiInputPolicy
from sb3_rsreinforce.rstqc.rstqc import RSTQC

__all__ = ["RSTQC", "CnnPolicy", "MlpPolicy", "MultiInputPolicy"]
