from sb3_rsreinforce.rsppo.rsppo import RSPPO

__all__ = ["RSPPO"]
