"""RSDDPG's policies, its parent's own (as sb3-contrib's algorithms keep theirs): imported by the algorithm and re-exported."""

from stable_baselines3.ddpg.policies import CnnPolicy, MlpPolicy, MultiInputPolicy

__all__ = ["CnnPolicy", "MlpPolicy", "MultiInputPolicy"]
