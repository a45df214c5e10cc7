"""Sphinx configuration of stormbo's documentation: ``make docs`` builds it into docs/_build/html.

The pages are Markdown (MyST); the API reference (``api.rst``) is generated from the
docstrings (Google style) of every module of the ``stormbo`` package by autosummary.
"""

project = "stormbo"
author = "stormbo contributors"
copyright = "stormbo contributors"

extensions = [
    "sphinx.ext.autodoc",
    "sphinx.ext.napoleon",
    "sphinx.ext.autosummary",
    "myst_parser",
]

source_suffix = {".rst": "restructuredtext", ".md": "markdown"}
root_doc = "index"
# results/ and img/ hold the figures the pages show, not pages
exclude_patterns = ["_build", "results", "img", "_templates"]
templates_path = ["_templates"]

# MyST: anchors for the headings of levels 1-3, so a page can link to measurements.md#threads
myst_heading_anchors = 3

# API reference: one page per module, found recursively (api.rst), each module's own members
autosummary_generate = True
autosummary_imported_members = False
autodoc_member_order = "bysource"
autodoc_typehints = "description"
napoleon_google_docstring = True
napoleon_numpy_docstring = False
# "Attributes:" as fields of their class, not objects of their own (a NamedTuple's fields are documented once)
napoleon_use_ivar = True

html_theme = "alabaster"
html_title = "stormbo"
