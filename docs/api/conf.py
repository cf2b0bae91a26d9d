"""Sphinx configuration of the API reference: every public module of torchrl_fusion, from its docstrings.

Build (no network): ``python -m sphinx -W --keep-going -b html docs/api docs/api/_build`` (tests/test_docs.py).
"""

project = "torchrl_fusion"
extensions = ["sphinx.ext.autodoc", "sphinx.ext.autosummary", "sphinx.ext.napoleon"]
autosummary_generate = True
# Each object once, on the page of the module that defines it (a package re-exports it through __all__).
autodoc_default_options = {"members": True, "show-inheritance": True, "ignore-module-all": True}
autodoc_member_order = "bysource"
autodoc_typehints = "description"
napoleon_google_docstring = True
napoleon_numpy_docstring = False
html_theme = "alabaster"
exclude_patterns = ["_build"]
