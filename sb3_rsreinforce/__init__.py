"""Risk-sensitive REINFORCE (Noorani & Baras, CDC 2021) for Stable-Baselines3."""

from sb3_rsreinforce.rsreinforce import CnnPolicy, MlpPolicy, MultiInputPolicy, RSReinforce

__version__ = "0.2.0"

__all__ = ["CnnPolicy", "MlpPolicy", "MultiInputPolicy", "RSReinforce", "__version__"]
