"""Sphinx configuration of gfc_verify's documentation site.

Build (docs extra: ``pip install -e '.[docs]'``)::

    sphinx-build -W --keep-going -b html docs docs/_build/html
    sphinx-build -W --keep-going -b html -t student docs docs/_build/student

The second is the student edition: the lectures without solutions or
instructor hints (gfc_verify.lectures.student_notebook).  Nothing is executed
and no page loads anything from the network (MathJax is served from
``_static/mathjax``).  ``tests/test_docs.py`` builds both.
"""

from __future__ import annotations

import shutil
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE / "_ext"))
sys.path.insert(0, str(HERE.parent))  # this checkout's gfc_verify, for autodoc

import gfc_docs  # noqa: E402

import gfc_verify  # noqa: E402

project = "gfc_verify"
author = "gfc_verify contributors"
copyright = "gfc_verify contributors"  # noqa: A001 (Sphinx's name)
release = version = gfc_verify.__version__

extensions = [
    "myst_nb",  # MyST markdown and the lectures as notebooks (includes myst_parser)
    "sphinx.ext.autodoc",
    "sphinx.ext.autosummary",
    "sphinx.ext.mathjax",
    "numpydoc",
    "gfc_docs",  # docs/_ext/gfc_docs.py: include links, lecture editions, MathJax copy
]

# -t student: the lectures as gfc-verify lectures build writes DIR/student/
gfc_lecture_edition = "student" if tags.has("student") else "solutions"  # noqa: F821

templates_path = ["_templates"]
exclude_patterns = [
    "_build",
    "_ext",
    "_templates",
    "_static",
    "conf.py",  # .py is a notebook suffix here (the lectures); this file is not one
    "lectures/__pycache__",
    "Thumbs.db",
    ".DS_Store",
]

# --- MyST and the lectures ---------------------------------------------------
myst_enable_extensions = ["dollarmath", "amsmath", "colon_fence"]
# the lectures write $$...$$ inside a paragraph, as Jupyter renders it
myst_dmath_double_inline = True
myst_heading_anchors = 4  # links to README/proof headings, as GitHub renders them
# The lectures are jupytext py:percent sources, read through gfc_verify.lectures.
nb_custom_formats = {".py": ["gfc_docs.read_lecture", {}]}
nb_execution_mode = "off"  # CI runs the lectures in tests/test_lectures.py, not here

# --- API reference -----------------------------------------------------------
# One page per module (docs/_templates/autosummary/module.rst), written to
# docs/api/generated/ at each build; the members are each module's __all__.
autosummary_generate = True
# Stubs of modules that were since renamed or removed would stay behind in a
# developer's checkout and fail the -W build; the directory is regenerated
# from scratch, so start it empty.
shutil.rmtree(HERE / "api" / "generated", ignore_errors=True)
autosummary_ignore_module_all = False
autosummary_context = {"indexed_here": gfc_docs.indexed_here}
# autosummary_context holds a function, which Sphinx cannot pickle into its
# environment cache: every build then reads all sources again (about 16 s of
# CPU), which is what CI does anyway.
suppress_warnings = ["config.cache"]
autodoc_member_order = "bysource"
autodoc_typehints = "none"  # numpydoc's Parameters sections carry the types
autodoc_default_options = {"members": True, "show-inheritance": True}
numpydoc_show_class_members = False  # autodoc's :members: lists them once
numpydoc_class_members_toctree = False

# Names autodoc and numpydoc meet in signatures and docstrings but cannot
# resolve: this site has no intersphinx (it is built offline), so numpy, cvxpy
# and standard-library types are plain text.  nitpicky stays off for that
# reason; every internal link is still checked (tests/test_docs.py).
nitpicky = False

# Docstrings are written by many hands in parallel: a docstring whose section
# numpydoc cannot parse is reported (a warning is an error under -W) rather than
# silenced here.
suppress_warnings += [
    # A guide page titles itself (H1) and includes a README section whose
    # subsections are H3, as the README nests them under its H2 sections.
    "myst.header",
]

# --- HTML ----------------------------------------------------------------------
html_theme = "pydata_sphinx_theme"
html_title = f"gfc_verify {release}"
html_theme_options = {
    "navigation_with_keys": False,
    "header_links_before_dropdown": 4,
    "show_toc_level": 2,
    "secondary_sidebar_items": ["page-toc"],
    "footer_start": ["copyright"],
    "footer_end": [],
}
# the theme's colour mode when the visitor has chosen none (without it the
# theme logs a console error on a first visit)
html_context = {"default_mode": "auto"}
html_static_path = ["_static"]
html_css_files = ["gfc.css"]
html_show_sourcelink = False
html_copy_source = False
html_last_updated_fmt = None

# MathJax 3 from the site itself (docs/_ext/gfc_docs.py copies it there):
# the site is read offline and must not call a CDN.
mathjax_path = "mathjax/tex-chtml.js"
mathjax3_config = {"tex": {"tags": "ams"}}
