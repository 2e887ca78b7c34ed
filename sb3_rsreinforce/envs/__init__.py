from sb3_rsreinforce.envs.perturbation import PhysicsPerturbation, set_physics
from sb3_rsreinforce.envs.risky_choice import RiskyChoiceEnv

__all__ = ["PhysicsPerturbation", "RiskyChoiceEnv", "set_physics"]
