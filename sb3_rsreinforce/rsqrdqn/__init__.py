from sb3_rsreinforce.rsqrdqn.policies import CnnPolicy, MlpPolicy, MultiInputPolicy
from sb3_rsreinforce.rsqrdqn.rsqrdqn import RSQRDQN

__all__ = ["RSQRDQN", "CnnPolicy", "MlpPolicy", "MultiInputPolicy"]
