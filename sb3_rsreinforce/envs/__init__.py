import gymnasium as gym

from sb3_rsreinforce.envs.gaussian_choice import GaussianChoiceEnv
from sb3_rsreinforce.envs.linear_quadratic import LinearQuadraticEnv, LinearQuadraticProblem
from sb3_rsreinforce.envs.lunar import LunarLanderOutcome
from sb3_rsreinforce.envs.optimal_execution import DiscreteOptimalExecutionEnv, ExecutionProblem, OptimalExecutionEnv
from sb3_rsreinforce.envs.perturbation import PhysicsPerturbation, set_physics
from sb3_rsreinforce.envs.risky_choice import RiskyChoiceEnv
from sb3_rsreinforce.envs.slippery_grid import SlipperyGridEnv

REGISTERED = {
    "OptimalExecution-v0": "sb3_rsreinforce.envs.optimal_execution:OptimalExecutionEnv",
    "OptimalExecutionDiscrete-v0": "sb3_rsreinforce.envs.optimal_execution:DiscreteOptimalExecutionEnv",
    "LinearQuadratic-v0": "sb3_rsreinforce.envs.linear_quadratic:LinearQuadraticEnv",
}
"""Our envs in gymnasium's registry (``import sb3_rsreinforce`` registers them), by id: ``gym.make`` and
``rsreinforce-zoo train --env`` take them."""
for env_id, entry_point in REGISTERED.items():
    if env_id not in gym.registry:
        gym.register(id=env_id, entry_point=entry_point)

__all__ = [
    "DiscreteOptimalExecutionEnv",
    "ExecutionProblem",
    "GaussianChoiceEnv",
    "LinearQuadraticEnv",
    "LinearQuadraticProblem",
    "LunarLanderOutcome",
    "OptimalExecutionEnv",
    "PhysicsPerturbation",
    "RiskyChoiceEnv",
    "SlipperyGridEnv",
    "set_physics",
]
