"""Simulation: campaigns with a known truth.

Takes a model, deviations and settings; gives synthetic campaigns, the
Monte-Carlo runner and the example data of ``symcal example``. Never imports
``planning`` or ``cli``.
"""
