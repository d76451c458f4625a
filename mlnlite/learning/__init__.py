"""Weight learning: pseudo-likelihood (generative) and conditional likelihood (discriminative).

See :mod:`mlnlite.learning.learner` for the estimators (``fit(model, databases)``),
:mod:`mlnlite.learning.pll`, :mod:`mlnlite.learning.optimizers` and
:mod:`mlnlite.learning.oracles` for the objectives and optimisers over ground networks.
"""
