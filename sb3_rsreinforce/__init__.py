"""Risk-sensitive REINFORCE (Noorani & Baras, CDC 2021), RSPPO and RSDQN, for Stable-Baselines3."""

from sb3_rsreinforce.rsdqn import RSDQN
from sb3_rsreinforce.rsppo import RSPPO
from sb3_rsreinforce.rsreinforce import CnnPolicy, MlpPolicy, MultiInputPolicy, RSReinforce

__version__ = "0.2.0"

__all__ = ["RSDQN", "RSPPO", "CnnPolicy", "MlpPolicy", "MultiInputPolicy", "RSReinforce", "__version__"]
