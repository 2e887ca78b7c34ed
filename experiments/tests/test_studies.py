"""
The studies' home: one command line for all, an import graph without a cycle, every documented command parsing, and
every committed summary reproduced byte for byte from the committed records.
"""

import json
import ast
import re
import shlex
from pathlib import Path

import pytest

import rsreinforce_experiments
import sb3_rsreinforce
from rsreinforce_experiments import cli
from rsreinforce_experiments.runner import read_records
from rsreinforce_experiments.studies import (
    STUDIES,
    beta_choice,
    critic_divergence,
    defaults,
    execution,
    execution_options,
    gaussian_choice,
    gradient_flow,
    highway,
    known_optima,
    paper,
    risky_layouts,
    risky_path,
    robustness,
    learning,
    lunar_wind,
)

ROOT = Path(__file__).resolve().parents[2]
PACKAGES = {package.__name__: Path(package.__file__).parent for package in (sb3_rsreinforce, rsreinforce_experiments)}
RESULTS = ROOT / "docs" / "results"
COMMITTED = [
    (paper, "risk/one_episode", ("summary.md", "summary.json")),  # benchmark 2c; the full reproduction kept no records
    (risky_path, "risk/risky_path", ("summary.md", "summary.json")),
    (risky_path, "rsppo/risky_path", ("summary.md", "summary.json")),
    (risky_path, "rsdqn/risky_path", ("summary.md", "summary.json")),
    (risky_path, "rsqrdqn/risky_path", ("summary.md", "summary.json")),
    (robustness, "risk/robustness", ("summary.md", "summary.json")),
    (robustness, "rsppo/robustness", ("summary.md", "summary.json")),
    (defaults, "defaults", ("summary.md",)),
    (learning, "rsppo/learning", ("summary.md",)),
    (learning, "rsdqn/learning", ("summary.md",)),
    (gaussian_choice, "rssac/gaussian_choice", ("summary.md", "summary.json")),
    (learning, "rssac/learning", ("summary.md",)),
    (beta_choice, "risk/beta_choice", ("summary.md", "summary.json")),
    (lunar_wind, "risk/lunar_wind", ("summary.md", "summary.json")),
    (paper, "performance/vector_reproduction", ("summary.md", "summary.json")),
    (robustness, "performance/vector_robustness", ("summary.md", "summary.json")),
    (execution, "risk/execution", ("summary.md", "summary.json")),
    (execution_options, "risk/execution_options", ("summary.md", "summary.json")),
    (risky_layouts, "risk/risky_layouts", ("summary.md", "summary.json")),
    (risky_layouts, "risk/risky_layouts_rsppo", ("summary.md", "summary.json")),
    (critic_divergence, "rsdqn/critic_divergence", ("summary.md", "summary.json")),
    (highway, "risk/highway", ("summary.md", "summary.json")),
    (known_optima, "risk/known_optima", ("summary.md", "summary.json")),  # partial
    (gradient_flow, "risk/gradient_flow", ("summary.md", "summary.json")),
]


FIGURES = {
    paper: ("plot_curves",),
    risky_path: ("plot",),
    robustness: ("plot_heatmaps",),
    gaussian_choice: ("plot",),
    learning: ("plot",),
    lunar_wind: ("plot_wind_sweep",),
    execution: ("plot",),
    risky_layouts: ("plot",),
    critic_divergence: ("plot",),
    highway: ("plot_density_sweep",),
    known_optima: ("plot",),
    gradient_flow: ("plot",),
}
"""Each study's figure functions, left out of the byte-for-byte test."""


def module_path(name: str) -> Path | None:
    """The file of either package's module ``name``, or None when ``name`` is not a module (a class, a function)."""
    top, *parts = name.split(".")
    if top not in PACKAGES:
        return None
    if not parts:
        return PACKAGES[top] / "__init__.py"
    relative = Path(*parts)
    for candidate in (PACKAGES[top] / relative.with_suffix(".py"), PACKAGES[top] / relative / "__init__.py"):
        if candidate.exists():
            return candidate
    return None


def imports(path: Path) -> set[str]:
    """Every module of either package that the file imports, at its top or inside a function."""
    found = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom) and node.module and node.module.split(".")[0] in PACKAGES:
            for alias in node.names:  # `from package import module` imports the module
                candidate = f"{node.module}.{alias.name}"
                found.add(candidate if module_path(candidate) else node.module)
        elif isinstance(node, ast.Import):
            found |= {alias.name for alias in node.names if alias.name.split(".")[0] in PACKAGES}
    return found


def import_graph() -> dict[str, set[str]]:
    graph = {}
    for package in PACKAGES.values():
        for path in package.rglob("*.py"):
            parts = path.relative_to(package.parent).with_suffix("").parts
            name = ".".join(parts[:-1] if parts[-1] == "__init__" else parts)
            graph[name] = {module for module in imports(path) if module != name and module_path(module)}
    return graph


def test_the_library_imports_nothing_from_the_experiments():
    graph = import_graph()
    library = {name: imported for name, imported in graph.items() if name.startswith("sb3_rsreinforce")}
    assert len(library) > 30 and len(graph) - len(library) > 15
    assert {
        name: sorted(m for m in imported if m.startswith("rsreinforce_experiments")) for name, imported in library.items()
    } == {name: [] for name in library}
    # and by any other route than an import statement: importlib strings, entry points
    for path in PACKAGES["sb3_rsreinforce"].rglob("*.py"):
        assert "rsreinforce_experiments" not in path.read_text().replace("python -m rsreinforce_experiments", ""), path


def test_the_package_import_graph_has_no_cycle():
    graph, done, path = import_graph(), set(), []

    def visit(module: str) -> None:
        if module in path:
            raise AssertionError(f"import cycle: {' -> '.join([*path[path.index(module) :], module])}")
        if module in done:
            return
        path.append(module)
        for imported in sorted(graph.get(module, ())):
            visit(imported)
        path.pop()
        done.add(module)

    assert len(graph) > 45
    for module in sorted(graph):
        visit(module)


def test_the_runner_and_its_backends_know_no_study():
    graph = import_graph()
    for module in ("runner", "backends", "study", "statistics"):
        imported = graph[f"rsreinforce_experiments.{module}"]
        assert not {m for m in imported if ".studies" in m}, module
    assert graph["rsreinforce_experiments.runner"] == {
        "rsreinforce_experiments.backends",
        "rsreinforce_experiments.study",
    }


@pytest.mark.slow  # over 1.4 CPU-s: kept out of the inner loop
def test_every_study_is_a_command_of_the_one_cli_with_the_runners_options():
    parser = cli.build_parser(STUDIES)
    assert set(STUDIES) == {
        "reproduce", "one-episode", "risky-path", "robustness", "defaults", "learning", "zoo-check",
        "gaussian-choice", "lunar-wind", "beta-choice", "execution", "execution-options", "risky-layouts",
        "critic-divergence", "highway", "known-optima", "gradient-flow",
    }  # fmt: skip
    # risky-layouts' default finds its 20 kept layouts by a DP switch search on each candidate (3 CPU-s): one here
    own = {"risky-layouts": ["--layouts", "1"]}
    deterministic = {"gradient-flow": ["--layouts", "35"]}  # exact gradients: no seed to choose
    for name, (study, _, line) in STUDIES.items():
        seeds = deterministic.get(name, ["--seeds", "2", "--first-seed", "4"])
        args = parser.parse_args([name, "--workers", "1", *seeds, *own.get(name, [])])
        assert args.out == Path(study.OUT) or name == "one-episode"
        runs = study.runs(args)
        assert runs and (name in deterministic or {run.seed for run in runs} == {4, 5}), name
        assert all(isinstance(run, study.RUN) for run in runs) and line
    one = parser.parse_args(["one-episode"])
    assert (one.episodes_per_update, one.adam_eps, str(one.out)) == (1, 1e-8, "runs/one_episode")
    assert {run.episodes_per_update for run in paper.runs(one)} == {1}


@pytest.mark.slow  # about 15 CPU-seconds for all the committed studies: the full run's, not the inner loop's
@pytest.mark.parametrize(("study", "folder", "files"), COMMITTED, ids=[folder for _, folder, _ in COMMITTED])
def test_committed_records_read_back_and_reproduce_the_committed_summaries(study, folder, files, tmp_path, monkeypatch):
    for figure in FIGURES.get(study, ()):  # the summaries are what is compared; drawing is tested with each study
        monkeypatch.setattr(study, figure, lambda *args, **kwargs: None)
    source = RESULTS / folder
    records = read_records(study.RUN, source)
    assert len(records) == len(list((source / "runs").glob("*/*.json"))) > 0  # every record reads back
    study.write_outputs(records, tmp_path)
    for name in files:
        assert (tmp_path / name).read_bytes() == (source / name).read_bytes(), f"{folder}/{name}"


def test_a_record_written_before_a_spec_field_was_added_is_still_that_runs(tmp_path):
    from rsreinforce_experiments.runner import read_run

    run = lunar_wind.LunarRun("rsdqn", -0.081, 3)  # critic "linex", the default of a field added later
    run.path(tmp_path).parent.mkdir(parents=True)
    old = {"spec": {"algo": "rsdqn", "beta": -0.081, "seed": 3, "timesteps": None}, "diverged": {}, "train_seconds": 1}
    run.path(tmp_path).write_text(json.dumps(old))
    assert read_run(run, tmp_path) == old
    assert read_run(lunar_wind.LunarRun("rsdqn", -0.081, 3, critic="preconditioned"), tmp_path) is None  # elsewhere
    run.path(tmp_path).write_text(json.dumps({**old, "spec": {**old["spec"], "seed": 4}}))
    assert read_run(run, tmp_path) is None  # another run's record at this path
    run.path(tmp_path).write_text(json.dumps({**old, "spec": {**old["spec"], "wind": 3}}))
    assert read_run(run, tmp_path) is None  # a field this run does not have


def test_report_only_trains_nothing_and_rewrites_the_summary(tmp_path, capsys):
    source = RESULTS / "rsppo" / "learning"
    for path in (source / "runs").glob("*/*.json"):
        (tmp_path / "runs" / path.parent.name).mkdir(parents=True, exist_ok=True)
        (tmp_path / "runs" / path.parent.name / path.name).write_bytes(path.read_bytes())
    cli.main(["learning", "--report-only", "--out", str(tmp_path)])
    assert (tmp_path / "summary.md").read_bytes() == (source / "summary.md").read_bytes()
    assert not (tmp_path / "zoo").exists()
    assert "24 runs" in capsys.readouterr().out


def test_report_only_of_an_empty_folder_is_one_line(tmp_path):
    with pytest.raises(SystemExit) as info:
        cli.main(["defaults", "--report-only", "--out", str(tmp_path)])
    assert "no finished run in" in str(info.value.code) and len(str(info.value.code).splitlines()) == 1


def documented_commands() -> list[tuple[str, list[str]]]:
    """
    Every ``python -m rsreinforce_experiments ...`` command of the docs and the examples, as arguments
    (continuation lines joined, comments dropped, shell variables as placeholders), with where it was found. In the
    example scripts, ``run ARGS`` lines go through their ``run() { python -m rsreinforce_experiments ...; }``.
    """
    found = []
    pages = [ROOT / "README.md", ROOT / "CONTRIBUTING.md", *sorted((ROOT / "docs").rglob("*.md"))]
    for page in [*pages, *sorted((ROOT / "examples").glob("*.sh"))]:
        text = re.sub(r"\\\n\s*", " ", page.read_text())
        prefix, suffix = None, []
        function = re.search(r'run\(\) \{ python -m rsreinforce_experiments (.*?)"\$@"(.*?); \}', text)
        if function:
            prefix, suffix = function.group(1), function.group(2)
        for raw in text.splitlines():
            line = raw.split(" #")[0].strip()
            if line.startswith("python -m rsreinforce_experiments "):  # a code block's line
                commands = [line.split(" ", 3)[3]]
            elif prefix is not None and line.startswith("run "):
                commands = [f"{prefix} {line[4:]} {suffix}"]
            else:  # inline code in prose
                commands = re.findall(r"`python -m rsreinforce_experiments ([^`]+)`", line)
            for command in commands:
                words = shlex.split(command.replace("$", "X"))
                if words and words[0] not in ("STUDY", "--help"):
                    found.append((f"{page.relative_to(ROOT)}: {line[:70]}", words))
    return found


@pytest.mark.slow  # 4.5 CPU-s, the risky-layouts study's search for its layouts: the full run's, not the inner loop's
def test_every_documented_study_command_parses():
    commands = documented_commands()
    assert len(commands) >= 12 and {words[0] for _, words in commands} >= {"reproduce", "risky-path", "defaults", "zoo-check"}
    parser = cli.build_parser(STUDIES)
    for where, words in commands:
        try:
            args = parser.parse_args(words)
        except SystemExit:
            raise AssertionError(f"{where}: {' '.join(words)} does not parse") from None
        assert STUDIES[args.study].study.runs(args), where
