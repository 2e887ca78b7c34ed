"""Optional dependencies: a one-line message naming the extra that installs them, instead of a raw traceback."""

import importlib.util

REPOSITORY = "https://github.com/sb3-rsreinforce/sb3-rsreinforce"
"""Where the package is installed from: it is not on PyPI."""
SOURCES = {"sb3-rsreinforce": ".", "rsreinforce-experiments": "./experiments"}
"""Each distribution of the repository, by name: its folder in a clone (the git URL's ``subdirectory``)."""


class MissingExtraError(ImportError):
    """A feature's optional dependencies are not installed; the message names the extra to install."""


def is_installed(module: str) -> bool:
    """:return: whether the top-level module ``module`` can be imported (without importing it)"""
    return importlib.util.find_spec(module) is not None


def install_command(extra: str, distribution: str = "sb3-rsreinforce") -> str:
    """
    :param extra: the name of an extra of ``distribution``, e.g. ``"zoo"``
    :param distribution: ``"sb3-rsreinforce"`` or ``"rsreinforce-experiments"``
    :return: the ``pip install`` that adds it, from a clone and from the git URL (neither is on PyPI)
    """
    folder = SOURCES[distribution]
    url = f"git+{REPOSITORY}" + ("" if folder == "." else f"#subdirectory={folder.removeprefix('./')}")
    return f'pip install "{folder}[{extra}]" in a clone, or pip install "{distribution}[{extra}] @ {url}"'


def require_extra(extra: str, *modules: str, feature: str, distribution: str = "sb3-rsreinforce") -> None:
    """
    Check that ``modules`` can be imported.

    :param extra: the name of the extra that installs them, e.g. ``"zoo"``
    :param modules: top-level module names, e.g. ``"rl_zoo3"``
    :param feature: what needs them, for the message, e.g. ``"rsreinforce-zoo"``
    :param distribution: the distribution whose extra it is: ``"sb3-rsreinforce"`` or ``"rsreinforce-experiments"``
    :raises MissingExtraError: one of them is missing, naming :func:`install_command`
    """
    missing = [module for module in modules if not is_installed(module)]
    if missing:
        raise MissingExtraError(
            f"{feature} needs {', '.join(missing)}, which the base install does not include: "
            f"{install_command(extra, distribution)}"
        )
