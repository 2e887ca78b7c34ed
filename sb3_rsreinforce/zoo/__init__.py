"""
Our algorithms in the RL Zoo (rl_zoo3): ``rsreinforce-zoo`` and ``python -m sb3_rsreinforce.zoo``. One module per job,
as rl_zoo3 splits its own:

- :mod:`~sb3_rsreinforce.zoo.hyperparams`: the shipped configs, Optuna's samplers and converters;
- :mod:`~sb3_rsreinforce.zoo.manager`: the registration into rl_zoo3's tables, the model its experiment manager builds;
- :mod:`~sb3_rsreinforce.zoo.storage`: Optuna's database storage (PostgreSQL);
- :mod:`~sb3_rsreinforce.zoo.cli`: the command line (rl_zoo3's scripts, ``risk-eval`` and ``choose-beta``).
"""

from sb3_rsreinforce.zoo.cli import REMOVED, main, monitored_steps
from sb3_rsreinforce.zoo.hyperparams import CONFIG_FILES, config_path, converters, samplers
from sb3_rsreinforce.zoo.manager import ALGOS, register, zoo_model
from sb3_rsreinforce.zoo.storage import prepare_storage

__all__ = [
    "ALGOS",
    "CONFIG_FILES",
    "REMOVED",
    "config_path",
    "converters",
    "main",
    "monitored_steps",
    "prepare_storage",
    "register",
    "samplers",
    "zoo_model",
]
