"""Sphinx configuration of ehsa's documentation site.

Build, as the README says (a venv with the ``docs`` extra, then Sphinx)::

    python3 -m venv .venv && .venv/bin/pip install -e ".[docs]" && .venv/bin/python -m sphinx -W -b html docs docs/_build/html

The gallery (``docs/examples``) and the key, fit-file and command-line references are made
from the code at each build.
"""

import sys
from pathlib import Path

import ehsa

sys.path.insert(0, str(Path(__file__).parent / "_ext"))

project = "ehsa"
author = "the ehsa developers"
copyright = "2026, the ehsa developers"
release = version = ehsa.__version__

extensions = [
    "sphinx.ext.autodoc",
    "sphinx.ext.autosummary",
    "sphinx.ext.mathjax",
    "sphinx.ext.viewcode",
    "numpydoc",
    "myst_parser",
    "sphinx_gallery.gen_gallery",
    "matplotlib.sphinxext.plot_directive",
    "sphinx-mathjax-offline",  # MathJax shipped with the site: it reads offline
    "ehsa_docs",  # the key and metric reference, made from the scenario's fields
    "ehsa_tables",  # tables that fit the page's width
]

source_suffix = {".rst": "restructuredtext", ".md": "markdown"}
exclude_patterns = ["_build", "examples/README.rst", "**/GALLERY_HEADER.rst"]
myst_enable_extensions = ["dollarmath", "amsmath", "colon_fence", "deflist"]
myst_heading_anchors = 3

html_theme = "furo"
html_title = f"ehsa {release}"
html_static_path = ["_static"]

# Every reference to ehsa's own objects must resolve; references to Python's and other
# projects' objects (numpy, pathlib…) are left as text, since the build has no network
# for their inventories.
nitpicky = True
OTHER_PROJECTS = (
    "builtins|numpy|np|scipy|pandas|pathlib|matplotlib|pyarrow|dask|distributed|pydantic|typing"
    "|collections|fmpy|pythonfmu|datetime|os"
)
BUILTINS = (
    "int|float|str|bool|bytes|dict|list|tuple|set|None|object|type|callable|Path"
    "|Exception|ValueError|TypeError|Warning|UserWarning|RuntimeWarning"
)
nitpick_ignore_regex = [(r"py:.*", rf"({OTHER_PROJECTS})(\..*)?"), (r"py:.*", rf"({BUILTINS})")]

autodoc_member_order = "bysource"
autodoc_typehints = "none"
numpydoc_show_class_members = False
numpydoc_xref_param_type = False

plot_include_source = True
plot_html_show_source_link = False
plot_html_show_formats = False
plot_formats = [("png", 110)]
plot_rcparams = {"figure.figsize": (7.5, 4.2)}

sphinx_gallery_conf = {
    "examples_dirs": "examples",
    "gallery_dirs": "gallery",
    "filename_pattern": r"/plot_",
    "download_all_examples": False,
    "remove_config_comments": True,
    "abort_on_example_error": True,
    "within_subsection_order": "FileNameSortKey",
    "image_scrapers": ("matplotlib",),
    "reset_modules": ("matplotlib",),
}
