"""Sphinx configuration: MyST Markdown pages, the API from the docstrings (autodoc), as in SB3's own docs."""

import sb3_rsreinforce

project = "sb3-rsreinforce"
author = "sb3-rsreinforce contributors"
copyright = "2026, sb3-rsreinforce contributors"
version = release = sb3_rsreinforce.__version__

extensions = [
    "myst_parser",
    "sphinx.ext.autodoc",
    "sphinx.ext.napoleon",
    "sphinx.ext.viewcode",
    "sphinx_copybutton",  # a copy button on every code block, as SB3's docs have
]
source_suffix = {".md": "markdown"}
root_doc = "index"
# results/ holds the reproduction's own outputs (summary.md is a generated table, linked from the guide).
exclude_patterns = ["_build", "results/*.md", "results/*/*.md", "results/*/*/*.md"]

# No math extension: the pages write their formulas as code, and a "$" is a dollar ("$50 ... $/share"). Nor does any
# page load a script from elsewhere (MathJax came from a CDN): the site reads offline (.ci/run checks it).
myst_enable_extensions = ["colon_fence"]
myst_heading_anchors = 3  # "[text](page.md#a-heading)" links, checked by the build

autodoc_member_order = "bysource"
autodoc_typehints = "description"
autodoc_default_options = {"show-inheritance": True}
# The types of the libraries we build on (SB3, torch, numpy) are not resolved offline (no intersphinx): links between
# our own pages and headings are, and a broken one is a warning, an error under -W.
nitpicky = False

# SB3's own theme. Its tables scroll sideways when wider than the page; custom.css lets their cells wrap, so that a
# table is as wide as the page where its text allows.
html_theme = "sphinx_rtd_theme"
html_static_path = ["_static"]
html_css_files = ["custom.css"]
html_theme_options = {"navigation_depth": 2, "collapse_navigation": False}
html_title = "sb3-rsreinforce: risk-sensitive RL for Stable-Baselines3"
copybutton_prompt_text = r"\$ "  # the copied text leaves a shell prompt out
copybutton_prompt_is_regexp = True
