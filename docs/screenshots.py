"""
The docs as a reader sees them: build the site, open every page in headless Chromium at 1280 px, save a screenshot
of each (whole, and in screen-sized tiles to read), and fail where a code block or a table is wider than its box (a
reader would see it cut off, or have to scroll it sideways), or where a character has no glyph in the machine's
fonts (Chromium draws a box: Debian's default fonts have no emoji, so an emoji check mark is a box).

    python docs/screenshots.py [--no-build] [--out docs/_build/screenshots] [--chromium /usr/bin/chromium]

Opt-in and slow (about a minute), outside the test suite: ``make doc-screenshots``. It needs Debian's ``chromium``
(``apt-get install chromium``) and the Python package ``playwright`` (``pip install playwright``), which drives that
Chromium: nothing is downloaded. Exit code 1 lists every overflowing block and every missing glyph.
"""

import argparse
import subprocess
import sys
from pathlib import Path

DOCS = Path(__file__).resolve().parent
SKIPPED = ("search.html",)
"""Pages without text of their own: the search page is drawn by JavaScript from the query."""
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
MISSING_GLYPHS = """
() => {
  const canvas = document.createElement("canvas");
  canvas.width = 48;
  canvas.height = 48;
  const context = canvas.getContext("2d", { willReadFrequently: true });
  const draw = (character, font) => {
    context.clearRect(0, 0, 48, 48);
    context.font = font;
    context.fillText(character, 4, 36);
    return context.getImageData(0, 0, 48, 48).data.join(",");
  };
  const invisible = /[\\p{Mn}\\p{Cf}\\p{Zs}\\uFE0F]/u;  // combining marks, variation selectors, spaces: no glyph
  const pairs = new Map();  // each character, in each font it is drawn in (its element's)
  const walker = document.createTreeWalker(document.body, NodeFilter.SHOW_TEXT);
  for (let node = walker.nextNode(); node; node = walker.nextNode()) {
    const style = getComputedStyle(node.parentElement);
    if (style.display === "none" || style.visibility === "hidden") continue;
    const font = `${style.fontStyle} ${style.fontWeight} 32px ${style.fontFamily}`;
    for (const character of node.textContent) {
      if (character.codePointAt(0) > 127 && !invisible.test(character)) pairs.set(`${character}\\n${font}`, [character, font]);
    }
  }
  // U+0378 is unassigned: no font has it, so what Chromium draws for it is its box for a missing glyph.
  const missing = [...pairs.values()].filter(([character, font]) => draw(character, font) === draw("\\u0378", font));
  return [...new Set(missing.map(([character, font]) =>
    `U+${character.codePointAt(0).toString(16).toUpperCase().padStart(4, "0")} ${character} (${font.split(" 32px ")[1]})`))];
}
"""
"""Every character of the page's text that the page's fonts (its text's, and monospace for code) draw as a box."""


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
        pages = sorted(path.relative_to(html).as_posix() for path in html.rglob("*.html") if "_static" not in path.parts)
        for path in (path for path in pages if path not in SKIPPED):
            name = path.removesuffix(".html").replace("/", "-")
            page.goto((html / path).as_uri())
            page.evaluate("() => document.fonts.ready")  # web fonts (the theme's icons) loaded before they are checked
            page.screenshot(path=args.out / f"{name}.png", full_page=True)
            height = page.evaluate("() => document.documentElement.scrollHeight")
            for index, top in enumerate(range(0, height, TILE)):
                clip = {"x": 0, "y": top, "width": WIDTH, "height": min(TILE, height - top)}
                page.screenshot(path=args.out / f"{name}-{index + 1:02d}.png", full_page=True, clip=clip)
            found = page.evaluate(OVERFLOWS)
            boxes = page.evaluate(MISSING_GLYPHS)
            problems += [f"{path}: {problem}" for problem in found]
            problems += [f"{path}: no glyph for {character}" for character in boxes]
            print(
                f"{path}: {height} px high, {-(-height // TILE)} tiles, {len(found)} blocks wider than their box, "
                f"{len(boxes)} characters without a glyph"
            )
        browser.close()
    print(f"{len(pages) - len(SKIPPED)} pages; screenshots in {args.out}")
    if problems:
        sys.exit(
            "\n".join(["docs/screenshots.py: error: blocks wider than their box, or characters without a glyph:", *problems])
        )


if __name__ == "__main__":
    main()
