from sb3_rsreinforce.rssac.policies import CnnPolicy, MlpPolicy, MultiInputPolicy
from sb3_rsreinforce.rssac.rssac import RSSAC

__all__ = ["RSSAC", "CnnPolicy", "MlpPolicy", "MultiInputPolicy"]
