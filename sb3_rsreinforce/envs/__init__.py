from sb3_rsreinforce.envs.perturbation import PhysicsPerturbation, set_physics
from sb3_rsreinforce.envs.risky_choice import RiskyChoiceEnv
from sb3_rsreinforce.envs.slippery_grid import SlipperyGridEnv

__all__ = ["PhysicsPerturbation", "RiskyChoiceEnv", "SlipperyGridEnv", "set_physics"]
