"""What every algorithm of the package adds to SB3's ``BaseAlgorithm`` for its users: clear errors on load."""

import io
import pathlib
from typing import Any, TypeVar

import torch as th
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.type_aliases import GymEnv

from sb3_rsreinforce.common.checks import check_model_path

SelfCheckedLoad = TypeVar("SelfCheckedLoad", bound="CheckedLoad")


class CheckedLoad(BaseAlgorithm):
    """``load`` that names a missing file in one line (SB3 names the ``.zip.zip`` it tried last)."""

    @classmethod
    def load(
        cls: type[SelfCheckedLoad],
        path: str | pathlib.Path | io.BufferedIOBase,
        env: GymEnv | None = None,
        device: th.device | str = "auto",
        custom_objects: dict[str, Any] | None = None,
        print_system_info: bool = False,
        force_reset: bool = True,
        **kwargs: Any,
    ) -> SelfCheckedLoad:
        """
        SB3's ``load``, after checking that ``path`` is a file.

        :raises FileNotFoundError: naming ``path``, if neither it nor ``path + ".zip"`` is a file
        """
        check_model_path(path)
        return super().load(path, env, device, custom_objects, print_system_info, force_reset, **kwargs)
