"""
Risk-sensitive REINFORCE (Noorani & Baras, CDC 2021), RSPPO, RSDQN, RSSAC, RSTD3 and RSDDPG, for Stable-Baselines3; and
with sb3-contrib (``pip install "sb3-rsreinforce[contrib]"``), RSQRDQN and RSTQC.
"""

import importlib
from typing import TYPE_CHECKING, Any

import sb3_rsreinforce.envs  # noqa: F401  # registers OptimalExecution-v0 with gymnasium
from sb3_rsreinforce.common.vec_env import GymnasiumVecEnv, make_gymnasium_vec_env
from sb3_rsreinforce.rsddpg import RSDDPG
from sb3_rsreinforce.rsdqn import RSDQN
from sb3_rsreinforce.rsppo import RSPPO
from sb3_rsreinforce.rsreinforce import CnnPolicy, MlpPolicy, MultiInputPolicy, RSReinforce
from sb3_rsreinforce.rssac import RSSAC
from sb3_rsreinforce.rstd3 import RSTD3

if TYPE_CHECKING:
    from sb3_rsreinforce.rsqrdqn import RSQRDQN as RSQRDQN
    from sb3_rsreinforce.rstqc import RSTQC as RSTQC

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

CONTRIB_MEMBERS = {"RSQRDQN": "sb3_rsreinforce.rsqrdqn", "RSTQC": "sb3_rsreinforce.rstqc"}
"""The members whose parents are sb3-contrib's, imported on first use (``sb3-contrib`` is the ``contrib`` extra)."""


def __getattr__(name: str) -> Any:
    """``RSQRDQN`` and ``RSTQC``, imported when first asked for: ``import sb3_rsreinforce`` needs no sb3-contrib."""
    if name not in CONTRIB_MEMBERS:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    from sb3_rsreinforce.common.extras import require_extra

    require_extra("contrib", "sb3_contrib", feature=f"{name} (on sb3-contrib's {name[2:]})")
    return getattr(importlib.import_module(CONTRIB_MEMBERS[name]), name)
