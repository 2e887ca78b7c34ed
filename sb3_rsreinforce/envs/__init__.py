from sb3_rsreinforce.envs.gaussian_choice import GaussianChoiceEnv
from sb3_rsreinforce.envs.lunar import LunarLanderOutcome
from sb3_rsreinforce.envs.perturbation import PhysicsPerturbation, set_physics
from sb3_rsreinforce.envs.risky_choice import RiskyChoiceEnv
from sb3_rsreinforce.envs.slippery_grid import SlipperyGridEnv

__all__ = [
    "GaussianChoiceEnv",
    "LunarLanderOutcome",
    "PhysicsPerturbation",
    "RiskyChoiceEnv",
    "SlipperyGridEnv",
    "set_physics",
]
