"""Allow ``python -m mlnlite.cli``."""

from mlnlite.cli import entry

entry()
