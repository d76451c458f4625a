"""mlnlite: Markov logic networks in Python, and learners that take human instructions."""

__version__ = "0.1.0"
