"""
The docs as a reader sees them: build the site, open its main pages in headless Chromium at 1280 px, save a
screenshot of each (whole, and in screen-sized tiles to read), and fail where a code block or a table is wider than
its box (a reader would see it cut off, or have to scroll it sideways).

    python docs/screenshots.py [--no-build] [--out docs/_build/screenshots] [--chromium /usr/bin/chromium]

Opt-in and slow (about 30 s), outside the test suite: ``make doc-screenshots``. It needs Debian's ``chromium``
(``apt-get install chromium``) and the Python package ``playwright`` (``pip install playwright``), which drives that
Chromium: nothing is downloaded. Exit code 1 lists every overflowing block.
"""

import argparse
import subprocess
import sys
from pathlib import Path

DOCS = Path(__file__).resolve().parent
PAGES = {
    "index": "index.html",
    "rsreinforce": "modules/rsreinforce.html",
    "rsppo": "modules/rsppo.html",
    "rsdqn": "modules/rsdqn.html",
    "rssac": "modules/rssac.html",
    "risk_benchmarks": "guide/risk_benchmarks.html",
}
"""The pages a new user reads first, by screenshot name."""
WIDTH = 1280
TILE = 1000
"""Height of a tile, in pixels: about one screen."""
CHROMIUM_ARGS = [
    "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run", "--disable-background-networking",
    "--disable-component-update", "--disable-sync",
]  # fmt: skip
"""Headless on a machine with a closed network: no sandbox (root), no background connections."""
OVERFLOWS = """
() => [...document.querySelectorAll("div[itemprop=articleBody] pre, div[itemprop=articleBody] table")]
  .filter((element) => element.scrollWidth > element.clientWidth + 1 || element.getBoundingClientRect().right
    > document.querySelector("div[itemprop=articleBody]").getBoundingClientRect().right + 1)
  .map((element) => `${element.tagName.toLowerCase()} at y = ${Math.round(element.getBoundingClientRect().top + scrollY)}, `
    + `${element.scrollWidth} px in ${element.clientWidth} px: ` + element.innerText.trim().split("\\n")[0].slice(0, 70))
"""
"""Every code block or table of the page's text that is wider than its box, or than the text column."""


def build() -> Path:
    """Build the site as CI does; :return: its folder"""
    html = DOCS / "_build" / "html"
    subprocess.run(
        [sys.executable, "-m", "sphinx", "-W", "--keep-going", "-q", "-b", "html", str(DOCS), str(html)], check=True
    )
    return html


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--no-build", action="store_true", help="use the site already in docs/_build/html")
    parser.add_argument("--out", type=Path, default=DOCS / "_build" / "screenshots", help="folder of the PNGs")
    parser.add_argument("--chromium", default="/usr/bin/chromium", help="the Chromium to drive")
    args = parser.parse_args()
    try:
        from playwright.sync_api import sync_playwright
    except ImportError:
        sys.exit("docs/screenshots.py: error: needs playwright, which drives Debian's chromium: pip install playwright")
    if not Path(args.chromium).is_file():
        sys.exit(f"docs/screenshots.py: error: no Chromium at {args.chromium}: apt-get install chromium")
    html = DOCS / "_build" / "html" if args.no_build else build()
    args.out.mkdir(parents=True, exist_ok=True)
    problems = []
    with sync_playwright() as playwright:
        browser = playwright.chromium.launch(executable_path=args.chromium, args=CHROMIUM_ARGS)
        page = browser.new_page(viewport={"width": WIDTH, "height": TILE})
        for name, path in PAGES.items():
            page.goto((html / path).as_uri())
            page.screenshot(path=args.out / f"{name}.png", full_page=True)
            height = page.evaluate("() => document.documentElement.scrollHeight")
            for index, top in enumerate(range(0, height, TILE)):
                clip = {"x": 0, "y": top, "width": WIDTH, "height": min(TILE, height - top)}
                page.screenshot(path=args.out / f"{name}-{index + 1:02d}.png", full_page=True, clip=clip)
            found = page.evaluate(OVERFLOWS)
            problems += [f"{path}: {problem}" for problem in found]
            print(f"{path}: {height} px high, {-(-height // TILE)} tiles, {len(found)} blocks wider than their box")
        browser.close()
    print(f"screenshots in {args.out}")
    if problems:
        sys.exit("\n".join(["docs/screenshots.py: error: blocks wider than their box:", *problems]))


if __name__ == "__main__":
    main()
