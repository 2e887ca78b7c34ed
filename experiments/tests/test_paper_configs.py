"""The paper's four arms as zoo configs: each entry builds the RSReinforce it describes through the RL Zoo."""

from pathlib import Path

import pytest
import yaml

import sb3_rsreinforce.zoo as zoo
from rsreinforce_experiments.studies import paper
from sb3_rsreinforce import RSReinforce
from sb3_rsreinforce.common.checks import check_baseline

CONFIGS = Path(__file__).resolve().parents[1] / "rsreinforce_experiments" / "zoo_configs" / "paper"


def test_the_paper_configs_are_the_packaged_ones_and_hold_the_papers_envs():
    assert sorted(path.stem for path in CONFIGS.glob("*.yml")) == sorted(paper.ARMS[:4])
    for arm in paper.ARMS[:4]:
        assert paper.paper_config(arm).read_bytes() == (CONFIGS / f"{arm}.yml").read_bytes()
        assert set(yaml.safe_load(paper.paper_config(arm).read_text())) == set(paper.ENVS.values())


@pytest.mark.slow
@pytest.mark.parametrize("config", sorted(CONFIGS.glob("*.yml")), ids=lambda path: path.stem)
def test_every_paper_entry_builds_its_model_through_the_zoo(config, tmp_path, monkeypatch):
    import rl_zoo3.exp_manager

    for env_id, entry in yaml.safe_load(config.read_text()).items():
        built = {}
        monkeypatch.setattr(
            rl_zoo3.exp_manager.ExperimentManager, "learn", lambda self, model, b=built: b.setdefault("m", model)
        )
        zoo.main(
            ["train", "--env", env_id, "--conf-file", str(config), "-f", str(tmp_path), "--eval-freq", "-1", "--seed", "0"]
        )
        model = built["m"]
        assert isinstance(model, RSReinforce) and model.beta == entry["beta"] and model.n_episodes == entry["n_episodes"]
        assert model.baseline == check_baseline(entry.get("baseline", "beta"))
