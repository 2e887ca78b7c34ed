"""Risk-sensitive REINFORCE (Noorani & Baras, CDC 2021), and RSPPO, for Stable-Baselines3."""

from sb3_rsreinforce.rsppo import RSPPO
from sb3_rsreinforce.rsreinforce import CnnPolicy, MlpPolicy, MultiInputPolicy, RSReinforce

__version__ = "0.2.0"

__all__ = ["RSPPO", "CnnPolicy", "MlpPolicy", "MultiInputPolicy", "RSReinforce", "__version__"]
