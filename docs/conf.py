"""Sphinx configuration of the quietloop docs: the user guide (MyST Markdown, ``docs/guide``) and the
API reference (``make docs``; warnings are errors)."""

import os
import sys

sys.path.insert(0, os.path.abspath(os.path.join(os.path.dirname(__file__), "..", "src")))

project = "quietloop"
author = "quietloop authors"
extensions = ["sphinx.ext.autodoc", "numpydoc", "myst_parser"]
source_suffix = {".rst": "restructuredtext", ".md": "markdown"}
myst_heading_anchors = 3  # the guide links to sections by their GitHub-style anchors
exclude_patterns = ["_build"]
autodoc_default_options = {"members": True, "undoc-members": False, "show-inheritance": False}
autodoc_member_order = "bysource"
autodoc_typehints = "none"  # numpydoc sections carry the types
numpydoc_show_class_members = False
numpydoc_class_members_toctree = False
numpydoc_xref_param_type = False
html_theme = "alabaster"
suppress_warnings = ["autodoc.import_object"]


def _constant_comment(app, what, name, obj, options, lines):
    """A package's constant is documented by the ``#:`` comment where it is defined.

    ``autodata`` reads doc comments of the module it is given (the package's ``__init__``, which
    only imports the constant); this finds the comment in the package's private module that
    assigns it, so the text lives in one place.
    """
    text = [line for line in lines if line.strip()]
    inherited = (type(obj).__doc__ or "").strip().splitlines()[:1]
    if what != "data" or (text and text[:1] != inherited):
        return  # documented in place (or not a constant)
    import importlib
    import pkgutil

    from sphinx.pycode import ModuleAnalyzer

    package, _, attr = name.rpartition(".")
    pkg = importlib.import_module(package)
    for info in pkgutil.iter_modules(getattr(pkg, "__path__", []), package + "."):
        docs = ModuleAnalyzer.for_module(info.name).find_attr_docs()
        if ("", attr) in docs:
            lines[:] = list(docs[("", attr)])
            return


def setup(app):
    # before numpydoc's handler (priority 500), which reformats whatever text it is given
    app.connect("autodoc-process-docstring", _constant_comment, priority=100)
