from sb3_rsreinforce.rsddpg.rsddpg import RSDDPG

__all__ = ["RSDDPG"]
