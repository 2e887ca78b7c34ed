from sb3_rsreinforce.envs.risky_choice import RiskyChoiceEnv

__all__ = ["RiskyChoiceEnv"]
