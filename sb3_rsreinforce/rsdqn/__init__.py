from sb3_rsreinforce.rsdqn.rsdqn import RSDQN

__all__ = ["RSDQN"]
