"""Allow ``python -m mlnlite``."""

from mlnlite.cli import entry

entry()
