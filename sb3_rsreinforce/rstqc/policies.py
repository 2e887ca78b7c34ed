"""RSTQC's policies, its parent's own (as RSSAC keeps SAC's): imported by the algorithm and re-exported."""

from sb3_contrib.tqc.policies import CnnPolicy, MlpPolicy, MultiInputPolicy

__all__ = ["CnnPolicy", "MlpPolicy", "MultiInputPolicy"]
