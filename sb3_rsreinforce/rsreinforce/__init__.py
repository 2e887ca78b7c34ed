from sb3_rsreinforce.rsreinforce.policies import CnnPolicy, MlpPolicy, MultiInputPolicy
from sb3_rsreinforce.rsreinforce.rsreinforce import RSReinforce

__all__ = ["CnnPolicy", "MlpPolicy", "MultiInputPolicy", "RSReinforce"]
