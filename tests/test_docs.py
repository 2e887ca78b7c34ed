"""The docs' numbers come from the commands they name, and their links lead somewhere."""

import re
import runpy
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
PAGES = [ROOT / "README.md", ROOT / "CONTRIBUTING.md", *sorted((ROOT / "docs").rglob("*.md"))]
LINK = re.compile(r"\]\(([^)\s]+)\)")


def heading_anchors(page: Path) -> set[str]:
    """GitHub's and MyST's slugs of a page's headings: lower case, punctuation dropped, spaces to hyphens."""
    headings = re.findall(r"^#{1,6} (.+)$", page.read_text(), flags=re.M)
    return {re.sub(r"[^\w\- ]", "", heading.strip().lower()).replace(" ", "-") for heading in headings}


@pytest.mark.parametrize("page", PAGES, ids=[str(page.relative_to(ROOT)) for page in PAGES])
def test_relative_links_lead_to_files_and_headings_that_exist(page):
    for target in LINK.findall(page.read_text()):
        if re.match(r"[a-z]+:", target):  # http(s), mailto: not checked offline
            continue
        path, _, anchor = target.partition("#")
        linked = (page.parent / path).resolve() if path else page
        assert linked.exists(), f"{page.relative_to(ROOT)} links to {target}, which does not exist"
        if anchor and linked.suffix == ".md":
            assert anchor in heading_anchors(linked), f"{page.relative_to(ROOT)}: no heading #{anchor} in {path}"


def test_readme_stays_short_and_keeps_its_setup_block():
    readme = (ROOT / "README.md").read_text()
    assert len(readme.splitlines()) <= 160
    assert "<!-- setup:begin -->" in readme and "<!-- setup:end -->" in readme


@pytest.mark.slow
def test_estimator_tables_are_what_the_benchmark_prints(monkeypatch, capsys):
    monkeypatch.setattr(sys, "argv", ["estimators.py"])  # the benchmark's own main, in this process
    runpy.run_path(str(ROOT / "benchmarks" / "estimators.py"), run_name="__main__")
    output = capsys.readouterr().out.strip()
    assert sum(line.startswith("| --- |") for line in output.splitlines()) == 3
    assert output in (ROOT / "docs" / "guide" / "estimators.md").read_text()


@pytest.mark.parametrize("page", PAGES, ids=[str(page.relative_to(ROOT)) for page in PAGES])
def test_pages_speak_to_users_no_issue_numbers_and_no_code_block_twice(page):
    text = page.read_text()
    assert not re.search(r"\b[Ii]ssues? \d+", text), f"{page.relative_to(ROOT)} names an issue number"
    blocks = [block.strip() for block in re.findall(r"```[^\n]*\n(.*?)```", text, flags=re.S) if block.strip()]
    repeated = {block[:60] for block in blocks if blocks.count(block) > 1}
    assert not repeated, f"{page.relative_to(ROOT)} shows a code block twice: {repeated}"


SB3_SUITE = ROOT / "docs" / "results" / "sb3_suite.json"
"""The whole SB3 suite's counts, as ``make sb3-tests`` wrote them."""
CONTRIB_SUITE = ROOT / "docs" / "results" / "sb3_contrib_suite.json"
"""The whole sb3-contrib suite's counts (RSQRDQN and RSTQC), as ``make contrib-tests`` wrote them."""


def sb3_suite(path: Path = SB3_SUITE) -> dict:
    import json

    return json.loads(path.read_text())


def harness():
    sys.path.insert(0, str(ROOT / "tests"))
    try:
        import sb3_suite as module
    finally:
        sys.path.remove(str(ROOT / "tests"))
    return module


@pytest.mark.parametrize("algo", ["rsreinforce", "rsppo", "rsdqn", "rssac", "rstd3", "rsddpg", "rsqrdqn", "rstqc"])
def test_each_members_page_gives_the_sb3_suites_counts_as_the_harness_wrote_them(algo):
    suite = harness()
    contrib = suite.distribution(algo) == "sb3-contrib"
    document = sb3_suite(CONTRIB_SUITE if contrib else SB3_SUITE)
    rows = [row for row in document["results"] if row["algo"] == algo]
    assert sorted(row["beta"] for row in rows) == [-0.01, 0.0]
    page = " ".join((ROOT / "docs" / "modules" / f"{algo}.md").read_text().split())
    sentence = suite.counts_sentence(algo, rows, document["sb3_contrib" if contrib else "stable_baselines3"])
    assert sentence in page, f"docs/modules/{algo}.md should say: {sentence}"


@pytest.mark.parametrize(("path", "least_files"), [(SB3_SUITE, 20), (CONTRIB_SUITE, 10)], ids=["sb3", "contrib"])
def test_the_recorded_sb3_suite_failed_only_where_expected_and_everywhere_expected(path, least_files):
    # the record and the harness's list of expected failures agree: none unexcused, none excused that passed
    suite, document = harness(), sb3_suite(path)
    assert sorted(document["files"]) == document["files"] and len(document["files"]) >= least_files  # the whole suite
    for row in document["results"]:
        patterns = suite.expected_at(row["algo"], row["beta"])
        assert all(any(suite.excused(test, pattern) for pattern in patterns) for test in row["failed_tests"]), row["algo"]
        for pattern in patterns:
            assert any(suite.excused(test, pattern) for test in row["failed_tests"]), f"{row['algo']}: {pattern} passed"
