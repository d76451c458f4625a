"""Sphinx configuration of the API reference (``docs/api``), built from the repository root.

Build: ``.venv/bin/python -m sphinx -W --keep-going -b html -c docs/api . OUT`` (the
test suite does it, ``tests/test_docs.py``). The source directory is the repository
root, so the notebooks in ``notebooks/`` are rendered where they are (myst-nb, from
their stored cells, without executing them); ``include_patterns`` keeps everything
else out.

Why Sphinx rather than MkDocs: autodoc imports the modules and napoleon reads
their numpy-style docstrings (the project's convention, checked by ruff), the
toolchain NumPy, SciPy and scikit-learn document themselves with, and myst-nb
renders the notebooks without pandoc (which nbsphinx needs as a system program).
"""

from __future__ import annotations

import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

import mlnlite  # noqa: E402

project = "mlnlite"
release = version = mlnlite.__version__
root_doc = "docs/api/index"
include_patterns = ["docs/api/*.rst", "notebooks/*.ipynb"]
exclude_patterns = [".venv", "**/.ipynb_checkpoints"]

extensions = ["sphinx.ext.autodoc", "sphinx.ext.napoleon", "myst_nb"]
napoleon_google_docstring = False
napoleon_numpy_docstring = True
napoleon_use_rtype = False
autodoc_member_order = "bysource"
autodoc_typehints = "description"
autodoc_default_options = {"members": True, "show-inheritance": True}

nb_execution_mode = "off"  # stored cells only: running them is the test suite's job
html_theme = "alabaster"
html_title = f"mlnlite {release}"
