"""Risk-sensitive REINFORCE (Noorani & Baras, CDC 2021), RSPPO, RSDQN, RSSAC, RSTD3 and RSDDPG, for Stable-Baselines3."""

import sb3_rsreinforce.envs  # noqa: F401  # registers OptimalExecution-v0 with gymnasium
from sb3_rsreinforce.common.vec_env import GymnasiumVecEnv, make_gymnasium_vec_env
from sb3_rsreinforce.rsddpg import RSDDPG
from sb3_rsreinforce.rsdqn import RSDQN
from sb3_rsreinforce.rsppo import RSPPO
from sb3_rsreinforce.rsreinforce import CnnPolicy, MlpPolicy, MultiInputPolicy, RSReinforce
from sb3_rsreinforce.rssac import RSSAC
from sb3_rsreinforce.rstd3 import RSTD3

__version__ = "0.4.0.dev0"

__all__ = [
    "RSDDPG",
    "RSDQN",
    "RSPPO",
    "RSSAC",
    "RSTD3",
    "CnnPolicy",
    "GymnasiumVecEnv",
    "MlpPolicy",
    "MultiInputPolicy",
    "RSReinforce",
    "__version__",
    "make_gymnasium_vec_env",
]
