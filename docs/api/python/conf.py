"""Sphinx configuration of the Python API reference (scripts/build_docs.py runs it).

autodoc documents the extension's modules (sylva.core, sylva.mapping, ...) and the
pure-Python ones. A bound member without a docstring of its own takes the documentation of
its C++ declaration (Python mirrors C++ in snake_case), from the Doxygen XML of the same
`make docs` run, collected by scripts/build_docs.py into SYLVA_CPP_DOCS (JSON).
"""
import json
import os
import sys

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", "..", "scripts"))
import build_docs  # noqa: E402

import sylva  # noqa: E402

project = "sylva"
release = version = sylva.__version__
extensions = ["sphinx.ext.autodoc"]
autodoc_default_options = {"members": True, "undoc-members": True, "show-inheritance": True}
autodoc_member_order = "bysource"
autoclass_content = "both"
html_theme = "alabaster"
html_static_path = []
exclude_patterns = []
master_doc = "index"

_CPP_DOCS = {}
if os.environ.get("SYLVA_CPP_DOCS"):
    with open(os.environ["SYLVA_CPP_DOCS"]) as f:
        _CPP_DOCS = json.load(f)


def _fill_from_cpp(app, what, name, obj, options, lines):
    """An undocumented bound member gets its C++ declaration's documentation."""
    if build_docs.own_doc(obj, what):
        return
    doc = build_docs.cpp_doc_for(name, _CPP_DOCS)
    if doc:
        lines[:] = [l for l in lines if l.strip()] + ([""] if lines else []) + doc.splitlines()


def setup(app):
    app.connect("autodoc-process-docstring", _fill_from_cpp)
