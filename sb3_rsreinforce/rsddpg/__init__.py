from sb3_rsreinforce.rsddpg.policies import CnnPolicy, MlpPolicy, MultiInputPolicy
from sb3_rsreinforce.rsddpg.rsddpg import RSDDPG

__all__ = ["RSDDPG", "CnnPolicy", "MlpPolicy", "MultiInputPolicy"]
