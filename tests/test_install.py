"""
The package as a user installs it: what ``import sb3_rsreinforce`` costs, what the wheel and the sdist hold, and a
fresh virtual environment with only the README's first set-up command, where each optional feature either works or
names, in one line, the extra that installs it.

The last four build and install the package (about 100 CPU-seconds): they carry the ``install`` marker, which the
default run leaves out, and CI runs them in a step of their own (``python -m pytest -m install``).
"""

import importlib
import json
import os
import subprocess
import sys
import tarfile
import zipfile
from pathlib import Path

import pytest

from sb3_rsreinforce.common import extras

ROOT = Path(__file__).resolve().parent.parent
# Never imported by `import sb3_rsreinforce`: plotting, statistics, the zoo and the research side.
HEAVY = ("matplotlib", "scipy", "pandas", "yaml", "optuna", "rl_zoo3", "rsreinforce_experiments")
HEAVY += ("sb3_rsreinforce.plot", "sb3_rsreinforce.zoo", "sb3_rsreinforce.risk_eval")
SHIPPED = {"sb3_rsreinforce/py.typed", "sb3_rsreinforce/zoo_configs/rsreinforce.yml"}
SHIPPED |= {f"sb3_rsreinforce/zoo_configs/{algo}.yml" for algo in ("rsppo", "rsdqn", "rssac", "rstd3", "rsddpg")}
IMPORTED_MODULES = "import json, sys, sb3_rsreinforce; print(json.dumps(sorted(sys.modules)))"


def heavy_modules_loaded(python: str | Path) -> list[str]:
    result = subprocess.run([str(python), "-c", IMPORTED_MODULES], capture_output=True, text=True, check=True, cwd="/")
    loaded = set(json.loads(result.stdout))
    return [name for name in HEAVY if name in loaded]


@pytest.mark.slow  # a fresh process
def test_import_loads_neither_plotting_nor_statistics_nor_the_research_side():
    assert heavy_modules_loaded(sys.executable) == []


@pytest.mark.parametrize(
    ("module", "extra", "argv"),
    [
        ("sb3_rsreinforce.plot", "plot", ["."]),
        ("sb3_rsreinforce.zoo", "zoo", ["train", "--env", "CartPole-v1"]),
    ],
)
def test_a_missing_extra_is_one_line_naming_it(module, extra, argv, monkeypatch, capsys, tmp_path):
    # What a fresh install without the extra does (test_fresh_install_names_the_missing_extras), in this process.
    monkeypatch.setattr(extras, "is_installed", lambda name: False)
    monkeypatch.chdir(tmp_path)
    with pytest.raises(SystemExit) as info:
        importlib.import_module(module).main(argv)
    message = info.value.code if isinstance(info.value.code, str) else capsys.readouterr().err
    assert f'pip install ".[{extra}]" in a clone, or pip install "sb3-rsreinforce[{extra}] @ git+https://' in message
    assert len(message.strip().splitlines()) == 1 and not (tmp_path / "out").exists()  # nothing was started


def build(out: Path) -> Path:
    """``python -m build``: an sdist and a wheel in ``out``; :return: the wheel"""
    subprocess.run([sys.executable, "-m", "build", "--outdir", str(out), str(ROOT)], capture_output=True, check=True)
    return next(out.glob("*.whl"))


@pytest.fixture(scope="module")
def fresh_install(tmp_path_factory) -> tuple[Path, Path]:
    """A new venv with torch==2.13.0 and the built wheel, nothing else: the README's first set-up command."""
    folder = tmp_path_factory.mktemp("install")
    wheel = build(folder / "dist")
    venv = folder / "venv"
    subprocess.run([sys.executable, "-m", "venv", str(venv)], check=True)
    pip = [str(venv / "bin" / "python"), "-m", "pip", "install", "--quiet", "--disable-pip-version-check", "--no-compile"]
    subprocess.run([*pip, "torch==2.13.0"], check=True, capture_output=True)
    subprocess.run([*pip, str(wheel)], check=True, capture_output=True)
    return venv, folder / "dist"


def run_in(venv: Path, *command: str, cwd: Path) -> subprocess.CompletedProcess:
    env = {key: value for key, value in os.environ.items() if key not in ("VIRTUAL_ENV", "PYTHONPATH")}
    env["PATH"] = f"{venv / 'bin'}{os.pathsep}{env.get('PATH', '')}"
    return subprocess.run(list(command), capture_output=True, text=True, cwd=cwd, env=env, timeout=600)


@pytest.mark.slow
@pytest.mark.install
def test_wheel_and_sdist_ship_the_yamls_and_py_typed(fresh_install):
    _, dist = fresh_install
    wheel = set(zipfile.ZipFile(next(dist.glob("*.whl"))).namelist())
    assert SHIPPED <= wheel and not any(
        name.startswith(("tests/", "experiments/", "rsreinforce_experiments/")) for name in wheel
    )
    assert not any("studies" in name or "runner" in name or "backends" in name for name in wheel)  # the lab stays out
    with tarfile.open(next(dist.glob("*.tar.gz"))) as sdist:
        names = {name.split("/", 1)[1] for name in sdist.getnames() if "/" in name}
    assert {"LICENSE", "sb3_rsreinforce/py.typed", "zoo_configs/rsreinforce.yml"} <= names


@pytest.mark.slow
@pytest.mark.install
def test_fresh_install_imports_light_and_has_a_progress_bar(fresh_install, tmp_path):
    venv, _ = fresh_install
    code = f"{IMPORTED_MODULES}; from sb3_rsreinforce import RSReinforce; "  # one process: one import of torch
    code += "RSReinforce('MlpPolicy', 'CartPole-v1', n_episodes=1).learn(64, progress_bar=True)"
    result = run_in(venv, "python", "-c", code, cwd=tmp_path)
    assert result.returncode == 0, result.stderr[-2000:]
    loaded = set(json.loads(result.stdout.splitlines()[0]))
    assert [name for name in HEAVY if name in loaded] == []
    assert "64/64" in result.stdout or "100%" in result.stdout  # the bar itself (rich, on stdout)


@pytest.mark.slow
@pytest.mark.install
def test_fresh_install_names_the_missing_extras(fresh_install, tmp_path):
    venv, _ = fresh_install
    commands = {
        "plot": ["python", "-m", "sb3_rsreinforce.plot", str(tmp_path)],
        "zoo": ["rsreinforce-zoo", "train", "--env", "CartPole-v1"],
    }
    for extra, command in commands.items():
        result = run_in(venv, *command, cwd=tmp_path)
        assert result.returncode != 0 and "Traceback" not in result.stderr, (extra, result.stderr[-2000:])
        lines = result.stderr.strip().splitlines()
        assert len(lines) == 1 and f'pip install "sb3-rsreinforce[{extra}] @ git+' in lines[0], (extra, result.stderr)
    code = "import sb3_rsreinforce\ntry:\n    sb3_rsreinforce.RSTQC\nexcept ImportError as error:\n    print(error)"
    result = run_in(venv, "python", "-c", code, cwd=tmp_path)  # the package itself imports without sb3-contrib
    assert result.returncode == 0, result.stderr[-2000:]
    assert 'pip install "sb3-rsreinforce[contrib] @ git+' in result.stdout and "sb3_contrib" in result.stdout


@pytest.mark.slow
@pytest.mark.install
def test_the_zoo_command_trains_from_the_installed_wheel(fresh_install, tmp_path):
    venv, dist = fresh_install
    wheel = next(dist.glob("*.whl"))
    pip = ["python", "-m", "pip", "install", "--quiet", "--disable-pip-version-check", "--no-compile"]
    assert run_in(venv, *pip, f"{wheel}[zoo]", cwd=tmp_path).returncode == 0
    result = run_in(venv, "rsreinforce-zoo", "train", "--env", "CartPole-v1", "-n", "500", "-f", "logs", cwd=tmp_path)
    assert result.returncode == 0, result.stderr[-3000:]
    # The shipped YAML, read from the installed package data (not from this checkout).
    assert f"{venv}" in result.stdout and "zoo_configs/rsreinforce.yml" in result.stdout
    assert (tmp_path / "logs" / "rsreinforce" / "CartPole-v1_1" / "CartPole-v1.zip").stat().st_size > 1000


def test_the_declared_floors_are_the_ones_ci_installs():
    import re

    pyproject = (ROOT / "pyproject.toml").read_text()
    declared = {
        name.lower().replace("_", "-"): version
        for name, version in re.findall(r'"([A-Za-z0-9_.-]+)(?:\[[^\]]*\])?>=([0-9.]+)', pyproject)
    }
    lines = (ROOT / ".ci" / "floors.txt").read_text().splitlines()
    pins = [line.split("==") for line in lines if "==" in line and not line.startswith("#")]
    assert {name.lower().replace("_", "-"): version for name, version in pins} == {
        name: declared[name] for name in ("stable-baselines3", "rl-zoo3", "sb3-contrib", "gymnasium", "numpy", "tensorboard")
    }
