"""Sphinx configuration of blocksim's documentation: markdown pages and notebooks (myst-nb),
the gallery and the block reference written at build time (_ext/), the CLI from click
(sphinx-click), the Python API from docstrings (autodoc), the furo theme.

Build: python -m sphinx -W --keep-going -b html docs docs/_build/html
"""

import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path[:0] = [str(HERE.parent), str(HERE / "_ext")]

from blocksim import __version__  # noqa: E402

project = "blocksim"
author = "the blocksim authors"
copyright = "the blocksim authors, MIT license"
release = version = __version__

extensions = [
    "myst_nb",                # markdown pages, and notebooks executed at build time
    "sphinx.ext.autodoc",     # the Python API from its docstrings
    "sphinx_click",           # the command line from click
    "blocksim_docs",          # the gallery and the block reference, written from the files
]

exclude_patterns = ["_build", "_generated", "jupyter_execute", ".jupyter_cache"]
myst_enable_extensions = ["colon_fence", "deflist", "dollarmath"]
myst_heading_anchors = 3
nb_execution_mode = "force"      # every notebook runs on every build: one that fails, fails it
nb_execution_timeout = 180
nb_execution_raise_on_error = True
nb_merge_streams = True
nb_execution_show_tb = True

autodoc_member_order = "bysource"
autodoc_typehints = "description"
autodoc_default_options = {"members": True, "undoc-members": False}

html_theme = "furo"
html_title = f"blocksim {release}"
html_static_path = ["_static"]
html_css_files = ["blocksim.css"]
default_role = "code"        # docstrings write code in single backticks, as in markdown
