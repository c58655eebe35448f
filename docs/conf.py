"""Sphinx configuration of ilic's documentation site.

Build it (warnings are errors, the gallery executed):

    python -m sphinx -W --keep-going -b html docs docs/_build/html

The API reference and the command-line reference are generated when the build starts
(docs/_ext/ilic_reference.py): one page per package from its ``__all__``, one section per
command from the argparse parsers. The gallery runs the scripts of examples/gallery/.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE / "_ext"))

import ilic  # noqa: E402  (after the path)

project = "ilic"
author = "the ilic developers"
copyright = "2026, the ilic developers"
release = ilic.__version__
version = ".".join(release.split(".")[:2])

extensions = [
    "myst_parser",
    "sphinx.ext.autodoc",
    "sphinx.ext.mathjax",
    "sphinx_autodoc_typehints",
    "sphinx_gallery.gen_gallery",
    "ilic_reference",
]
if os.environ.get("ILIC_DOCS_INTERSPHINX"):  # needs the network: skipped offline
    extensions.append("sphinx.ext.intersphinx")
    intersphinx_mapping = {
        "python": ("https://docs.python.org/3", None),
        "numpy": ("https://numpy.org/doc/stable", None),
        "scipy": ("https://docs.scipy.org/doc/scipy", None),
    }

source_suffix = {".md": "markdown", ".rst": "restructuredtext"}
root_doc = "index"
exclude_patterns = ["_build", "_ext", "Thumbs.db", ".DS_Store", "auto_examples/*.ipynb",
                    "auto_examples/*.py", "auto_examples/*.zip", "auto_examples/*.json",
                    "auto_examples/*.md5", "auto_examples/*.codeobj.json"]  # fmt: skip
myst_enable_extensions = ["colon_fence", "deflist"]
myst_heading_anchors = 3

# -- the reference: autodoc with the type hints in the descriptions -------------------------
autodoc_default_options = {"members": True, "undoc-members": False, "show-inheritance": True}
autodoc_member_order = "bysource"
autodoc_typehints = "description"
autodoc_preserve_defaults = True
typehints_fully_qualified = False
always_document_param_types = False
typehints_use_signature_return = True
nitpicky = True
# Offline there is no inventory of NumPy, SciPy, Pinocchio or the standard library: their
# names are not cross-referenced (with ILIC_DOCS_INTERSPHINX set they are, where they resolve).
nitpick_ignore_regex = [
    (r"py:.*", r"(?!ilic\b).*"),
    (r"py:.*", r"ilic(\.[A-Za-z0-9_]+)*\._.*"),  # private names: not in the reference
    (r"py:.*", r"ilic\.cli(\..*)?"),  # the command line: in the CLI reference
    (r"py:.*", r"ilic\.viz\.meshcat_api\..*"),  # Meshcat's and Pinocchio's viewer
]

# -- the gallery ---------------------------------------------------------------------------
sphinx_gallery_conf = {
    "examples_dirs": str(HERE.parent / "examples" / "gallery"),
    "gallery_dirs": "auto_examples",
    "filename_pattern": r"/plot_",
    "download_all_examples": False,
    "abort_on_example_error": True,
    "remove_config_comments": True,
    "matplotlib_animations": False,
    "image_scrapers": ("matplotlib",),
    "show_memory": False,
    "within_subsection_order": "FileNameSortKey",
}

# -- the page ------------------------------------------------------------------------------
html_theme = "furo"
html_title = f"ilic {release}"
html_static_path: list[str] = []
html_theme_options = {"source_repository": "", "navigation_with_keys": True}
