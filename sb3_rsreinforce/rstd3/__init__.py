from sb3_rsreinforce.rstd3.rstd3 import RSTD3

__all__ = ["RSTD3"]
