"""Optional dependencies: a one-line message naming the extra that installs them, instead of a raw traceback."""

import importlib.util


class MissingExtraError(ImportError):
    """A feature's optional dependencies are not installed; the message names the extra to install."""


def is_installed(module: str) -> bool:
    """:return: whether the top-level module ``module`` can be imported (without importing it)"""
    return importlib.util.find_spec(module) is not None


def require_extra(extra: str, *modules: str, feature: str) -> None:
    """
    Check that ``modules`` can be imported.

    :param extra: the name of the extra that installs them, e.g. ``"zoo"``
    :param modules: top-level module names, e.g. ``"rl_zoo3"``
    :param feature: what needs them, for the message, e.g. ``"rsreinforce-zoo"``
    :raises MissingExtraError: one of them is missing, naming ``pip install "sb3-rsreinforce[<extra>]"``
    """
    missing = [module for module in modules if not is_installed(module)]
    if missing:
        raise MissingExtraError(
            f"{feature} needs {', '.join(missing)}, which the base install does not include: "
            f'pip install "sb3-rsreinforce[{extra}]"'
        )
