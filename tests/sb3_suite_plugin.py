"""
A pytest plugin for ``tests/sb3_suite.py``: SB3's own tests, with one of our algorithms in its SB3 parent's place.

``SB3_SUITE_ALGO`` names ours (``rsreinforce``, in A2C's place; ``rsppo``, in PPO's; ``rsdqn``, in DQN's; ``rssac``, in SAC's;
``rstd3``, in TD3's; ``rsddpg``, in DDPG's; in sb3-contrib's tests, ``rsqrdqn`` in QRDQN's and ``rstqc`` in TQC's),
``SB3_SUITE_BETA`` its beta.
Loaded with ``-p`` before SB3's test modules import ``stable_baselines3``'s names, it rebinds the parent's name there,
so every ``A2C(...)`` or ``PPO(...)`` of the tests builds ours; then only the tests that use that name are kept.
"""

import inspect
import os
from typing import Any

import pytest
import stable_baselines3
from stable_baselines3 import A2C, DQN, PPO

from sb3_rsreinforce import RSDDPG, RSDQN, RSPPO, RSSAC, RSTD3, RSReinforce

BETA = float(os.environ.get("SB3_SUITE_BETA", "-0.01"))


class RSReinforceInA2CsPlace(RSReinforce):
    """
    RSReinforce called as A2C is: A2C's arguments, positional or not, bound to A2C's signature; those RSReinforce has
    no use for (``n_steps``, ``gae_lambda``, ``use_rms_prop``, ``rms_prop_eps``, ``normalize_advantage``: a rollout
    is whole episodes, without a critic) are dropped, and beta is ``SB3_SUITE_BETA``.
    """

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        bound = inspect.signature(A2C.__init__).bind(self, *args, **kwargs).arguments
        bound.pop("self")
        ours = inspect.signature(RSReinforce.__init__).parameters
        super().__init__(**{"beta": BETA, **{name: value for name, value in bound.items() if name in ours}})


class RSPPOInPPOsPlace(RSPPO):
    """RSPPO with ``SB3_SUITE_BETA`` for its beta: PPO's arguments mean the same for it."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **{"beta": BETA, **kwargs})


def as_the_parent_is_called(parent: type, self: Any, args: tuple[Any, ...], kwargs: dict[str, Any]) -> dict[str, Any]:
    """
    The arguments of a call to ``parent``, positional or not, bound to its signature with its defaults filled in,
    and ``SB3_SUITE_BETA`` for beta: for a member whose defaults differ from its parent's (RSDQN, RSQRDQN).
    """
    bound = inspect.signature(parent.__init__).bind(self, *args, **kwargs)
    bound.apply_defaults()
    arguments = bound.arguments
    arguments.pop("self")
    return {"beta": BETA, **arguments}


class RSDQNInDQNsPlace(RSDQN):
    """
    RSDQN called as DQN is, with ``SB3_SUITE_BETA`` for its beta: DQN's arguments, positional or not, bound to DQN's
    signature with DQN's defaults filled in (RSDQN's learning rate, target update interval and exploration fraction
    default to values of its own).
    """

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(**as_the_parent_is_called(DQN, self, args, kwargs))


class RSSACInSACsPlace(RSSAC):
    """RSSAC with ``SB3_SUITE_BETA`` for its beta: SAC's arguments mean the same for it."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **{"beta": BETA, **kwargs})


class RSTD3InTD3sPlace(RSTD3):
    """RSTD3 with ``SB3_SUITE_BETA`` for its beta: TD3's arguments mean the same for it."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **{"beta": BETA, **kwargs})


class RSDDPGInDDPGsPlace(RSDDPG):
    """RSDDPG with ``SB3_SUITE_BETA`` for its beta: DDPG's arguments mean the same for it."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **{"beta": BETA, **kwargs})


def contrib_places() -> dict[str, tuple[str, type]]:
    """RSQRDQN and RSTQC in their sb3-contrib parents' places (the contrib extra), built only when asked for."""
    from sb3_contrib import QRDQN

    from sb3_rsreinforce.rsqrdqn import RSQRDQN
    from sb3_rsreinforce.rstqc import RSTQC

    class RSQRDQNInQRDQNsPlace(RSQRDQN):
        """
        RSQRDQN called as QRDQN is, with ``SB3_SUITE_BETA`` for its beta: QRDQN's arguments bound to its signature
        with QRDQN's defaults filled in (RSQRDQN's learning rate, target update interval and exploration fraction
        default to values of its own).
        """

        def __init__(self, *args: Any, **kwargs: Any) -> None:
            super().__init__(**as_the_parent_is_called(QRDQN, self, args, kwargs))

    class RSTQCInTQCsPlace(RSTQC):
        """RSTQC with ``SB3_SUITE_BETA`` for its beta: TQC's arguments mean the same for it."""

        def __init__(self, *args: Any, **kwargs: Any) -> None:
            super().__init__(*args, **{"beta": BETA, **kwargs})

    return {"rsqrdqn": ("QRDQN", RSQRDQNInQRDQNsPlace), "rstqc": ("TQC", RSTQCInTQCsPlace)}


PLACES = {
    "rsreinforce": ("A2C", RSReinforceInA2CsPlace),
    "rsppo": ("PPO", RSPPOInPPOsPlace),
    "rsdqn": ("DQN", RSDQNInDQNsPlace),
    "rssac": ("SAC", RSSACInSACsPlace),
    "rstd3": ("TD3", RSTD3InTD3sPlace),
    "rsddpg": ("DDPG", RSDDPGInDDPGsPlace),
}
ALGO = os.environ.get("SB3_SUITE_ALGO", "rsreinforce")
if ALGO in PLACES:
    PARENT, OURS = PLACES[ALGO]
    setattr(stable_baselines3, PARENT, OURS)
else:  # sb3-contrib's tests import its algorithms from sb3_contrib
    import sb3_contrib

    PARENT, OURS = contrib_places()[ALGO]
    setattr(sb3_contrib, PARENT, OURS)


def uses_ours(item: pytest.Item) -> bool:
    """Whether a test builds our algorithm: as a parameter, or by the parent's name in its body."""
    callspec = getattr(item, "callspec", None)
    if callspec is not None and any(value is OURS for value in callspec.params.values()):
        return True
    function = getattr(item, "function", None)
    if function is None or (callspec is not None and "model_class" in callspec.params):
        return False  # parametrized over algorithms, and this one is another algorithm's
    return f"{PARENT}(" in inspect.getsource(function) or f"{PARENT}.load" in inspect.getsource(function)


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    kept = [item for item in items if uses_ours(item)]
    config.hook.pytest_deselected(items=[item for item in items if item not in kept])
    items[:] = kept


__all__ = [
    "PPO",
    "RSDDPGInDDPGsPlace",
    "RSDQNInDQNsPlace",
    "RSPPOInPPOsPlace",
    "RSReinforceInA2CsPlace",
    "RSSACInSACsPlace",
    "RSTD3InTD3sPlace",
]
