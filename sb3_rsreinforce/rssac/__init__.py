from sb3_rsreinforce.rssac.rssac import RSSAC

__all__ = ["RSSAC"]
